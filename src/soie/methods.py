"""Cost evaluation strategies: exact moments or the paper's Monte Carlo, one interface.

Every caller (the optimiser, the map, the fit) takes a ``method=`` object with
``cost(agent, noise, cost, lam) -> CostEstimate`` and can swap one for the other.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.cost import exact_cost
from soie.model import LinearAgent, NoiseModel
from soie.montecarlo import SCHEMES, monte_carlo
from soie.params import CostParams

__all__ = ["CostEstimate", "CostMethod", "Exact", "MonteCarlo", "method_from_name"]


@dataclass(frozen=True, eq=False)
class CostEstimate:
    """Jbar for a batch of lambda, with its standard error (0 for the exact method).

    Attributes
    ----------
    value, se : ndarray, shape (*batch,)
        Jbar (dimensionless) and its standard error (same units; 0 when exact).
    """

    value: NDArray[np.float64]
    se: NDArray[np.float64]


class CostMethod(Protocol):
    """What the optimiser needs from a cost method."""

    @property
    def name(self) -> str:
        """ "exact" or "montecarlo"."""
        ...

    def cost(
        self, agent: LinearAgent, noise: NoiseModel, cost: CostParams, lam: ArrayLike
    ) -> CostEstimate:
        """Jbar for a batch of lambda.

        Parameters
        ----------
        agent : LinearAgent
            The closed loop, state in degrees.
        noise : NoiseModel
            Noise condition(s); the batch shape broadcasts with ``lam``'s.
        cost : CostParams
            Weights, horizon and step.
        lam : array_like, shape (*batch,) or (*batch, n)
            Impedance parameters lambda, dimensionless.

        Returns
        -------
        CostEstimate
            Jbar and its standard error, shape (*batch,).
        """
        ...


@dataclass(frozen=True)
class Exact:
    """Exact moments through the one-step map (no sampling error).

    Attributes
    ----------
    name : str
        ``"exact"``.
    solver : {"closed", "doubling"}
        How :func:`soie.cost.exact_cost` sums the N steps: in closed form (default) or by
        doubling, the reference (the bits of the cost before the closed form).
    """

    name: str = "exact"
    solver: str = "closed"

    def __post_init__(self) -> None:
        if self.solver not in ("closed", "doubling"):
            raise InputError(f"unknown solver {self.solver!r}: use 'closed' or 'doubling'")

    def cost(
        self, agent: LinearAgent, noise: NoiseModel, cost: CostParams, lam: ArrayLike
    ) -> CostEstimate:
        """Exact Jbar (:func:`soie.cost.exact_cost`).

        Parameters
        ----------
        agent : LinearAgent
            The closed loop, state in degrees.
        noise : NoiseModel
            Noise condition(s); the batch shape broadcasts with ``lam``'s.
        cost : CostParams
            Weights, horizon and step.
        lam : array_like, shape (*batch,) or (*batch, n)
            Impedance parameters lambda, dimensionless.

        Returns
        -------
        CostEstimate
            Jbar and its standard error, shape (*batch,).
        """
        v = exact_cost(agent, noise, cost, lam, solver=self.solver)
        return CostEstimate(value=v, se=np.zeros_like(v))


@dataclass(frozen=True)
class MonteCarlo:
    """The paper's Monte Carlo estimate with common random numbers.

    Attributes
    ----------
    n_paths : int
        M sample paths (paper: 500).
    seed : int
        Every call draws the same noise from this seed, so Jbar is a smooth,
        deterministic function of lambda and the refine step is meaningful.
    scheme : {"exact", "euler"}
        One-step map of the sampled paths; "euler" is a labelled comparison.
    substeps : int
        Euler sub-steps per dt.
    workers, scheduler
        Executor of the blocks of paths (:func:`soie.parallel.parallel_map`); the
        result is the same bits whatever they are.
    name : str
        ``"montecarlo"``.
    """

    n_paths: int = 500
    seed: int = 0
    scheme: str = "exact"
    substeps: int = 1
    workers: int = 1
    scheduler: str | None = None
    name: str = "montecarlo"

    def __post_init__(self) -> None:
        if int(self.n_paths) != self.n_paths or self.n_paths < 2:
            raise InputError(f"--paths must be an integer >= 2, got {self.n_paths!r}")
        if int(self.seed) != self.seed or self.seed < 0:
            raise InputError(f"--seed must be a non-negative integer, got {self.seed!r}")
        if self.scheme not in SCHEMES:
            raise InputError(f"unknown scheme {self.scheme!r}: use one of {', '.join(SCHEMES)}")

    def cost(
        self, agent: LinearAgent, noise: NoiseModel, cost: CostParams, lam: ArrayLike
    ) -> CostEstimate:
        """Monte Carlo Jbar (:func:`soie.montecarlo.monte_carlo`).

        Parameters
        ----------
        agent : LinearAgent
            The closed loop, state in degrees.
        noise : NoiseModel
            Noise condition(s); the batch shape broadcasts with ``lam``'s.
        cost : CostParams
            Weights, horizon and step.
        lam : array_like, shape (*batch,) or (*batch, n)
            Impedance parameters lambda, dimensionless.

        Returns
        -------
        CostEstimate
            Jbar and its standard error, shape (*batch,).
        """
        r = monte_carlo(
            agent,
            noise,
            cost,
            lam,
            n_paths=self.n_paths,
            seed=self.seed,
            scheme=self.scheme,
            substeps=self.substeps,
            workers=self.workers,
            scheduler=self.scheduler,
        )
        return CostEstimate(value=r.cost, se=r.cost_se)


def method_from_name(
    name: str,
    *,
    paths: int = 500,
    seed: int = 0,
    workers: int = 1,
    scheduler: str | None = None,
) -> CostMethod:
    """``"exact"`` or ``"montecarlo"``, as the command line spells them.

    Parameters
    ----------
    name : {"exact", "montecarlo"}
        The method.
    paths : int, optional
        Monte Carlo sample paths M; 500 by default.
    seed : int, optional
        Seed of the Monte Carlo draws; 0 by default.
    workers : int, optional
        Local processes for the Monte Carlo blocks; 1 by default.
    scheduler : str, optional
        Address of a dask.distributed scheduler for the Monte Carlo blocks.

    Returns
    -------
    CostMethod
        :class:`Exact` or :class:`MonteCarlo` (the other arguments are ignored for
        ``"exact"``).
    """
    if name == "exact":
        return Exact()
    if name == "montecarlo":
        return MonteCarlo(n_paths=paths, seed=seed, workers=workers, scheduler=scheduler)
    raise InputError(f"unknown method {name!r}: use exact or montecarlo")
