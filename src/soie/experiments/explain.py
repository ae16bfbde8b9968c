"""Fit the settings the paper leaves open to its four printed human-robot stiffnesses.

The model is :func:`soie.experiments.explain_model.stiffness`: the robot's SOIE stiffness in
SN, SS, NS, NN as a function of the settings of
:data:`~soie.experiments.explain_model.SETTINGS`, under a reading. The fit
(:func:`fit_settings`) works in log10 coordinates of the free settings inside their boxes
and minimises the mean squared *relative* residual ``(k - k_printed) / k_printed`` (so
that SN's 40.93 does not outweigh NS's 8.74):

- a deterministic bounded least-squares fit (:func:`scipy.optimize.least_squares`, trust
  region reflective, finite-difference step 1e-3 in log10: lambda* is resolved to about
  1e-6, so the step keeps that noise near 1e-3 of a derivative) from several starts: Table
  I's values and the first points of an unscrambled Halton sequence over the box;
- soie's particle swarm (:func:`soie.fit.pso.particle_swarm`, seeded) over the same box,
  polished by the same least squares.

The best of these is the fit. **Exact fit**: every residual within
:data:`~soie.experiments.explain_model.PRINT_TOLERANCE` (0.005 Nm/rad, half a unit of the
last printed digit). **Identifiability** is judged the way ``soie fit-human`` judges it
(:func:`soie.fit.identifiability.curvature`: the Gauss-Newton ``J'J`` in ln-setting
coordinates, a direction with eigenvalue under 1e-6 of the largest is degenerate), and each
free setting is **profiled** over its box with the others re-optimised
(:func:`soie.fit.identifiability.profile`); a profile whose rise over the whole box stays
under the print precision (:data:`FLAT_RMS`) is flat, and its setting is not identified
either.

:func:`choose_free` picks the default free set from the Jacobian at Table I's values (see
its notes). What the model fixes whatever the settings are is
:mod:`soie.experiments.explain_limits` (docs/explain.md).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.stats import qmc

from soie._errors import InputError
from soie.experiments.explain_model import (
    CONDITIONS,
    PRINT_TOLERANCE,
    SETTINGS,
    TARGETS,
    check_free,
    settings_vector,
    stiffness_batch,
)
from soie.fit.identifiability import curvature, log_jacobian, profile
from soie.fit.pso import particle_swarm
from soie.readings import check_reading

__all__ = [
    "FLAT_RMS",
    "LS_DIFF_STEP",
    "FitOptions",
    "SettingsFit",
    "choose_free",
    "fit_settings",
]

FloatArray = NDArray[np.float64]

#: Finite-difference step of the least squares, in log10 of a setting (module notes).
LS_DIFF_STEP = 1e-3
#: A profile is flat when the root of its rise over the box, a relative stiffness, is below
#: this: the print precision over the largest target (0.005 / 40.93 = 1.2e-4), i.e. no value
#: of the setting in its box moves the fit by what the paper's digits could show.
FLAT_RMS = PRINT_TOLERANCE / float(np.max(TARGETS))
#: Penalty residual of a setting set soie's parameters reject (never the best).
_BAD = 10.0


@dataclass(frozen=True)
class FitOptions:
    """How hard the fit works.

    Attributes
    ----------
    starts : int
        Least-squares starts: Table I's values and ``starts - 1`` Halton points.
    particles, iterations : int
        Swarm size and iterations of the particle swarm (0 particles: no swarm).
    profile_points : int
        Grid points of each profile, log-spaced over the box.
    sweep_points : int
        Points of each ratio sweep (:func:`~soie.experiments.explain_limits.ratio_sweeps`).
    seed : int
        Seed of the swarm.
    max_nfev : int
        Evaluation limit of each least-squares run.
    """

    starts: int = 4
    particles: int = 12
    iterations: int = 15
    profile_points: int = 9
    sweep_points: int = 9
    seed: int = 0
    max_nfev: int = 200

    @classmethod
    def quick(cls, seed: int = 0) -> FitOptions:
        """Fewer starts, a small swarm and short profiles, through the same code.

        Parameters
        ----------
        seed : int
            Seed of the swarm.

        Returns
        -------
        FitOptions
            Two starts, six particles for four iterations, five-point profiles and sweeps.
        """
        return cls(
            starts=2,
            particles=6,
            iterations=4,
            profile_points=5,
            sweep_points=5,
            seed=seed,
            max_nfev=60,
        )


@dataclass(frozen=True, eq=False)
class SettingsFit:
    """The fit of the free settings to four stiffness targets under one reading.

    Attributes
    ----------
    reading : str
        The model reading.
    free : tuple of str
        The fitted settings.
    fixed : dict of str to float
        The settings held (Table I unless given), each in its setting's unit
        (``Setting.unit``, :mod:`soie.experiments.explain_model`).
    fitted : dict of str to float
        The best values of the free settings, in their units.
    targets, model, model_table_i : ndarray, shape (4,)
        The targets, the model at the fit and at Table I's values, Nm/rad.
    objective : float
        Mean squared relative residual at the fit (dimensionless).
    runs : list of dict
        Every least-squares start and the swarm: ``method``, ``start``, ``end``,
        ``objective``, ``nfev``.
    curvature : dict
        :func:`soie.fit.identifiability.curvature` of the free settings at the fit.
    profiles : dict
        Per free setting: ``grid``, ``objective``, ``rise_rms``, ``flat``, ``argmin``,
        ``reoptimised`` and ``ridge_points`` (grid points within :data:`FLAT_RMS` of the
        minimum: more than one is a ridge, the setting not pinned by the targets).
    """

    reading: str
    free: tuple[str, ...]
    fixed: dict[str, float]
    fitted: dict[str, float]
    targets: FloatArray
    model: FloatArray
    model_table_i: FloatArray
    objective: float
    runs: list[dict[str, Any]]
    curvature: dict[str, Any]
    profiles: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def residuals(self) -> FloatArray:
        """Model minus target at the fit, Nm/rad, shape (4,)."""
        return self.model - self.targets

    @property
    def exact_fit(self) -> bool:
        """Every residual within the print precision (0.005 Nm/rad)."""
        return bool(np.all(np.abs(self.residuals) <= PRINT_TOLERANCE))

    @property
    def identified(self) -> dict[str, bool]:
        """Per free setting: identified by the curvature check; its profile not flat, no ridge."""
        verdict = self.curvature.get("verdict", {})
        prof = self.profiles
        return {
            n: verdict.get(n) == "identified"
            and not prof.get(n, {}).get("flat", False)
            and prof.get(n, {}).get("ridge_points", 1) <= 1
            for n in self.free
        }

    @property
    def values(self) -> dict[str, float]:
        """Every setting at the fit: the fitted ones over the fixed ones and Table I."""
        return settings_vector({**self.fixed, **self.fitted})

    def to_dict(self) -> dict[str, Any]:
        """JSON form: ``free``, ``fitted``, ``residuals``, ``exact_fit``, ``profiles``, ..."""
        res = self.residuals
        return {
            "reading": self.reading,
            "free": list(self.free),
            "fitted": dict(self.fitted),
            "fixed": dict(self.fixed),
            "bounds": {n: [SETTINGS[n].low, SETTINGS[n].high] for n in self.free},
            "units": {n: SETTINGS[n].unit for n in self.free},
            "targets_Nm_per_rad": dict(zip(CONDITIONS, self.targets.tolist(), strict=True)),
            "model_Nm_per_rad": dict(zip(CONDITIONS, self.model.tolist(), strict=True)),
            "table_i_Nm_per_rad": dict(zip(CONDITIONS, self.model_table_i.tolist(), strict=True)),
            "residuals": {
                "Nm_per_rad": dict(zip(CONDITIONS, res.tolist(), strict=True)),
                "relative": dict(zip(CONDITIONS, (res / self.targets).tolist(), strict=True)),
                "max_abs_Nm_per_rad": float(np.max(np.abs(res))),
                "objective": self.objective,
            },
            "exact_fit": self.exact_fit,
            "exact_fit_criterion": (
                f"every |residual| <= {PRINT_TOLERANCE} Nm/rad (print precision)"
            ),
            "identified": self.identified,
            "curvature": self.curvature,
            "profiles": self.profiles,
            "runs": self.runs,
        }


def _residual_fn(
    free: Sequence[str], reading: str, fixed: Mapping[str, float], targets: FloatArray
) -> Callable[[FloatArray], FloatArray]:
    """Settings (P, k) -> relative residuals (P, 4); a rejected set gives :data:`_BAD`."""

    def fn(thetas: FloatArray) -> FloatArray:
        k = stiffness_batch(thetas, free, reading, fixed)
        r = (k - targets) / targets
        return np.where(np.isfinite(r), r, _BAD)

    return fn


def _halton(k: int, n: int) -> FloatArray:
    """The first ``n`` points after the origin of an unscrambled Halton sequence, (n, k)."""
    if n <= 0:
        return np.empty((0, k))
    return np.asarray(qmc.Halton(d=k, scramble=False).random(n + 1)[1:], dtype=float)


def fit_settings(
    free: Sequence[str] | str,
    *,
    reading: str = "paper",
    targets: Sequence[float] | FloatArray | None = None,
    fixed: Mapping[str, float] | None = None,
    options: FitOptions | None = None,
    profiles: bool = True,
) -> SettingsFit:
    """Fit the free settings to four stiffness targets (module notes).

    Parameters
    ----------
    free : str or sequence of str
        Settings of :data:`~soie.experiments.explain_model.SETTINGS` (1 to 4).
    reading : {"paper", "plant", "dyad"}
        The model reading.
    targets : array_like, shape (4,), optional
        Stiffness in SN, SS, NS, NN, Nm/rad, each > 0; the paper's by default.
    fixed : mapping of str to float, optional
        Values of settings that are not free (Table I for the rest), each in its setting's
        unit (``Setting.unit``, :mod:`soie.experiments.explain_model`).
    options : FitOptions, optional
        Starts, swarm, profile points, seed.
    profiles : bool
        Profile each free setting (the costly part).

    Returns
    -------
    SettingsFit
    """
    names = check_free(free)
    name = check_reading(reading)
    opts = FitOptions() if options is None else options
    tg = TARGETS.copy() if targets is None else np.asarray(targets, dtype=float)
    if tg.shape != (len(CONDITIONS),) or not np.all(np.isfinite(tg)) or np.any(tg <= 0):
        raise InputError("targets must be four positive stiffnesses (SN, SS, NS, NN), Nm/rad")
    held = {k: float(v) for k, v in (fixed or {}).items() if k not in names}
    settings_vector(held)  # names checked
    res = _residual_fn(names, name, held, tg)
    lo = np.log10([SETTINGS[n].low for n in names])
    hi = np.log10([SETTINGS[n].high for n in names])

    def scaled(x: FloatArray) -> FloatArray:
        return np.asarray(res(10.0 ** x[None, :])[0] / math.sqrt(tg.size))

    def solve(x0: FloatArray, method: str) -> tuple[FloatArray, dict[str, Any]]:
        ls = least_squares(
            scaled,
            np.clip(x0, lo, hi),
            bounds=(lo, hi),
            diff_step=LS_DIFF_STEP,
            max_nfev=opts.max_nfev,
        )
        run = {
            "method": method,
            "start": dict(zip(names, (10.0**x0).tolist(), strict=True)),
            "end": dict(zip(names, (10.0**ls.x).tolist(), strict=True)),
            "objective": 2.0 * float(ls.cost),
            "nfev": int(ls.nfev),
        }
        return np.asarray(ls.x, dtype=float), run

    table_i = np.log10([SETTINGS[n].table_i for n in names])
    starts = [table_i, *(lo + u * (hi - lo) for u in _halton(len(names), opts.starts - 1))]
    best: tuple[float, FloatArray] = (math.inf, table_i)
    runs = []
    for i, x0 in enumerate(starts):
        x, run = solve(x0, "least_squares" if i else "least_squares (Table I start)")
        runs.append(run)
        if run["objective"] < best[0]:
            best = (run["objective"], x)
    if opts.particles > 0:
        sw = particle_swarm(
            lambda X: np.mean(res(10.0**X) ** 2, axis=1),
            lo,
            hi,
            n_particles=opts.particles,
            n_iter=opts.iterations,
            seed=opts.seed,
            vectorized=True,
        )
        x, run = solve(np.asarray(sw.x, dtype=float), "particle_swarm + least_squares")
        run.update(swarm_objective=float(sw.fun), swarm_evals=int(sw.n_evals))
        runs.append(run)
        if run["objective"] < best[0]:
            best = (run["objective"], x)
    theta = 10.0 ** best[1]
    jac = log_jacobian(lambda t: res(t) / math.sqrt(tg.size), theta)
    fit = SettingsFit(
        reading=name,
        free=names,
        fixed=held,
        fitted=dict(zip(names, theta.tolist(), strict=True)),
        targets=tg,
        model=stiffness_batch(theta[None, :], names, name, held)[0],
        model_table_i=stiffness_batch(
            np.array([[SETTINGS[n].table_i for n in names]]), names, name, held
        )[0],
        objective=best[0],
        runs=runs,
        curvature=curvature(jac, names),
        profiles={},
    )
    if profiles:
        fit.profiles.update(_profiles(res, theta, names, opts.profile_points))
    return fit


def _profiles(
    res: Callable[[FloatArray], FloatArray], theta: FloatArray, names: tuple[str, ...], n: int
) -> dict[str, dict[str, Any]]:
    """Each free setting profiled over its box, the others re-optimised from the fit."""
    out = {}
    for i, name in enumerate(names):
        s = SETTINGS[name]
        grid = np.logspace(math.log10(s.low), math.log10(s.high), n)
        others = [j for j in range(len(names)) if j != i]
        obj = profile(
            res,
            theta,
            i,
            grid,
            reoptimise=others,
            bounds={j: (SETTINGS[names[j]].low, SETTINGS[names[j]].high) for j in others},
        )
        rise = float(np.max(obj) - np.min(obj))
        k = int(np.argmin(obj))
        out[name] = {
            "kind": "profile" if others else "slice",
            "grid": grid.tolist(),
            "objective": obj.tolist(),
            "reoptimised": [names[j] for j in others],
            "fit": float(theta[i]),
            "argmin": float(grid[k]),
            "min_objective": float(obj[k]),
            "rise_rms": math.sqrt(rise),
            "ridge_points": int(np.sum(np.sqrt(np.maximum(obj - obj[k], 0.0)) < FLAT_RMS)),
            "flat": bool(math.sqrt(rise) < FLAT_RMS),
            "unit": s.unit,
        }
    return out


def choose_free(reading: str = "paper", *, sizes: Sequence[int] = (3, 2)) -> dict[str, Any]:
    """The default free set: the settings the targets identify best, by a computed criterion.

    At Table I's values, ``J`` is the Jacobian of the four relative residuals with respect
    to ln(setting) (:func:`soie.fit.identifiability.log_jacobian`), each column times the
    ln-width of its box, ``ln(high / low)``: how much the four stiffnesses move when the
    setting crosses its whole box. For every subset of ``sizes[0]`` settings, the smallest
    singular value of its columns is the change of the four stiffnesses (relative, root sum
    of squares) in the subset's worst-determined direction. The subset with the largest one
    is taken when ``soie fit-human``'s curvature check (eigenvalue ratio >= 1e-6) identifies
    all its settings; otherwise the best subset of the next size.

    Parameters
    ----------
    reading : str
        The model reading.
    sizes : sequence of int
        Subset sizes to try, in order of preference (default three, then two).

    Returns
    -------
    dict
        ``free`` (the chosen names), ``fourth`` (each other setting added to them, by the
        same score, best first), ``criterion`` (text), ``column_norms`` (per setting,
        the change across its box), ``ranking`` (per size, the best five subsets with
        their smallest singular value) and ``curvature`` of the chosen set.
    """
    name = check_reading(reading)
    names = tuple(SETTINGS)
    theta = np.array([SETTINGS[n].table_i for n in names])
    res = _residual_fn(names, name, {}, TARGETS)
    jac = log_jacobian(res, theta)
    width = np.array([math.log(SETTINGS[n].high / SETTINGS[n].low) for n in names])
    scaled = jac * width[None, :]
    ranking: dict[str, list[dict[str, Any]]] = {}
    chosen: tuple[str, ...] = ()
    chosen_curv: dict[str, Any] = {}
    for size in sizes:
        scores = []
        for combo in itertools.combinations(range(len(names)), size):
            sv = np.linalg.svd(scaled[:, combo], compute_uv=False)
            scores.append((float(sv[-1]), combo))
        scores.sort(key=lambda t: -t[0])
        ranking[str(size)] = [
            {"free": [names[j] for j in c], "min_singular_value": s} for s, c in scores[:5]
        ]
        best = scores[0][1]
        curv = curvature(jac[:, best], [names[j] for j in best])
        if not chosen and all(v == "identified" for v in curv["verdict"].values()):
            chosen, chosen_curv = tuple(names[j] for j in best), curv
    if not chosen:  # nothing passes: the best pair of the last size tried
        chosen = tuple(ranking[str(sizes[-1])][0]["free"])
        chosen_curv = curvature(jac[:, [names.index(n) for n in chosen]], chosen)
    idx = [names.index(n) for n in chosen]
    fourth = sorted(
        (
            (float(np.linalg.svd(scaled[:, [*idx, j]], compute_uv=False)[-1]), names[j])
            for j in range(len(names))
            if j not in idx
        ),
        reverse=True,
    )
    return {
        "free": list(chosen),
        "fourth": [{"add": n, "min_singular_value": s} for s, n in fourth],
        "criterion": (
            "largest smallest-singular-value of the Jacobian of the four relative residuals "
            "in ln(setting), each column scaled by ln(high/low) of its box, at Table I's "
            f"values; size {sizes[0]} when soie fit-human's curvature check identifies every "
            "setting of the best subset, else the next size"
        ),
        "column_norms": {n: float(np.linalg.norm(scaled[:, j])) for j, n in enumerate(names)},
        "ranking": ranking,
        "curvature": chosen_curv,
    }
