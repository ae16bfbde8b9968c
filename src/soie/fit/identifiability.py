"""Which parameters of a least-squares fit the data determine: local curvature and profiles.

Two checks at a fitted parameter vector ``theta`` (all parameters positive):

Curvature
    ``J`` is the Jacobian of the scaled residuals ``r / sqrt(M)`` (whose squared norm is the
    objective, the mean squared scaled residual) with respect to ``ln theta``, by central
    differences of step :data:`LOG_STEP`. ``J'J`` is the Gauss-Newton approximation of half
    the objective's Hessian in log-parameter coordinates (dimensionless: a change of 1 in
    ``ln theta_i`` is a change of ``theta_i`` by a factor e). An eigenvalue below
    :data:`DEGENERATE_RATIO` times the largest (condition number above 1e6) marks a
    *degenerate* direction: moving along its eigenvector changes the objective by less than
    1e-6 of what the best-determined direction does, which the data cannot resolve. A
    parameter is *not identified* when a degenerate eigenvector has a component above
    :data:`COMPONENT_CUT` on it; the combinations ``theta_j / theta_i ** (v_j / v_i)`` are
    constant along that direction ``v`` and so are what the data determine instead.

Profiles
    The objective over a grid of one parameter (log-spaced over its box), the chosen others
    re-optimised by bounded least squares from the fit (a *profile*), or, when none is
    re-optimised, held at the fit (a *slice*).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "COMPONENT_CUT",
    "DEGENERATE_RATIO",
    "LOG_STEP",
    "curvature",
    "log_jacobian",
    "profile",
    "report",
]

FloatArray = NDArray[np.float64]

#: Eigenvalue of J'J, relative to the largest, below which a direction is degenerate.
DEGENERATE_RATIO = 1e-6
#: |component| of a degenerate eigenvector above which its parameter is not identified.
COMPONENT_CUT = 0.1
#: Central-difference step in ln(parameter). lambda* is resolved to about 1e-6 relative, so
#: 1e-2 keeps that noise at 1e-4 of a derivative while the O(h^2) truncation is also ~1e-4;
#: eigenvalue ratios down to about 1e-8 are then resolved, below the 1e-6 criterion.
LOG_STEP = 1e-2


def log_jacobian(
    residuals: Callable[[FloatArray], FloatArray], theta: FloatArray, *, step: float = LOG_STEP
) -> FloatArray:
    """Jacobian of ``residuals`` with respect to ``ln theta`` by central differences.

    Parameters
    ----------
    residuals : callable
        Maps parameter sets, shape (P, k), to residuals, shape (P, M). Called once, with
        P = 2 k.
    theta : ndarray, shape (k,)
        The point, every entry > 0.
    step : float
        Step in ln(theta), dimensionless (a relative step of about ``step`` in theta).

    Returns
    -------
    ndarray, shape (M, k)
        ``d r / d ln theta``.
    """
    t = np.asarray(theta, dtype=float)
    k = t.size
    logs = np.repeat(np.log(t)[None, :], 2 * k, axis=0)
    for i in range(k):
        logs[2 * i, i] += step
        logs[2 * i + 1, i] -= step
    r = np.asarray(residuals(np.exp(logs)), dtype=float)
    return np.stack([(r[2 * i] - r[2 * i + 1]) / (2 * step) for i in range(k)], axis=1)


def _exponent(v: float) -> str:
    return f"{v:.3g}"


def curvature(
    jac: FloatArray, names: Sequence[str], *, ratio: float = DEGENERATE_RATIO
) -> dict[str, Any]:
    """Eigen-analysis of ``J'J`` and the verdict per parameter (see the module notes).

    Parameters
    ----------
    jac : ndarray, shape (M, k)
        ``d r / d ln theta`` of the scaled residuals (:func:`log_jacobian`, columns chosen).
    names : sequence of str, length k
        The parameters of the columns.
    ratio : float
        Relative eigenvalue (over the largest, dimensionless) below which a direction is
        degenerate; :data:`DEGENERATE_RATIO`.

    Returns
    -------
    dict
        ``parameters``; ``eigenvalues`` ascending (dimensionless); ``eigenvectors``, one
        list over ``parameters`` per eigenvalue, in the same order; ``relative_eigenvalues``
        (each over the largest); ``condition_number``; ``degenerate`` (how many);
        ``verdict`` (``"identified"`` or ``"not identified"`` per parameter);
        ``degenerate_directions`` (text: the powers moved together) and
        ``identifiable_combinations`` (text, constant along the degenerate directions).
    """
    h = jac.T @ jac
    vals, vecs = np.linalg.eigh(h)
    vals = np.maximum(vals, 0.0)  # round-off can make a zero eigenvalue slightly negative
    top = float(vals[-1]) if vals.size and vals[-1] > 0 else 1.0
    rel = vals / top
    degenerate = [i for i in range(vals.size) if rel[i] < ratio]
    verdict = {}
    for j, name in enumerate(names):
        weak = any(abs(vecs[j, i]) > COMPONENT_CUT for i in degenerate)
        verdict[name] = "not identified" if weak else "identified"
    directions, combos = [], []
    for i in degenerate:
        v = vecs[:, i] / np.max(np.abs(vecs[:, i]))
        piv = int(np.argmax(np.abs(v)))
        directions.append(
            " ".join(
                f"{n}^{_exponent(v[j])}" for j, n in enumerate(names) if abs(v[j]) > COMPONENT_CUT
            )
        )
        for j, n in enumerate(names):
            if j != piv and abs(v[j]) > COMPONENT_CUT:
                combos.append(f"{n} / {names[piv]}^{_exponent(v[j] / v[piv])}")
    cond = float(vals[-1] / vals[0]) if vals[0] > 0 else math.inf
    return {
        "parameters": list(names),
        "eigenvalues": [float(v) for v in vals],
        "eigenvectors": [[float(x) for x in vecs[:, i]] for i in range(vals.size)],
        "relative_eigenvalues": [float(v) for v in rel],
        "condition_number": cond,
        "degenerate": len(degenerate),
        "verdict": verdict,
        "degenerate_directions": directions,
        "identifiable_combinations": combos,
    }


def profile(
    objective: Callable[[FloatArray], FloatArray],
    theta: FloatArray,
    index: int,
    grid: FloatArray,
    *,
    reoptimise: Sequence[int] = (),
    bounds: Mapping[int, tuple[float, float]] | None = None,
) -> FloatArray:
    """The objective along a grid of parameter ``index``, others re-optimised or held.

    Parameters
    ----------
    objective : callable
        Maps parameter sets, shape (P, k), to scaled residuals, shape (P, M); the objective
        is their mean square.
    theta : ndarray, shape (k,)
        The fit; every parameter not profiled nor re-optimised is held at it.
    index : int
        The profiled parameter.
    grid : ndarray, shape (G,)
        Its values.
    reoptimise : sequence of int
        Parameters re-optimised at each grid point, by bounded least squares in log10
        coordinates from the fit (empty: a slice, one batched evaluation).
    bounds : mapping of int to (float, float), optional
        Box of each re-optimised parameter (required for those).

    Returns
    -------
    ndarray, shape (G,)
        The objective at each grid point (dimensionless).
    """
    t = np.asarray(theta, dtype=float)
    g = np.asarray(grid, dtype=float)
    sets = np.repeat(t[None, :], g.size, axis=0)
    sets[:, index] = g
    if not reoptimise:
        return np.asarray(np.mean(objective(sets) ** 2, axis=1), dtype=float)
    from scipy.optimize import least_squares

    idx = list(reoptimise)
    b = {} if bounds is None else bounds
    lo = np.log10([b[i][0] for i in idx])
    hi = np.log10([b[i][1] for i in idx])
    out = np.empty(g.size)
    for p in range(g.size):
        base = sets[p].copy()

        def scaled(x: FloatArray, base: FloatArray = base) -> FloatArray:
            row = base.copy()
            row[idx] = 10.0**x
            r = objective(row[None, :])[0]
            return np.asarray(r / math.sqrt(r.size))

        x0 = np.clip(np.log10(t[idx]), lo, hi)
        ls = least_squares(scaled, x0, bounds=(lo, hi), diff_step=1e-5)
        out[p] = 2.0 * float(ls.cost)  # cost = 0.5 * sum(scaled^2) = 0.5 * objective
    return out


def report(
    full: Callable[[FloatArray], FloatArray],
    theta: FloatArray,
    columns: Sequence[str],
    free: Sequence[str],
    bounds: Callable[[str], tuple[float, float]],
    n_residuals: int,
    pair: Sequence[str],
    n_points: int = 25,
) -> dict[str, Any]:
    """Curvature analyses and profiles of a fit: the ``identifiability`` of a fit's JSON.

    Parameters
    ----------
    full : callable
        Parameter sets (P, k), columns ``columns``, to scaled residuals (P, M): the first
        M / 2 the cocontraction's, the rest the error's.
    theta : ndarray, shape (k,)
        The fit.
    columns : sequence of str
        Names of the k parameters.
    free : sequence of str
        The fitted ones.
    bounds : callable
        ``bounds(name) -> (low, high)``, the box of a profiled or re-optimised parameter.
    n_residuals : int
        M.
    pair : sequence of str
        The parameters profiled, each with the others of ``pair`` held at the fit and
        every other free parameter re-optimised (R and kappa for the human model).
    n_points : int
        Grid points per profile, log-spaced over the box.

    Returns
    -------
    dict
        ``criterion``, ``threshold``, ``component_cut``, ``coordinates``, ``at`` (the fit),
        ``analyses`` (:func:`curvature` of the free set, of it with ``pair`` added, and of
        ``pair`` alone, each from both measures and from cocontraction alone, with
        ``measures``), ``verdict`` (of the free set from both measures), ``profiles`` (per
        profiled parameter: ``kind`` profile or slice, ``grid``, ``objective``, ``held``,
        ``reoptimised``, ``fit``, ``argmin``, ``min_objective``, ``log10_step``) and
        ``summary`` (one sentence per analysis).
    """
    m = int(n_residuals)
    c = m // 2
    columns = tuple(columns)
    free = tuple(free)
    get = bounds
    pair = list(pair)
    jac = log_jacobian(lambda t: full(t) / math.sqrt(m), theta)
    sets: list[tuple[str, ...]] = [free]
    for s in (tuple(dict.fromkeys([*free, *pair])), tuple(pair)):
        if len(s) and s not in sets:
            sets.append(s)
    analyses = []
    for measures, rows in (
        ("cocontraction+error", slice(0, m)),
        ("cocontraction", slice(0, c)),
    ):
        for s in sets:
            cols = [columns.index(n) for n in s]
            # Only cocontraction rows: rescale so the objective is their mean square.
            scale = 1.0 if rows.stop == m else math.sqrt(m / c)
            a = curvature(jac[rows][:, cols] * scale, s)
            analyses.append({"measures": measures, **a})
    profiles = {}
    for p in pair:
        other = [q for q in pair if q != p]
        reopt = [n for n in free if n not in pair]
        lo, hi = get(p)
        grid = np.logspace(math.log10(lo), math.log10(hi), n_points)
        idx = columns.index(p)
        obj = profile(
            full,
            theta,
            idx,
            grid,
            reoptimise=[columns.index(n) for n in reopt],
            bounds={columns.index(n): get(n) for n in reopt},
        )
        k = int(np.argmin(obj))
        profiles[p] = {
            "kind": "profile" if reopt else "slice",
            "grid": [float(v) for v in grid],
            "objective": [float(v) for v in obj],
            "held": {q: float(theta[columns.index(q)]) for q in other},
            "reoptimised": reopt,
            "fit": float(theta[idx]),
            "argmin": float(grid[k]),
            "min_objective": float(obj[k]),
            "log10_step": float((math.log10(hi) - math.log10(lo)) / (n_points - 1)),
        }
    main = analyses[0]
    return {
        "criterion": (
            f"Gauss-Newton J'J of the scaled residuals in ln(parameter) coordinates; a "
            f"direction with eigenvalue < {DEGENERATE_RATIO:g} of the largest is degenerate, "
            f"a parameter with |component| > {COMPONENT_CUT:g} on one is not identified"
        ),
        "threshold": DEGENERATE_RATIO,
        "component_cut": COMPONENT_CUT,
        "coordinates": "natural log of each parameter",
        "at": {n: float(v) for n, v in zip(columns, theta, strict=True)},
        "analyses": analyses,
        "verdict": dict(main["verdict"]),
        "profiles": profiles,
        "summary": [_sentence(a) for a in analyses],
    }


def _sentence(a: dict[str, Any]) -> str:
    """One line: what the analysis says can and cannot be fitted."""
    ok = [n for n, v in a["verdict"].items() if v == "identified"]
    bad = [n for n, v in a["verdict"].items() if v != "identified"]
    ratio = min(a["relative_eigenvalues"])
    text = f"from {a['measures']} means, fitting {{{', '.join(a['parameters'])}}}: "
    if not bad:
        text += f"all identified (smallest eigenvalue ratio {ratio:.2g})"
    else:
        text += f"not identified: {', '.join(bad)} (eigenvalue ratio {ratio:.2g})"
        if ok:
            text += f"; identified: {', '.join(ok)}"
        if a["identifiable_combinations"]:
            text += f"; identifiable instead: {'; '.join(a['identifiable_combinations'])}"
    return text
