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
  disturbance of :func:`soie.sim.senses.visual_sense` (2.97 deg, 0.370 s);
- the haptic channel: the partner's stimulus in the same way, as the paper uses the partner's
  visual noise for the haptic noise.

The predicted cocontraction is ``lambda* (180/pi) / kappa`` Nm, and the predicted error is the
closed form's RMS error over the horizon (:func:`soie.sim.human.predicted_error_deg`). The
fit is :func:`soie.fit.human_human.fit_parameters` with free ``effort_weight`` and
``stiffness_gain_per_rad``.

Four fits per seed (:data:`FITS`)
    ``stimulus``: the model above, fitted to both measures' condition means as in Fig. 3; the
    recovery's verdict is this fit's. Three diagnostics say why it fails when it does:
    ``stimulus_cocontraction`` fits the cocontraction means alone (the error residuals set to
    0), because the closed form's error is structurally unlike the time-domain error
    (``docs/humans.md``); ``felt`` and ``felt_cocontraction`` replace the haptic channel by
    the white std the hands felt (``haptic_std_deg`` of :func:`dyad_data`, which a lab can
    measure with the torque sensor), the noise the simulated humans chose from.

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
    haptic_std_deg: Sequence[float] | None = None,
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
    haptic_std_deg : sequence of float, optional
        Per condition, a white haptic std in place of the partner's stimulus (the ``felt``
        model: what the hands felt, as a lab measures it from the torque sensor), deg.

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
    kw: dict[str, Any] = dict(
        own_cloud_std_deg=own,
        own_cloud_tau_s=tau,
        partner_cloud_std_deg=partner,
        partner_cloud_tau_s=tau,
        wrist=wrist,
        cost=cost,
    )
    lam_kw = dict(kw)
    if haptic_std_deg is not None:
        felt = np.asarray(haptic_std_deg, dtype=float)
        if felt.shape != (len(conditions),):
            raise InputError("give one haptic std per condition")
        kw["partner_cloud_std_deg"] = lam_kw["partner_cloud_std_deg"] = np.zeros(felt.size)
        lam_kw["partner_std_deg"] = felt
    zeros = np.zeros(len(conditions))

    def predict(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        t = np.asarray(theta, dtype=float)
        r = np.broadcast_to(t[:, :1], (t.shape[0], zeros.size))
        lam = soie_lambda(zeros, zeros, r, **lam_kw)
        # The error's haptic white std stays Table I's: predicted_error_deg takes the wrist's.
        err = predicted_error_deg(zeros, zeros, lam, **kw)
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
        ``error_sd_deg`` (sds over pairs), ``n`` (pairs), ``haptic_std_deg`` (the mean haptic
        std estimate the humans chose from in the measured trials) and ``source`` (which says
        simulated).
    """
    t = dyad.table
    tr = dyad.trials
    last = tr[tr["trial_in_block"] >= tr["trial_in_block"].max() + 1 - dyad.settings.last_trials]
    felt = last.groupby("condition")["haptic_std_estimate_deg"].mean()
    return pd.DataFrame(
        {
            "condition": t["condition"],
            "cocontraction_mean_Nm": t["cocontraction_mean_Nm"],
            "cocontraction_sd_Nm": t["cocontraction_sd_Nm"],
            "error_mean_deg": t["error_mean_deg"],
            "error_sd_deg": t["error_sd_deg"],
            "n": t["pairs"],
            "haptic_std_deg": [float(felt[c]) for c in t["condition"]],
            "source": f"SIMULATED: time-domain dyad, seed {dyad.seed}",
        }
    )


#: The fits of each seed: the model (``stimulus``: the haptic noise is the partner's
#: stimulus; ``felt``: the haptic std the hands felt) and the means fitted (``_cocontraction``:
#: the cocontraction alone, the error residuals set to 0).
FITS: tuple[str, ...] = ("stimulus", "stimulus_cocontraction", "felt", "felt_cocontraction")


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
        The generating values by name of :data:`FREE` (the cohort's typical R,
        dimensionless, and kappa, Nm/rad per Nm).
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
                lo, hi = fits[0].bounds.get(name)
                # On the box's edge the local curvature says nothing about identifiability.
                edge = [bool(min(abs(v / lo - 1), abs(v / hi - 1)) < 1e-6) for v in pol]
                passed &= ok
                entry["parameters"][name] = {
                    "polished": pol.tolist(),
                    "swarm": swarm.tolist(),
                    "relative_error": rel.tolist(),
                    "bias": float(pol.mean() - self.truth[name]),
                    "relative_bias": float(pol.mean() / self.truth[name] - 1.0),
                    "sd": float(pol.std(ddof=1)) if pol.size > 1 else math.nan,
                    "at_bound": edge,
                    "bounds": [lo, hi],
                    "passed": ok,
                }
            entry["passed"] = passed
            entry["objective"] = [f.objective for f in fits]
            entry["identifiability"] = fits[0].identifiability
            out[kind] = entry
        # The verdict is the stated fit's; the other three are diagnostics of why.
        out["passed"] = bool(out[FITS[0]]["passed"])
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
    pop = s.population
    truth = {
        "effort_weight": float(pop.hyper.effort_weight),
        "stiffness_gain_per_rad": float(pop.wrist.stiffness_gain_per_rad),
    }
    fits: dict[str, list[ParameterFit]] = {k: [] for k in FITS}
    data: list[pd.DataFrame] = []
    for i, seed in enumerate(ss):
        table = dyad_data(simulate_human_human(seed=seed, settings=s))
        conds = tuple(table["condition"])
        err = table["error_mean_deg"].to_numpy(dtype=float)
        stim = stimulus_predictor(conds, wrist=pop.wrist, cloud=s.cloud)
        felt = stimulus_predictor(
            conds, wrist=pop.wrist, cloud=s.cloud, haptic_std_deg=table["haptic_std_deg"].tolist()
        )
        models = (stim, _cocontraction_only(stim, err), felt, _cocontraction_only(felt, err))
        for kind, model in zip(FITS, models, strict=True):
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
