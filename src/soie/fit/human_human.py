"""The particle-swarm fit of the three human hyper-parameters, in a search box.

The hyper-parameters of the human SOIE model (:class:`soie.sim.human.HumanHyper`: the sensing
bias with sharp and with noisy visual feedback, deg, and the effort weight R) are fitted, as
the paper does, by particle swarm optimisation (:func:`soie.fit.pso.particle_swarm`) of the
mean squared residual between the model and data. :func:`fit_hyper` takes the residuals as a
function of the hyper-parameters, so it knows nothing of the data or the experiment
(:func:`soie.experiments.human_human.fit_human` builds them from human-human condition means).

Search coordinates
    ``(log10(d_s / sqrt(R)), log10(d_n / sqrt(R)), log10 R)``, mapped back and clipped to the
    box of :class:`FitBounds`. lambda* depends on the biases essentially through
    ``d / sqrt(R)`` (exactly so but for the fixed 0.05 deg stds: the scaling identity of
    :func:`soie.sim.human.soie_lambda`), while the error scales with ``d`` itself; these
    coordinates put the two well-determined ratios on two axes and the weakly determined
    overall scale on the third, which a swarm searches far better than the raw parameters
    (where the valley is curved and the swarm stalls).

Polish
    The swarm's best point is then refined by bounded least squares
    (:func:`scipy.optimize.least_squares`) and kept if it is better: along the weak direction
    a swarm of a few dozen particles stops a few per cent short; the polish reaches the minimum
    to the precision of lambda*. ``polish=False`` gives the swarm alone, as in the paper.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from soie._errors import InputError
from soie.fit.pso import SwarmResult, particle_swarm
from soie.sim.human import HumanHyper

__all__ = ["FitBounds", "HyperFit", "fit_hyper"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FitBounds:
    """Search box of the hyper-parameter fit.

    Attributes
    ----------
    sharp_bias_deg, noisy_bias_deg : (float, float)
        Sensing biases, deg.
    effort_weight : (float, float)
        R; searched on a log10 scale.
    """

    sharp_bias_deg: tuple[float, float] = (0.05, 10.0)
    noisy_bias_deg: tuple[float, float] = (0.05, 10.0)
    effort_weight: tuple[float, float] = (0.1, 100.0)

    def __post_init__(self) -> None:
        for name in ("sharp_bias_deg", "noisy_bias_deg", "effort_weight"):
            lo, hi = (float(v) for v in getattr(self, name))
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
                raise InputError(
                    f"bounds of {name} must be 0 < low < high, got {getattr(self, name)!r}"
                )

    def box(self) -> tuple[FloatArray, FloatArray]:
        """Corners of the search box in the search coordinates of :func:`fit_hyper`.

        ``(log10(d_s / sqrt(R)), log10(d_n / sqrt(R)), log10 R)`` over every bias and R
        of the bounds.
        """
        r_lo, r_hi = self.effort_weight
        lo = [
            math.log10(self.sharp_bias_deg[0] / math.sqrt(r_hi)),
            math.log10(self.noisy_bias_deg[0] / math.sqrt(r_hi)),
            math.log10(r_lo),
        ]
        hi = [
            math.log10(self.sharp_bias_deg[1] / math.sqrt(r_lo)),
            math.log10(self.noisy_bias_deg[1] / math.sqrt(r_lo)),
            math.log10(r_hi),
        ]
        return np.array(lo), np.array(hi)

    def to_hyper(self, x: FloatArray) -> FloatArray:
        """Search coordinates to (sharp bias, noisy bias, R), clipped to the bounds.

        Parameters
        ----------
        x : ndarray, shape (..., 3)
            Search coordinates.
        """
        r = np.clip(10.0 ** x[..., 2], *self.effort_weight)
        s = np.clip(10.0 ** x[..., 0] * np.sqrt(r), *self.sharp_bias_deg)
        n = np.clip(10.0 ** x[..., 1] * np.sqrt(r), *self.noisy_bias_deg)
        return np.stack([s, n, r], axis=-1)


@dataclass(frozen=True, eq=False)
class HyperFit:
    """Result of :func:`fit_hyper`.

    Attributes
    ----------
    hyper : HumanHyper
        The fitted sensing biases (deg) and effort weight.
    objective : float
        Mean squared residual at the fit (dimensionless).
    swarm : SwarmResult
        The particle swarm run, in search coordinates (:meth:`FitBounds.to_hyper` maps its
        ``x`` back).
    polished : bool
        Whether the least-squares polish improved on the swarm's best point.
    bounds : FitBounds
        The search box.
    """

    hyper: HumanHyper
    objective: float
    swarm: SwarmResult
    polished: bool = False
    bounds: FitBounds = field(default_factory=FitBounds)


def fit_hyper(
    residuals: Callable[[FloatArray], FloatArray],
    *,
    bounds: FitBounds | None = None,
    seed: int = 0,
    n_particles: int = 24,
    n_iter: int = 60,
    polish: bool = True,
) -> HyperFit:
    """Minimise the mean squared residual over the three hyper-parameters.

    Parameters
    ----------
    residuals : callable
        ``residuals(h)`` for hyper-parameter sets ``h`` of shape (P, 3), each row
        ``[sharp_bias_deg, noisy_bias_deg, effort_weight]``, returns the scaled residuals of
        each set, shape (P, M) (dimensionless); the objective is their mean square over M.
        Called with P = ``n_particles`` during the swarm and P = 1 during the polish.
    bounds : FitBounds, optional
        The search box (:class:`FitBounds` defaults).
    seed : int
        Seed of the swarm.
    n_particles, n_iter : int
        Swarm size and iterations (:func:`soie.fit.pso.particle_swarm`).
    polish : bool
        Refine the swarm's best point by bounded least squares.

    Returns
    -------
    HyperFit
    """
    b = FitBounds() if bounds is None else bounds

    def objective(x: FloatArray) -> FloatArray:
        return np.asarray(np.mean(residuals(b.to_hyper(x)) ** 2, axis=1))

    lo, hi = b.box()
    res = particle_swarm(
        objective,
        lo,
        hi,
        n_particles=n_particles,
        n_iter=n_iter,
        seed=seed,
        vectorized=True,
        patience=20,  # iterations without improvement before the swarm stops
    )
    x_best = np.asarray(res.x, dtype=float)
    f_best = float(res.fun)
    polished = False
    if polish:
        # Bounded least squares from the swarm's best point (trust-region reflective).
        from scipy.optimize import least_squares

        def scaled(x: FloatArray) -> FloatArray:
            r = residuals(b.to_hyper(x[None, :]))[0]
            return np.asarray(r / math.sqrt(r.size))

        ls = least_squares(scaled, np.clip(x_best, lo, hi), bounds=(lo, hi), diff_step=1e-5)
        f_ls = float(objective(ls.x[None, :])[0])
        if f_ls <= f_best:
            x_best, f_best, polished = np.asarray(ls.x, dtype=float), f_ls, True
    h_best = b.to_hyper(x_best)
    hyper = HumanHyper(
        sharp_bias_deg=float(h_best[0]),
        noisy_bias_deg=float(h_best[1]),
        effort_weight=float(h_best[2]),
    )
    return HyperFit(hyper=hyper, objective=f_best, swarm=res, polished=polished, bounds=b)
