"""The human SOIE model of a human-human condition: lambda*, cocontraction and error, batched.

Condition XY (self-partner) gives a participant the own sensing bias of feedback X and the
haptic bias of feedback Y (:func:`~soie.experiments.human_data.condition_biases`); all P x C
impedance choices of P parameter sets in C conditions are one batched SOIE optimisation
(:func:`soie.sim.human.soie_lambda`). :func:`condition_predictor` gives the prediction
function of :func:`soie.fit.human_human.fit_parameters` over the four named parameters
(:data:`soie.fit.human_human.PARAMETERS`), cocontraction ``lambda (180/pi) / kappa`` Nm.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from soie.experiments.human_data import CONDITIONS, check_conditions, condition_biases
from soie.model import DEG_PER_RAD
from soie.params import CostParams
from soie.sim.human import (
    HumanHyper,
    WristParams,
    cocontraction_from_lambda,
    predicted_error_deg,
    soie_lambda,
)

__all__ = ["condition_predictor", "noise_masks", "predict_conditions", "predict_human_human"]

FloatArray = NDArray[np.float64]


def noise_masks(conditions: tuple[str, ...]) -> tuple[FloatArray, FloatArray]:
    """1.0 where a condition's own (first mask) or partner's (second) feedback is noisy.

    Parameters
    ----------
    conditions : tuple of str
        Upper-case conditions, shape (C,) of each mask.
    """
    own_noisy = np.array([c[0] == "N" for c in conditions], dtype=float)
    partner_noisy = np.array([c[1] == "N" for c in conditions], dtype=float)
    return own_noisy, partner_noisy


def predict_conditions(
    sharp_bias_deg: ArrayLike,
    noisy_bias_deg: ArrayLike,
    effort_weight: ArrayLike,
    conditions: tuple[str, ...],
    *,
    wrist: WristParams,
    cost: CostParams,
    reading: str = "paper",
) -> tuple[FloatArray, FloatArray]:
    """lambda* and predicted error of P hyper-parameter sets in C conditions, batched.

    Condition XY gives the own bias of feedback X and the haptic bias of feedback Y
    (:func:`~soie.experiments.human_data.condition_biases`); all P x C impedance choices are one
    batched SOIE optimisation (:func:`soie.sim.human.soie_lambda`).

    Parameters
    ----------
    sharp_bias_deg, noisy_bias_deg : array_like, shape (P,)
        The sensing biases of each set, deg.
    effort_weight : array_like, shape (P,)
        R of each set (dimensionless), > 0.
    conditions : tuple of str
        Upper-case conditions of :data:`~soie.fit.human_data.CONDITIONS`.
    wrist : WristParams
        The human SOIE agent.
    cost : CostParams
        The cost (Q, horizon).
    reading : {"paper", "plant"}
        The one-agent reading of the model (:func:`soie.sim.human.soie_lambda`).

    Returns
    -------
    lam, error_deg : ndarray, shape (P, C)
        lambda* (dimensionless) and the RMS error over the horizon
        (:func:`soie.sim.human.predicted_error_deg`), deg.
    """
    own_n, par_n = noise_masks(conditions)
    s = np.asarray(sharp_bias_deg, dtype=float)[:, None]
    n = np.asarray(noisy_bias_deg, dtype=float)[:, None]
    own = s + (n - s) * own_n
    partner = s + (n - s) * par_n
    r = np.broadcast_to(np.asarray(effort_weight, dtype=float)[:, None], own.shape)
    lam = soie_lambda(own, partner, r, wrist=wrist, cost=cost, reading=reading)
    err = predicted_error_deg(own, partner, lam, wrist=wrist, cost=cost, reading=reading)
    return lam, err


def predict_human_human(
    hyper: HumanHyper | None = None,
    *,
    wrist: WristParams | None = None,
    cost: CostParams | None = None,
    conditions: tuple[str, ...] = CONDITIONS,
    reading: str = "paper",
) -> pd.DataFrame:
    """SOIE's cocontraction and tracking error in each human-human condition.

    Parameters
    ----------
    hyper : HumanHyper, optional
        Sensing biases and effort weight (Table I: 2.56, 3.67 deg, 4.02).
    wrist : WristParams, optional
        The human SOIE agent and the cocontraction gain kappa.
    cost : CostParams, optional
        Paper defaults.
    conditions : tuple of str
        A subset of :data:`~soie.fit.human_data.CONDITIONS`.
    reading : {"paper", "plant"}
        The one-agent reading of the model (:func:`soie.sim.human.soie_lambda`).

    Returns
    -------
    pandas.DataFrame
        One row per condition: ``condition``, ``own_bias_deg``, ``partner_bias_deg``,
        ``lambda``, ``stiffness_Nm_per_rad``, ``cocontraction_Nm``, ``error_deg``.
    """
    h = HumanHyper() if hyper is None else hyper
    w = WristParams() if wrist is None else wrist
    c = CostParams() if cost is None else cost
    conds = check_conditions(conditions)
    lam, err = predict_conditions(
        np.array([h.sharp_bias_deg]),
        np.array([h.noisy_bias_deg]),
        np.array([h.effort_weight]),
        conds,
        wrist=w,
        cost=c,
        reading=reading,
    )
    own = [condition_biases(k, h.sharp_bias_deg, h.noisy_bias_deg) for k in conds]
    return pd.DataFrame(
        {
            "condition": list(conds),
            "own_bias_deg": [o for o, _ in own],
            "partner_bias_deg": [p for _, p in own],
            "lambda": lam[0],
            "stiffness_Nm_per_rad": lam[0] * DEG_PER_RAD,
            "cocontraction_Nm": cocontraction_from_lambda(
                lam[0], gain_per_rad=w.stiffness_gain_per_rad
            ),
            "error_deg": err[0],
        }
    )


def condition_predictor(
    conditions: tuple[str, ...],
    columns: Sequence[str],
    *,
    wrist: WristParams | None = None,
    cost: CostParams | None = None,
    reading: str = "paper",
) -> Callable[[FloatArray], tuple[FloatArray, FloatArray]]:
    """The prediction function of the human model over its four named parameters.

    Parameters
    ----------
    conditions : tuple of str
        The C conditions (upper-case).
    columns : sequence of str
        The order of the columns of the parameter sets: each of ``sharp_bias_deg``,
        ``noisy_bias_deg``, ``effort_weight``, ``stiffness_gain_per_rad`` once.
    wrist, cost : optional
        The model; the wrist's own ``stiffness_gain_per_rad`` is not used (kappa is a
        column).
    reading : {"paper", "plant"}
        As :func:`predict_conditions`.

    Returns
    -------
    callable
        ``predict(theta)``, theta shape (P, 4) in ``columns`` order, returns the
        cocontraction ``lambda (180/pi) / kappa`` (Nm) and the error (deg), each (P, C).
    """
    w = WristParams() if wrist is None else wrist
    c = CostParams() if cost is None else cost
    cols = list(columns)
    i_s, i_n, i_r, i_k = (
        cols.index(n)
        for n in ("sharp_bias_deg", "noisy_bias_deg", "effort_weight", "stiffness_gain_per_rad")
    )

    def predict(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        t = np.asarray(theta, dtype=float)
        lam, err = predict_conditions(
            t[:, i_s], t[:, i_n], t[:, i_r], conditions, wrist=w, cost=c, reading=reading
        )
        return lam * DEG_PER_RAD / t[:, i_k][:, None], err

    return predict
