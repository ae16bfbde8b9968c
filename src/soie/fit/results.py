"""Results of the human-model fit (:func:`soie.fit.human_human.fit_parameters`) and its targets.

The swarm's own best point (:class:`SwarmFit`), the least-squares polish of it
(:class:`PolishFit`), the swarm alone over consecutive seeds (:class:`SeedSpread`), and the
condition means being fitted with their residual scales (:class:`FitTargets`). Each result
has a JSON-ready ``to_dict``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.fit.pso import SwarmResult

__all__ = ["FitTargets", "PolishFit", "SeedSpread", "SwarmFit", "named"]

FloatArray = NDArray[np.float64]


def named(names: Sequence[str], values: ArrayLike) -> dict[str, float]:
    """``{name: float(value)}`` for parallel sequences of names and values.

    Parameters
    ----------
    names : sequence of str
        Parameter names, length k.
    values : array_like, shape (k,)
        Their values.
    """
    return {n: float(v) for n, v in zip(names, np.asarray(values, dtype=float), strict=True)}


@dataclass(frozen=True, eq=False)
class SwarmFit:
    """The particle swarm's own result, before any polish.

    Attributes
    ----------
    values : dict of str to float
        The swarm's best point, per free parameter (units of the parameter).
    objective : float
        Mean squared scaled residual there (dimensionless).
    seed : int
    result : SwarmResult
        The run in search coordinates; ``result.history`` is the best objective after the
        initial swarm and after each iteration (non-increasing; the same bits for a seed).
    """

    values: dict[str, float]
    objective: float
    seed: int
    result: SwarmResult

    def to_dict(self) -> dict[str, Any]:
        """``{name: value, ..., objective, n_iter, n_evals, converged, seed, trace}``."""
        return {
            **self.values,
            "objective": self.objective,
            "n_iter": self.result.n_iter,
            "n_evals": self.result.n_evals,
            "converged": self.result.converged,
            "seed": self.seed,
            "trace": [float(v) for v in self.result.history],
        }


@dataclass(frozen=True, eq=False)
class PolishFit:
    """The least-squares polish of the swarm's best point.

    Attributes
    ----------
    values : dict of str to float
        The reported fit, per free parameter: the polished point if it improved on the
        swarm's, else the swarm's.
    objective : float
        The objective there (dimensionless), <= the swarm's.
    ran : bool
        Whether the polish was run (``polish=True``).
    improved : bool
        Whether it improved on the swarm's best point (and so moved the fit).
    """

    values: dict[str, float]
    objective: float
    ran: bool
    improved: bool

    def to_dict(self) -> dict[str, Any]:
        """``{name: value, ..., objective, ran, improved}``."""
        return {
            **self.values,
            "objective": self.objective,
            "ran": self.ran,
            "improved": self.improved,
        }


def _stats(v: FloatArray) -> dict[str, Any]:
    return {
        "values": [float(x) for x in v],
        "mean": float(np.mean(v)),
        "sd": float(np.std(v, ddof=1)) if v.size > 1 else math.nan,
        "min": float(np.min(v)),
        "max": float(np.max(v)),
    }


@dataclass(frozen=True, eq=False)
class SeedSpread:
    """The swarm alone (no polish) run with consecutive seeds.

    Attributes
    ----------
    seeds : tuple of int
    values : dict of str to ndarray, each shape (len(seeds),)
        Each seed's best point, per free parameter.
    objective : ndarray, shape (len(seeds),)
    """

    seeds: tuple[int, ...]
    values: dict[str, FloatArray]
    objective: FloatArray

    def to_dict(self) -> dict[str, Any]:
        """``{seeds, sd_ddof, parameters: {name: {values, mean, sd, min, max}}, objective}``.

        ``sd`` is the sample standard deviation (ddof 1) over the seeds.
        """
        return {
            "seeds": list(self.seeds),
            "sd_ddof": 1,
            "parameters": {n: _stats(v) for n, v in self.values.items()},
            "objective": _stats(self.objective),
        }


@dataclass(frozen=True)
class FitTargets:
    """Condition means to fit and the scale of each measure's residual.

    Attributes
    ----------
    cocontraction_Nm, error_deg : ndarray, shape (C,)
        Data means per condition: cocontraction (Nm) and tracking error (deg).
    cocontraction_scale_Nm, error_scale_deg : float
        Residual scales (> 0), Nm and deg.
    conditions : tuple of str
        The condition names (for reports).
    """

    cocontraction_Nm: FloatArray
    error_deg: FloatArray
    cocontraction_scale_Nm: float = 1.0
    error_scale_deg: float = 1.0
    conditions: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        c = np.asarray(self.cocontraction_Nm, dtype=float)
        e = np.asarray(self.error_deg, dtype=float)
        if c.ndim != 1 or c.shape != e.shape or c.size == 0:
            raise InputError("cocontraction and error means must be two 1-D arrays of one length")
        if not (self.cocontraction_scale_Nm > 0 and self.error_scale_deg > 0):
            raise InputError("the residual scales must be > 0")

    def residuals(self, coc: FloatArray, err: FloatArray) -> FloatArray:
        """Scaled residuals ``[(coc - mean) / s_c, (err - mean) / s_e]``, shape (P, 2 C).

        Parameters
        ----------
        coc, err : ndarray, shape (P, C)
            Predicted cocontraction (Nm) and error (deg) of P parameter sets.
        """
        return np.concatenate(
            [
                (np.asarray(coc) - self.cocontraction_Nm) / self.cocontraction_scale_Nm,
                (np.asarray(err) - self.error_deg) / self.error_scale_deg,
            ],
            axis=1,
        )
