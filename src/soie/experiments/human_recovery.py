"""Recovering R and kappa from the time-domain human-human experiment.

The swarm fit (:mod:`soie.fit.human_human`) is judged here on data it was not made from. The
data come from the time-domain dyad (:mod:`soie.experiments.human_human_dyad`): 22 pairs of
sensing humans on the 1 kHz Hi5, whose visual noise comes from the stimulus. There the
sensing biases are not generating parameters (a sensing human's own bias is 0), so the
parameters to recover are the effort weight R and the cocontraction gain kappa. Their
generating values are the cohort's typical ones, the medians of the log-normal spreads of
:class:`soie.sim.population.HumanPopulation` (R 4.02, kappa 10 Nm/rad per Nm).

The model fitted (:func:`stimulus_predictor`) is the one-agent closed form of a sensing human,
with its noise from the stimulus alone:

- the own channel: bias 0, Table I's white 0.05 deg, and for the cloud the Gauss-Markov
  disturbance of :func:`soie.sim.senses.visual_sense` (2.97 deg, 0.4 s);
- the haptic channel: the partner's stimulus in the same way, as the paper uses the partner's
  visual noise for the haptic noise.

The predicted cocontraction is ``lambda* (180/pi) / kappa`` Nm, and the predicted error is the
closed form's RMS error over the horizon (:func:`soie.sim.human.predicted_error_deg`). The
fit is :func:`soie.fit.human_human.fit_parameters` with free ``effort_weight`` and
``stiffness_gain_per_rad``.

Two fits per seed
    ``cocontraction_and_error``, the fit of Fig. 3 (both measures' condition means); and
    ``cocontraction``, the cocontraction means alone (the error residuals set to 0), because
    the closed form's error is structurally unlike the time-domain error (``docs/humans.md``).

Pass criterion (stated before any run)
    Each of R and kappa comes within 10 % of its generating value in every one of the seeds
    (5 by default, each a fresh cohort and its trials). Otherwise the identifiability check
    of the fit (the Gauss-Newton curvature and the profiles over R and kappa) and the fit's
    objective (the misfit at the optimum) show why.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from soie._errors import InputError
from soie.experiments.human_human_dyad import DyadSettings, HumanHumanDyad, simulate_human_human
from soie.fit.human_human import ParameterFit, fit_parameters
from soie.model import DEG_PER_RAD
from soie.params import CostParams
from soie.sim.human import WristParams, predicted_error_deg, soie_lambda
from soie.sim.population import HumanPopulation
from soie.sim.senses import visual_sense
from soie.sim.visual import DotCloud

__all__ = [
    "FITS",
    "FREE",
    "TOLERANCE",
    "Recovery",
    "dyad_data",
    "recover_from_dyad",
    "stimulus_predictor",
]

FloatArray = NDArray[np.float64]

#: The parameters recovered.
FREE: tuple[str, ...] = ("effort_weight", "stiffness_gain_per_rad")
#: The pass criterion: relative distance to the generating value in every seed.
TOLERANCE = 0.10


def stimulus_predictor(
    conditions: tuple[str, ...],
    *,
    wrist: WristParams | None = None,
    cost: CostParams | None = None,
    cloud: DotCloud | None = None,
) -> Callable[[FloatArray], tuple[FloatArray, FloatArray]]:
    """The closed form of a sensing human whose noise is the stimulus's.

    Parameters
    ----------
    conditions : tuple of str
        Self-partner conditions (SN, SS, NS, NN), C of them.
    wrist, cost : optional
        The SOIE agent and cost (defaults as :func:`soie.sim.human.soie_lambda`).
    cloud : DotCloud, optional
        The noisy stimulus (the paper's).

    Returns
    -------
    callable
        ``predict(theta)``, theta shape (P, 2) with columns (R, kappa), returns the
        cocontraction (Nm) and the RMS error (deg), each (P, C).
    """
    own = np.array(
        [visual_sense(c[0] == "N", cloud=cloud).cloud_std_deg for c in conditions], dtype=float
    )
    partner = np.array(
        [visual_sense(c[1] == "N", cloud=cloud).cloud_std_deg for c in conditions], dtype=float
    )
    tau = visual_sense(True, cloud=cloud).cloud_tau_s
    kw = dict(
        own_cloud_std_deg=own,
        own_cloud_tau_s=tau,
        partner_cloud_std_deg=partner,
        partner_cloud_tau_s=tau,
        wrist=wrist,
        cost=cost,
    )
    zeros = np.zeros(len(conditions))

    def predict(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        t = np.asarray(theta, dtype=float)
        r = np.broadcast_to(t[:, :1], (t.shape[0], zeros.size))
        lam = soie_lambda(zeros, zeros, r, **kw)  # type: ignore[arg-type]
        err = predicted_error_deg(zeros, zeros, lam, **kw)  # type: ignore[arg-type]
        return lam * DEG_PER_RAD / t[:, 1:2], err

    return predict


def dyad_data(dyad: HumanHumanDyad) -> pd.DataFrame:
    """The time-domain experiment's table in the human-human data format.

    Parameters
    ----------
    dyad : HumanHumanDyad

    Returns
    -------
    pandas.DataFrame
        ``condition``, ``cocontraction_mean_Nm``, ``cocontraction_sd_Nm``, ``error_mean_deg``,
        ``error_sd_deg`` (sds over pairs), ``n`` (pairs) and ``source`` (which says simulated).
    """
    t = dyad.table
    return pd.DataFrame(
        {
            "condition": t["condition"],
            "cocontraction_mean_Nm": t["cocontraction_mean_Nm"],
            "cocontraction_sd_Nm": t["cocontraction_sd_Nm"],
            "error_mean_deg": t["error_mean_deg"],
            "error_sd_deg": t["error_sd_deg"],
            "n": t["pairs"],
            "source": f"SIMULATED: time-domain dyad, seed {dyad.seed}",
        }
    )


#: The fits of each seed: which measures' means are fitted.
FITS: tuple[str, ...] = ("cocontraction_and_error", "cocontraction")


def _cocontraction_only(
    predict: Callable[[FloatArray], tuple[FloatArray, FloatArray]], error_deg: FloatArray
) -> Callable[[FloatArray], tuple[FloatArray, FloatArray]]:
    """The same model, its error prediction replaced by the data: zero error residuals."""

    def only(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        coc, _ = predict(theta)
        return coc, np.broadcast_to(error_deg, coc.shape).copy()

    return only


@dataclass(frozen=True, eq=False)
class Recovery:
    """Result of :func:`recover_from_dyad`.

    Attributes
    ----------
    truth : dict of str to float
        The generating values (the cohort's typical R and kappa).
    fits : dict of str to list of ParameterFit
        One fit per seed for each of :data:`FITS`.
    seeds : tuple of int
    data : list of pandas.DataFrame
        The fitted table of each seed (:func:`dyad_data`).
    """

    truth: dict[str, float]
    fits: dict[str, list[ParameterFit]]
    seeds: tuple[int, ...]
    data: list[pd.DataFrame]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: per parameter the recovered values (swarm and polished), bias, spread,
        the pass verdict by :data:`TOLERANCE`; the fits' objectives and identifiability."""
        out: dict[str, Any] = {
            "truth": dict(self.truth),
            "seeds": list(self.seeds),
            "tolerance": TOLERANCE,
            "criterion": (
                f"each of {', '.join(FREE)} within {TOLERANCE:.0%} of its generating value "
                f"in every one of the {len(self.seeds)} seeds"
            ),
        }
        for kind, fits in self.fits.items():
            entry: dict[str, Any] = {"parameters": {}}
            passed = True
            for name in FREE:
                pol = np.array([f.values[name] for f in fits])
                swarm = np.array([f.swarm.values[name] for f in fits])
                rel = pol / self.truth[name] - 1.0
                ok = bool(np.all(np.abs(rel) <= TOLERANCE))
                passed &= ok
                entry["parameters"][name] = {
                    "polished": pol.tolist(),
                    "swarm": swarm.tolist(),
                    "relative_error": rel.tolist(),
                    "bias": float(pol.mean() - self.truth[name]),
                    "relative_bias": float(pol.mean() / self.truth[name] - 1.0),
                    "sd": float(pol.std(ddof=1)) if pol.size > 1 else math.nan,
                    "passed": ok,
                }
            entry["passed"] = passed
            entry["objective"] = [f.objective for f in fits]
            entry["identifiability"] = fits[0].identifiability
            out[kind] = entry
        out["passed"] = bool(all(out[k]["passed"] for k in self.fits))
        out["data"] = [d.drop(columns="source").to_dict(orient="records") for d in self.data]
        return out


def recover_from_dyad(
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    *,
    settings: DyadSettings | None = None,
    n_particles: int = 16,
    n_iter: int = 30,
    identify: bool = True,
) -> Recovery:
    """Fit R and kappa to the time-domain experiment of each seed (module docstring).

    Parameters
    ----------
    seeds : sequence of int
        One cohort and its trials per seed.
    settings : DyadSettings, optional
        The experiment (22 pairs by default).
    n_particles, n_iter : int
        The swarm of each fit (polished by least squares; the swarm alone is reported too).
    identify : bool
        Run the identifiability checks on the first seed's fit.

    Returns
    -------
    Recovery
    """
    ss = tuple(int(s) for s in seeds)
    if not ss:
        raise InputError("give at least one seed")
    s = DyadSettings() if settings is None else settings
    pop = s.population if isinstance(s.population, HumanPopulation) else HumanPopulation()
    truth = {
        "effort_weight": float(pop.hyper.effort_weight),
        "stiffness_gain_per_rad": float(pop.wrist.stiffness_gain_per_rad),
    }
    fits: dict[str, list[ParameterFit]] = {k: [] for k in FITS}
    data: list[pd.DataFrame] = []
    for i, seed in enumerate(ss):
        table = dyad_data(simulate_human_human(seed=seed, settings=s))
        predict = stimulus_predictor(tuple(table["condition"]), wrist=pop.wrist, cloud=s.cloud)
        err = table["error_mean_deg"].to_numpy(dtype=float)
        for kind, model in zip(FITS, (predict, _cocontraction_only(predict, err)), strict=True):
            fits[kind].append(
                fit_parameters(
                    model,
                    table,
                    FREE,
                    seed=seed,
                    n_particles=n_particles,
                    n_iter=n_iter,
                    n_seeds=1,
                    identify=identify and i == 0,
                )
            )
        data.append(table)
    return Recovery(truth=truth, fits=fits, seeds=ss, data=data)
