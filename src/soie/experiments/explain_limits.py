"""What the model fixes whatever the open settings are: closed forms and sweeps.

Where no setting inside the boxes reproduces the four printed stiffnesses
(:mod:`soie.experiments.explain`), these show the property of the model that prevents it:

- :func:`sharp_ratio`: the sharp robot (no own bias, SN and SS) has, in closed form,
  ``f(k_SN) / f(k_SS) = (mu_N / mu_S)^2`` with ``f(k) = k (H + k)^3``, whatever R, Q[0,0],
  rho and I are: the ratio of the two stiffnesses is fixed by the haptic means and H;
- :func:`noisy_cap`: the noisy robot (own bias 7.01 deg) under the paper's signs sits near
  the zero of its mean error, ``k0 = H mu / nu``, so that NN/NS tends to the same haptic
  ratio;
- :func:`ratio_sweeps`: SN/SS and NN/NS over each setting's box, the others held.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.optimize import brentq

from soie.experiments.explain_model import SETTINGS, TARGETS, settings_vector, stiffness_batch

__all__ = ["noisy_cap", "ratio_sweeps", "sharp_ratio"]


def ratio_sweeps(
    values: Mapping[str, float], reading: str = "paper", points: int = 9
) -> dict[str, Any]:
    """The two within-robot ratios SN/SS and NN/NS over each setting's box, others held.

    Parameters
    ----------
    values : mapping of str to float
        Where the others are held (the fit's values), each in its setting's unit
        (``Setting.unit``, :mod:`soie.experiments.explain_model`).
    reading : str
        The model reading.
    points : int
        Log-spaced points per box.

    Returns
    -------
    dict
        ``printed`` (the two ratios of the paper), and per setting ``grid``, ``SN/SS``,
        ``NN/NS`` (lists; NaN where a stiffness is 0), and the range of each ratio.
    """
    v = settings_vector(values)
    out: dict[str, Any] = {
        "printed": {
            "SN/SS": float(TARGETS[0] / TARGETS[1]),
            "NN/NS": float(TARGETS[3] / TARGETS[2]),
        }
    }
    for n, s in SETTINGS.items():
        grid = np.logspace(math.log10(s.low), math.log10(s.high), points)
        held = {k: x for k, x in v.items() if k != n}
        k = stiffness_batch(grid[:, None], (n,), reading, held)
        with np.errstate(divide="ignore", invalid="ignore"):
            a = np.where(k[:, 1] > 0, k[:, 0] / k[:, 1], np.nan)
            b = np.where(k[:, 2] > 0, k[:, 3] / k[:, 2], np.nan)
        out[n] = {
            "grid": grid.tolist(),
            "SN/SS": a.tolist(),
            "NN/NS": b.tolist(),
            "SN/SS_range": [float(np.nanmin(a)), float(np.nanmax(a))]
            if np.any(np.isfinite(a))
            else None,
            "NN/NS_range": [float(np.nanmin(b)), float(np.nanmax(b))]
            if np.any(np.isfinite(b))
            else None,
        }
    return out


def _f(k: float, h: float) -> float:
    """``k (h + k)^3``, (Nm/rad)^4: the closed-form optimality function of the sharp robot."""
    return k * (h + k) ** 3


def sharp_ratio(
    sn: float, ss: float, h: float = 17.32, haptic: tuple[float, float] = (2.56, 3.67)
) -> dict[str, float]:
    """What the sharp robot's closed form fixes: ``F = f(k_SN) / f(k_SS) = (mu_N / mu_S)^2``.

    With no own bias (SN, SS) and K = D = 0, the steady mean error is
    ``h mu / (h + k)`` (every reading's one-agent model; the same in ``paper`` and
    ``plant``). When it dominates the cost (the sensing and motor variance and the transient
    small), ``d/dk [q N h^2 mu^2 / (h + k)^2 + R N k^2 / c^2] = 0`` gives
    ``k (h + k)^3 = q c^2 h^2 mu^2 / R``, so that ``F`` depends on the haptic means alone:
    R, Q[0,0], rho and I cancel.

    Parameters
    ----------
    sn, ss : float
        Stiffness in SN and SS, Nm/rad.
    h : float
        Coupling stiffness, Nm/rad.
    haptic : (float, float)
        Sharp and noisy haptic means, deg.

    Returns
    -------
    dict
        ``F`` of the stiffnesses, ``F_haptic`` = (noisy / sharp)^2, ``implied_haptic_ratio``
        = sqrt(F), and ``implied_coupling_Nm_per_rad``: the h at which these stiffnesses
        give F = F_haptic (NaN when none in (0, 1e4)).
    """
    F = _f(sn, h) / _f(ss, h)
    target = (haptic[1] / haptic[0]) ** 2

    def gap(x: float) -> float:
        return _f(sn, x) / _f(ss, x) - target

    try:
        implied = float(brentq(gap, 1e-6, 1e4))
    except ValueError:
        implied = math.nan
    return {
        "F": float(F),
        "F_haptic": float(target),
        "implied_haptic_ratio": math.sqrt(F),
        "implied_coupling_Nm_per_rad": implied,
    }


def noisy_cap(
    ns: float,
    nn: float,
    h: float = 17.32,
    own_bias_deg: float = 7.01,
    haptic: tuple[float, float] = (2.56, 3.67),
) -> dict[str, float]:
    """What the noisy robot's closed form bounds under the ``paper`` reading.

    With own bias ``nu`` and haptic mean ``mu`` (paper's signs), the steady mean error is
    ``(h mu - k nu) / (h + k)``: zero at ``k0 = h mu / nu``. When the mean error dominates
    the cost, a stiffness above ``k0`` raises both the error and the effort, so lambda*
    stays below it whatever R, Q, rho and I are (the sensing variance moves it by a few
    percent at most; tested); as the effort weight falls, lambda* tends to ``k0`` and NN/NS
    to ``mu_N / mu_S``, the same haptic ratio that the sharp robot's SN/SS fixes
    (:func:`sharp_ratio`).

    Parameters
    ----------
    ns, nn : float
        Stiffness in NS and NN, Nm/rad.
    h : float
        Coupling stiffness, Nm/rad.
    own_bias_deg : float
        The noisy robot's own bias, deg.
    haptic : (float, float)
        Sharp and noisy haptic means, deg.

    Returns
    -------
    dict
        ``cap_NS``, ``cap_NN``: ``k0`` at the haptic means, Nm/rad; ``needed_sharp_deg``,
        ``needed_noisy_deg``: the least haptic means that put ``ns``, ``nn`` under the cap;
        ``ratio``: nn / ns.
    """
    return {
        "cap_NS_Nm_per_rad": h * haptic[0] / own_bias_deg,
        "cap_NN_Nm_per_rad": h * haptic[1] / own_bias_deg,
        "needed_sharp_deg": ns * own_bias_deg / h,
        "needed_noisy_deg": nn * own_bias_deg / h,
        "ratio": nn / ns,
    }
