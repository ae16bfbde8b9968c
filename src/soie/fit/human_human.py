"""The particle-swarm fit of the human model's parameters to condition means, and its checks.

The human SOIE model (:mod:`soie.sim.human`) has four named parameters (:data:`PARAMETERS`):
the sensing bias with sharp and with noisy visual feedback (deg), the effort weight R
(dimensionless) and the cocontraction gain kappa (Nm/rad of stiffness per Nm of
cocontraction; it converts lambda* into the cocontraction ``lambda (180/pi) / kappa`` Nm).
The paper fits the first three (:data:`PAPER_FREE`) with kappa fixed, by particle swarm
optimisation (:func:`soie.fit.pso.particle_swarm`) of the mean squared scaled residual
between model and data condition means.

:func:`fit_parameters` fits any subset of named parameters, the others fixed, given a
*prediction function* mapping a batch of parameter sets, shape (P, k), to the predicted
cocontraction and error, each shape (P, C); it knows nothing else of the model, so another
model of the human (with other free parameters) reuses the swarm, the polish, the seed spread
and the identifiability checks (:mod:`soie.fit.identifiability`).
:func:`soie.experiments.human_human.fit_human` is it with the paper's model.
:func:`fit_hyper` is the older entry point taking the residuals of the paper's three.

Search coordinates
    log10 of every free parameter, except that when R is free each free ``*_bias_deg``
    is searched as ``log10(d / sqrt(R))``. lambda* depends on the biases essentially through
    ``d / sqrt(R)`` (exactly so but for the fixed 0.05 deg stds: the scaling identity of
    :func:`soie.sim.human.soie_lambda`), while the error scales with ``d`` itself; these
    coordinates put the well-determined ratios on their own axes and the weakly determined
    overall scale on the R axis, which a swarm searches far better than the raw parameters
    (where the valley is curved and the swarm stalls). Values are mapped back and clipped
    to the box of :class:`FitBounds`.

Polish
    The swarm's best point is then refined by bounded least squares
    (:func:`scipy.optimize.least_squares`) and kept if it is better: along the weak direction
    a swarm of a few dozen particles stops a few per cent short; the polish reaches the minimum
    to the precision of lambda*. The swarm's own result and the polished one are reported
    separately (:class:`SwarmFit`, :class:`PolishFit`); ``polish=False`` gives the swarm alone,
    as in the paper.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from soie._errors import InputError
from soie.fit.identifiability import report
from soie.fit.pso import SwarmResult, particle_swarm
from soie.fit.results import FitTargets, PolishFit, SeedSpread, SwarmFit, named
from soie.sim.human import HumanHyper

__all__ = [
    "PAPER_FREE",
    "PARAMETERS",
    "FitBounds",
    "FitTargets",
    "HyperFit",
    "ParameterFit",
    "PolishFit",
    "Predictor",
    "SeedSpread",
    "SwarmFit",
    "fit_hyper",
    "fit_parameters",
    "parse_free",
    "targets",
]

FloatArray = NDArray[np.float64]

#: The named parameters of the human SOIE model.
PARAMETERS: tuple[str, ...] = (
    "sharp_bias_deg",
    "noisy_bias_deg",
    "effort_weight",
    "stiffness_gain_per_rad",
)
#: The parameters the paper fits (kappa fixed).
PAPER_FREE: tuple[str, ...] = PARAMETERS[:3]
#: Other spellings accepted by :func:`parse_free`.
ALIASES = {"kappa": "stiffness_gain_per_rad", "R": "effort_weight", "r": "effort_weight"}
#: The parameters profiled by the identifiability check, each with the other held.
PROFILED: tuple[str, ...] = ("effort_weight", "stiffness_gain_per_rad")

#: ``predict(theta)``: parameter sets (P, k) -> (cocontraction Nm (P, C), error deg (P, C)).
Predictor = Callable[[FloatArray], tuple[FloatArray, FloatArray]]


def parse_free(text: str | Sequence[str], known: Sequence[str] = PARAMETERS) -> tuple[str, ...]:
    """Free parameter names from a comma list (or a sequence), aliases resolved.

    Parameters
    ----------
    text : str or sequence of str
        ``"effort_weight,stiffness_gain_per_rad"``; ``kappa`` and ``R`` are accepted.
    known : sequence of str
        The names allowed.

    Raises
    ------
    InputError
        For an unknown or repeated name, or none.
    """
    items = text.split(",") if isinstance(text, str) else list(text)
    out = []
    for raw in items:
        name = str(raw).strip()
        name = ALIASES.get(name, name)
        if name not in known:
            raise InputError(
                f"unknown parameter {raw!r} in the free list: use {', '.join(known)} (or kappa)"
            )
        if name in out:
            raise InputError(f"parameter {name} is given twice in the free list")
        out.append(name)
    if not out:
        raise InputError(f"no free parameter given: use some of {', '.join(known)}")
    return tuple(out)


@dataclass(frozen=True)
class FitBounds:
    """Search box of the fit, per parameter (each searched on a log10 scale).

    Attributes
    ----------
    sharp_bias_deg, noisy_bias_deg : (float, float)
        Sensing biases, deg.
    effort_weight : (float, float)
        R (dimensionless).
    stiffness_gain_per_rad : (float, float)
        kappa, Nm/rad of stiffness per Nm of cocontraction.
    """

    sharp_bias_deg: tuple[float, float] = (0.05, 10.0)
    noisy_bias_deg: tuple[float, float] = (0.05, 10.0)
    effort_weight: tuple[float, float] = (0.1, 100.0)
    stiffness_gain_per_rad: tuple[float, float] = (1.0, 100.0)

    def __post_init__(self) -> None:
        for name in PARAMETERS:
            lo, hi = (float(v) for v in getattr(self, name))
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
                raise InputError(
                    f"bounds of {name} must be 0 < low < high, got {getattr(self, name)!r}"
                )

    def get(self, name: str) -> tuple[float, float]:
        """(low, high) of a parameter of :data:`PARAMETERS`, in its units.

        Parameters
        ----------
        name : str
            One of :data:`PARAMETERS`.
        """
        if name not in PARAMETERS:
            raise InputError(f"no bounds for {name!r}: FitBounds has {', '.join(PARAMETERS)}")
        lo, hi = getattr(self, name)
        return float(lo), float(hi)

    def box(self) -> tuple[FloatArray, FloatArray]:
        """Corners of the paper's search box in the search coordinates of :func:`fit_hyper`.

        ``(log10(d_s / sqrt(R)), log10(d_n / sqrt(R)), log10 R)`` over every bias and R
        of the bounds.
        """
        return _Coords.make(PAPER_FREE, self.get).box()

    def to_hyper(self, x: FloatArray) -> FloatArray:
        """Search coordinates to (sharp bias, noisy bias, R), clipped to the bounds.

        Parameters
        ----------
        x : ndarray, shape (..., 3)
            Search coordinates.
        """
        return _Coords.make(PAPER_FREE, self.get).to_values(x)


@dataclass(frozen=True)
class _Coords:
    """Map between search coordinates and parameter values (see the module notes)."""

    names: tuple[str, ...]
    lo: FloatArray
    hi: FloatArray
    ratio: tuple[bool, ...]
    r_index: int | None

    @classmethod
    def make(cls, names: Sequence[str], bounds: Callable[[str], tuple[float, float]]) -> _Coords:
        names = tuple(names)
        r = names.index("effort_weight") if "effort_weight" in names else None
        ratio = tuple(r is not None and n.endswith("_bias_deg") for n in names)
        b = [bounds(n) for n in names]
        return cls(names, np.array([v[0] for v in b]), np.array([v[1] for v in b]), ratio, r)

    def box(self) -> tuple[FloatArray, FloatArray]:
        lo, hi = np.log10(self.lo), np.log10(self.hi)
        if self.r_index is not None:
            r_lo, r_hi = self.lo[self.r_index], self.hi[self.r_index]
            for i, rat in enumerate(self.ratio):
                if rat:
                    lo[i] = math.log10(self.lo[i] / math.sqrt(r_hi))
                    hi[i] = math.log10(self.hi[i] / math.sqrt(r_lo))
        return lo, hi

    def to_values(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        cols = [np.clip(10.0 ** x[..., i], self.lo[i], self.hi[i]) for i in range(len(self.names))]
        if self.r_index is not None:
            root = np.sqrt(cols[self.r_index])
            for i, rat in enumerate(self.ratio):
                if rat:
                    cols[i] = np.clip(10.0 ** x[..., i] * root, self.lo[i], self.hi[i])
        return np.stack(cols, axis=-1)


def _run_swarm(
    objective: Callable[[FloatArray], FloatArray],
    coords: _Coords,
    seed: int,
    n_particles: int,
    n_iter: int,
) -> SwarmResult:
    lo, hi = coords.box()
    return particle_swarm(
        objective,
        lo,
        hi,
        n_particles=n_particles,
        n_iter=n_iter,
        seed=seed,
        vectorized=True,
        patience=20,  # iterations without improvement before the swarm stops
    )


def _polish(
    residuals: Callable[[FloatArray], FloatArray], coords: _Coords, x0: FloatArray
) -> tuple[FloatArray, float]:
    """Bounded least squares (trust-region reflective) from x0; (x, objective)."""
    from scipy.optimize import least_squares

    lo, hi = coords.box()

    def scaled(x: FloatArray) -> FloatArray:
        r = residuals(coords.to_values(x[None, :]))[0]
        return np.asarray(r / math.sqrt(r.size))

    ls = least_squares(scaled, np.clip(x0, lo, hi), bounds=(lo, hi), diff_step=1e-5)
    x = np.asarray(ls.x, dtype=float)
    return x, float(np.mean(residuals(coords.to_values(x[None, :]))[0] ** 2))


@dataclass(frozen=True, eq=False)
class ParameterFit:
    """Result of :func:`fit_parameters`.

    Attributes
    ----------
    columns : tuple of str
        The parameters in the column order the prediction function receives: the free
        ones, then the fixed ones.
    free : tuple of str
    fixed : dict of str to float
        The fixed parameters' values, each in its parameter's unit (as ``predict`` takes it).
    values : dict of str to float
        Every parameter at the fit (free: the polished values; fixed: as given), each in its
        parameter's unit.
    objective : float
        Mean squared scaled residual at the fit (dimensionless).
    swarm : SwarmFit
    polished : PolishFit
    seed_spread : SeedSpread or None
        None when ``n_seeds`` < 2.
    identifiability : dict or None
        See :func:`fit_parameters`; None when not asked for.
    bounds : FitBounds
    """

    columns: tuple[str, ...]
    free: tuple[str, ...]
    fixed: dict[str, float]
    values: dict[str, float]
    objective: float
    swarm: SwarmFit
    polished: PolishFit
    seed_spread: SeedSpread | None = None
    identifiability: dict[str, Any] | None = None
    bounds: FitBounds = field(default_factory=FitBounds)

    def theta(self) -> FloatArray:
        """The fit as one parameter set in ``columns`` order, shape (k,)."""
        return np.array([self.values[n] for n in self.columns])


def targets(data: Any) -> FitTargets:
    """FitTargets of a human-human table (residual scale: the RMS of a measure's sds).

    Parameters
    ----------
    data : FitTargets or pandas.DataFrame
        Returned as is, or validated by
        :func:`soie.fit.human_data.validate_human_data`.
    """
    if isinstance(data, FitTargets):
        return data
    from soie.fit.human_data import validate_human_data

    df = validate_human_data(data)

    def scale(mean: FloatArray, sd: FloatArray) -> float:
        # The typical participant spread; the mean of the means when every sd is 0.
        s = math.sqrt(float(np.mean(sd**2)))
        if s > 0:
            return s
        m = float(np.mean(np.abs(mean)))
        return m if m > 0 else 1.0

    coc = df["cocontraction_mean_Nm"].to_numpy(dtype=float)
    err = df["error_mean_deg"].to_numpy(dtype=float)
    return FitTargets(
        coc,
        err,
        scale(coc, df["cocontraction_sd_Nm"].to_numpy(dtype=float)),
        scale(err, df["error_sd_deg"].to_numpy(dtype=float)),
        tuple(df["condition"]),
    )


def fit_parameters(
    predict: Predictor,
    data: Any,
    names: Sequence[str],
    *,
    fixed: Mapping[str, float] | None = None,
    bounds: FitBounds | Mapping[str, tuple[float, float]] | None = None,
    seed: int = 0,
    n_particles: int = 24,
    n_iter: int = 60,
    polish: bool = True,
    n_seeds: int = 5,
    identify: bool = True,
    profile_points: int = 25,
) -> ParameterFit:
    """Fit the named parameters of a model to condition means; swarm, polish and checks.

    The objective is the mean over conditions and the two measures of the squared scaled
    residual (:meth:`FitTargets.residuals`). Cost: ``n_particles * (n_iter + 1)`` parameter
    sets per swarm (evaluated ``n_particles`` at a time) times ``n_seeds`` swarms, plus the
    polish and, with ``identify``, ``2 k`` sets for the Hessian and up to
    ``2 profile_points`` least-squares re-optimisations for the profiles.

    Parameters
    ----------
    predict : callable
        ``predict(theta)`` for parameter sets ``theta``, shape (P, k) with columns
        ``(*names, *fixed)``, returns ``(cocontraction, error)``, each shape (P, C): Nm and
        deg per condition, in the order of the data's conditions.
    data : FitTargets or pandas.DataFrame
        The targets, or a human-human table
        (:func:`soie.fit.human_data.validate_human_data`; the residual scale of a
        measure is the RMS of its sds).
    names : sequence of str
        The free parameters (all > 0; searched in log10, see the module notes).
    fixed : mapping of str to float, optional
        Values of the model's other parameters (> 0), each in its parameter's unit, passed
        to ``predict`` after the free ones.
    bounds : FitBounds or mapping of name to (low, high), optional
        The box of every free parameter and of every profiled one (:class:`FitBounds`
        defaults for the names it has).
    seed : int
        Seed of the swarm; the seed spread uses ``seed, seed + 1, ...``.
    n_particles, n_iter : int
        Swarm size and iterations (:func:`soie.fit.pso.particle_swarm`).
    polish : bool
        Refine the swarm's best point by bounded least squares.
    n_seeds : int
        Swarms (without polish) for :class:`SeedSpread`; < 2: none.
    identify : bool
        Compute ``identifiability``: ``at`` (the fit), ``criterion``, ``analyses`` (the
        curvature :func:`soie.fit.identifiability.curvature` of the free set, of the free set
        with R and kappa added, and of R and kappa alone, each from both measures and from
        cocontraction alone), ``verdict`` (of the free set from both measures) and
        ``profiles`` (objective over a log grid of R with kappa held at the fit, and of kappa
        with R held, every other free parameter re-optimised).
    profile_points : int
        Grid points of each profile.

    Returns
    -------
    ParameterFit
    """
    free = parse_free(list(names), known=list(names))
    fix = {str(k): float(v) for k, v in (fixed or {}).items()}
    clash = sorted(set(fix) & set(free))
    if clash:
        raise InputError(f"parameter(s) {', '.join(clash)} are both free and fixed")
    if any(not (math.isfinite(v) and v > 0) for v in fix.values()):
        raise InputError(f"fixed parameter values must be finite and > 0, got {fix}")
    if isinstance(bounds, FitBounds) or bounds is None:
        fb = FitBounds() if bounds is None else bounds
        get = fb.get
    else:
        fb = FitBounds()
        extra = {str(k): (float(v[0]), float(v[1])) for k, v in bounds.items()}

        def get(name: str) -> tuple[float, float]:
            return extra[name] if name in extra else fb.get(name)

    fit_targets = targets(data)
    columns = (*free, *fix)
    fixed_row = np.array([fix[n] for n in fix])
    coords = _Coords.make(free, get)

    def full(theta: FloatArray) -> FloatArray:
        """Scaled residuals, shape (P, 2 C), of full parameter sets (P, k)."""
        coc, err = predict(theta)
        return fit_targets.residuals(coc, err)

    def free_residuals(v: FloatArray) -> FloatArray:
        rows = np.concatenate([v, np.broadcast_to(fixed_row, (v.shape[0], fixed_row.size))], 1)
        return full(rows)

    def objective(x: FloatArray) -> FloatArray:
        return np.asarray(np.mean(free_residuals(coords.to_values(x)) ** 2, axis=1))

    res = _run_swarm(objective, coords, int(seed), n_particles, n_iter)
    swarm = SwarmFit(named(free, coords.to_values(res.x)), float(res.fun), int(seed), res)
    x_best, f_best, improved = np.asarray(res.x, dtype=float), float(res.fun), False
    if polish:
        x_ls, f_ls = _polish(free_residuals, coords, x_best)
        if f_ls <= f_best:
            x_best, f_best, improved = x_ls, f_ls, True
    best = named(free, coords.to_values(x_best))
    polished = PolishFit(best, f_best, bool(polish), improved)
    spread = None
    if n_seeds >= 2:
        runs = [res] + [
            _run_swarm(objective, coords, int(seed) + i, n_particles, n_iter)
            for i in range(1, n_seeds)
        ]
        pts = np.array([coords.to_values(r.x) for r in runs])
        spread = SeedSpread(
            tuple(int(seed) + i for i in range(n_seeds)),
            {n: pts[:, j] for j, n in enumerate(free)},
            np.array([r.fun for r in runs]),
        )
    values = {**best, **fix}
    ident = None
    if identify:
        theta = np.array([values[n] for n in columns])
        pair = tuple(p for p in PROFILED if p in columns)
        m = 2 * fit_targets.cocontraction_Nm.size
        ident = report(full, theta, columns, free, get, m, pair, profile_points)
    return ParameterFit(
        columns=columns,
        free=free,
        fixed=fix,
        values=values,
        objective=f_best,
        swarm=swarm,
        polished=polished,
        seed_spread=spread,
        identifiability=ident,
        bounds=fb,
    )


# ------------------------------------------------------------------------------ older API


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
    """Minimise the mean squared residual over the paper's three hyper-parameters.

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
    coords = _Coords.make(PAPER_FREE, b.get)

    def objective(x: FloatArray) -> FloatArray:
        return np.asarray(np.mean(residuals(coords.to_values(x)) ** 2, axis=1))

    res = _run_swarm(objective, coords, seed, n_particles, n_iter)
    x_best, f_best, polished = np.asarray(res.x, dtype=float), float(res.fun), False
    if polish:
        x_ls, f_ls = _polish(residuals, coords, x_best)
        if f_ls <= f_best:
            x_best, f_best, polished = x_ls, f_ls, True
    h = coords.to_values(x_best)
    hyper = HumanHyper(
        sharp_bias_deg=float(h[0]), noisy_bias_deg=float(h[1]), effort_weight=float(h[2])
    )
    return HyperFit(hyper=hyper, objective=f_best, swarm=res, polished=polished, bounds=b)
