"""The human-human experiment in the time domain: two sensing humans on the simulated Hi5.

Börner et al. (2022), which the paper fits in Fig. 3, joined 22 pairs through the Hi5 and
gave each partner a sharp (disk) or noisy (cloud of dots) view of a common target. Here
each pair is two simulated participants (:mod:`soie.sim.population`), each one a wrist on
a Hi5 handle (:mod:`soie.sim.wrist_trial`) that picks its cocontraction by SOIE from what it
senses and learns over the trials of a block (:mod:`soie.sim.senses`). The handles are
joined by the virtual spring (17.2 Nm/rad) and simulated at 1 kHz
(:func:`soie.sim.dyad.simulate_dyad`).

Protocol (our choices, stated; Börner et al.'s own protocol is not in the paper)
    Each pair runs four blocks, one per feedback pair (partner 0, partner 1): (S, N),
    (S, S), (N, S), (N, N), of ``DyadSettings.trials_per_block`` trials (10) of the
    human-robot target (``18.5 sin(3.04 t*) sin(2.51 t*)`` deg, 20 s). A participant's
    condition is *self-partner*: in block (S, N) partner 0 is in SN and partner 1 in NS.
    Every block starts from the prior of a perfect partner, as in the human-robot
    simulation, so blocks are independent and their order does not matter.

Measures
    Per participant and trial: tracking error (RMS of the handle's angle minus the target
    over the trial, deg) and cocontraction (the wrist's c, Nm, the model's true value, not an
    EMG estimate). A participant's value in a condition is the mean over the last
    ``DyadSettings.last_trials`` trials (4) of its blocks in that condition; a pair's
    value is the mean over its two participants' values in that condition (SS and NN: both
    partners of that block; SN and NS: one partner of each asymmetric block). The table
    gives the mean over pairs and its standard error (sd / sqrt(pairs)).

Random streams
    Trial ``j`` of block ``b`` of pair ``p``: partner ``i`` draws from its participant's
    ``rng(4, b, j)`` (stream 4: human-human trials): its cocontraction variation, then (partner 0
    only) the target's start phase, then its visual feedback and motor noise.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from soie._errors import InputError
from soie.analysis.metrics import rms_error
from soie.experiments.human_data import noise_pattern
from soie.model import DEG_PER_RAD
from soie.sim.dyad import DyadParams, DyadResult, simulate_dyad
from soie.sim.hi5 import SPRING_NM_PER_RAD, Hi5Params
from soie.sim.population import HumanPopulation, SimulatedHuman, draw_humans
from soie.sim.senses import PRIOR_TAU_S, RunningMean, felt_haptics, sensed_lambda, visual_sense
from soie.sim.target import HUMAN_ROBOT_TARGET, MultisineTarget, TargetSpec
from soie.sim.visual import DotCloud, SharpDisk
from soie.sim.wrist_trial import wrist_noise

__all__ = [
    "BLOCKS",
    "DyadSettings",
    "HumanHumanDyad",
    "block_lambdas",
    "condition_table",
    "dyad_settings",
    "dyad_summary",
    "pair_effects",
    "simulate_human_human",
    "simulate_round",
]

FloatArray = NDArray[np.float64]

#: The four blocks of a pair: (partner 0's feedback, partner 1's feedback).
BLOCKS: tuple[str, ...] = ("SN", "SS", "NS", "NN")


@dataclass(frozen=True)
class DyadSettings:
    """Set-up of the time-domain human-human experiment.

    Attributes
    ----------
    pairs : int
        Simulated pairs (22, as in Börner et al.).
    trials_per_block : int
        Trials of each of the four blocks (10).
    last_trials : int
        Trials at the end of a block that are measured (4).
    target : TargetSpec
        The target (the human-robot one, 20 s).
    hi5 : Hi5Params
        The handles (1 kHz control, 100 Hz recording).
    spring_Nm_per_rad : float
        Virtual spring k, Nm/rad. 17.2.
    disk, cloud : SharpDisk, DotCloud
        The sharp and noisy feedback.
    population : HumanPopulation
        The spread of the simulated participants.
    chunk_trials : int
        Trials simulated together (memory vs speed; results do not depend on it).
    haptic : {"white", "markov"}
        How a human models what it feels (:func:`soie.sim.senses.sensed_lambda`): white
        (default) or Gauss-Markov with the felt time scale.
    """

    pairs: int = 22
    trials_per_block: int = 10
    last_trials: int = 4
    target: TargetSpec = HUMAN_ROBOT_TARGET
    hi5: Hi5Params = field(default_factory=Hi5Params)
    spring_Nm_per_rad: float = SPRING_NM_PER_RAD
    disk: SharpDisk = field(default_factory=SharpDisk)
    cloud: DotCloud = field(default_factory=DotCloud)
    population: HumanPopulation = field(default_factory=HumanPopulation)
    chunk_trials: int = 176
    haptic: Literal["white", "markov"] = "white"

    def __post_init__(self) -> None:
        for name, low in (("pairs", 2), ("trials_per_block", 1), ("chunk_trials", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise InputError(f"{name} must be an integer >= {low}, got {v!r}")
        lt = self.last_trials
        if isinstance(lt, bool) or not isinstance(lt, int) or not 1 <= lt <= self.trials_per_block:
            raise InputError(f"last_trials must be an integer in [1, trials_per_block], got {lt!r}")
        if self.haptic not in ("white", "markov"):
            raise InputError(f"haptic must be 'white' or 'markov', got {self.haptic!r}")
        k = float(self.spring_Nm_per_rad)
        if not (math.isfinite(k) and k > 0):
            raise InputError(f"spring_Nm_per_rad must be finite and > 0, got {k!r}")


@dataclass(frozen=True, eq=False)
class HumanHumanDyad:
    """Output of :func:`simulate_human_human`.

    Attributes
    ----------
    trials : pandas.DataFrame
        One row per participant and trial: ``pair``, ``block``, ``trial_in_block``,
        ``partner`` (0, 1), ``participant``, ``condition`` (self-partner), ``lambda``,
        ``cocontraction_Nm``, ``error_deg``, the haptic estimate used
        (``haptic_bias_estimate_deg``, ``haptic_std_estimate_deg``) and what was felt
        (``felt_haptic_bias_deg``, ``felt_haptic_std_deg``).
    table : pandas.DataFrame
        :func:`condition_table` of ``trials``.
    settings : DyadSettings
    seed : int
    wall_time_s : float
    """

    trials: pd.DataFrame
    table: pd.DataFrame
    settings: DyadSettings
    seed: int
    wall_time_s: float

    def to_dict(self) -> dict[str, Any]:
        """``{condition: {error_deg: {mean, se}, cocontraction_Nm: {mean, se}, pairs}}``."""
        out: dict[str, Any] = {}
        for row in self.table.to_dict(orient="records"):
            out[str(row["condition"])] = {
                "error_deg": {
                    "mean": float(row["error_mean_deg"]),
                    "se": float(row["error_se_deg"]),
                },
                "cocontraction_Nm": {
                    "mean": float(row["cocontraction_mean_Nm"]),
                    "se": float(row["cocontraction_se_Nm"]),
                },
                "pairs": int(row["pairs"]),
            }
        return out


def condition_table(trials: pd.DataFrame, last_trials: int) -> pd.DataFrame:
    """Per condition: the mean over pairs of error and cocontraction, and its standard error.

    Parameters
    ----------
    trials : pandas.DataFrame
        ``HumanHumanDyad.trials``.
    last_trials : int
        The measured trials at the end of each block.

    Returns
    -------
    pandas.DataFrame
        ``condition`` (SN, SS, NS, NN), ``error_mean_deg``, ``error_se_deg``,
        ``error_sd_deg``, ``cocontraction_mean_Nm``, ``cocontraction_se_Nm``,
        ``cocontraction_sd_Nm``, ``pairs``; sd over pairs (ddof 1), se = sd / sqrt(pairs).
    """
    per_pair = _per_pair(trials, last_trials)
    rows = []
    for cond in BLOCKS:
        v = per_pair.loc[cond]
        n = len(v)
        e_sd = float(v["error_deg"].std(ddof=1))
        c_sd = float(v["cocontraction_Nm"].std(ddof=1))
        rows.append(
            {
                "condition": cond,
                "error_mean_deg": float(v["error_deg"].mean()),
                "error_se_deg": e_sd / math.sqrt(n),
                "error_sd_deg": e_sd,
                "cocontraction_mean_Nm": float(v["cocontraction_Nm"].mean()),
                "cocontraction_se_Nm": c_sd / math.sqrt(n),
                "cocontraction_sd_Nm": c_sd,
                "pairs": n,
            }
        )
    return pd.DataFrame(rows)


def _per_pair(trials: pd.DataFrame, last_trials: int) -> pd.DataFrame:
    per_block = int(trials["trial_in_block"].max()) + 1
    last = trials[trials["trial_in_block"] >= per_block - last_trials]
    return (
        last.groupby(["condition", "pair", "participant"])[["error_deg", "cocontraction_Nm"]]
        .mean()
        .groupby(["condition", "pair"])
        .mean()
    )


def pair_effects(trials: pd.DataFrame, last_trials: int) -> dict[str, dict[str, float]]:
    """The Fig. 3 effects of own and partner noise, per pair, with their standard errors.

    For each pair, ``own = (SN + SS)/2 - (NS + NN)/2`` (positive: the measure falls with
    own noise) and ``partner = (SN + NN)/2 - (SS + NS)/2`` (positive: it rises with the
    partner's noise), as :func:`soie.experiments.human_data.noise_pattern` on means; then
    their mean over pairs, standard error (sd / sqrt(pairs), ddof 1) and the two-sided
    one-sample t-test p value (scipy.stats.ttest_1samp) against 0.

    Parameters
    ----------
    trials : pandas.DataFrame
        ``HumanHumanDyad.trials``.
    last_trials : int
        The measured trials at the end of each block.

    Returns
    -------
    dict
        ``{measure: {own_noise_effect, own_noise_effect_se, own_noise_effect_p,
        partner_noise_effect, partner_noise_effect_se, partner_noise_effect_p}}`` for
        ``error_deg`` and ``cocontraction_Nm``.
    """
    from scipy import stats

    v = _per_pair(trials, last_trials)
    out: dict[str, dict[str, float]] = {}
    for col in ("error_deg", "cocontraction_Nm"):
        w = v[col].unstack("condition")
        effects = {
            "own_noise_effect": 0.5 * (w["SN"] + w["SS"]) - 0.5 * (w["NS"] + w["NN"]),
            "partner_noise_effect": 0.5 * (w["SN"] + w["NN"]) - 0.5 * (w["SS"] + w["NS"]),
        }
        d: dict[str, float] = {}
        for name, e in effects.items():
            x = e.to_numpy(dtype=float)
            d[name] = float(x.mean())
            d[f"{name}_se"] = float(x.std(ddof=1) / math.sqrt(x.size))
            d[f"{name}_p"] = float(stats.ttest_1samp(x, 0.0).pvalue)
        out[col] = d
    return out


def block_lambdas(
    humans: list[SimulatedHuman],
    noisy: NDArray[np.bool_],
    est: FloatArray,
    cloud: DotCloud,
    markov: bool = False,
) -> FloatArray:
    """lambda* of each (human, block) from its visual sense and haptic estimate, batched.

    Parameters
    ----------
    humans : list of SimulatedHuman
        One per learner.
    noisy : ndarray of bool, shape (n,)
        Whether each sees the noisy (cloud) feedback.
    est : ndarray, shape (n, 3)
        Each learner's haptic estimate: bias (deg), std (deg), time scale (s).
    cloud : DotCloud
        The noisy feedback.
    markov : bool
        Gauss-Markov haptic model (``DyadSettings.haptic == "markov"``).

    Returns
    -------
    ndarray, shape (n,)
        lambda*, Nm/deg.
    """
    vis = [visual_sense(bool(x), cloud=cloud) for x in noisy]
    return sensed_lambda(
        vis,
        est[:, 0],
        est[:, 1],
        np.array([h.hyper.effort_weight for h in humans]),
        wrist=[h.wrist for h in humans],
        haptic_tau_s=est[:, 2] if markov else None,
    )


def simulate_round(
    pairs: list[tuple[SimulatedHuman, SimulatedHuman]],
    blocks: list[int],
    trial: int,
    lam: FloatArray,
    s: DyadSettings,
) -> tuple[list[dict[str, Any]], DyadResult]:
    """Trial ``trial`` of the given (pair, block) list, as one batch.

    Parameters
    ----------
    pairs : list of (SimulatedHuman, SimulatedHuman)
        Partner 0 and partner 1 of each pair.
    blocks : list of int
        Each pair's block, an index into :data:`BLOCKS`.
    trial : int
        The trial's number in its block (0-based).
    lam : ndarray, shape (n, 2)
        Each partner's lambda*, Nm/deg (:func:`block_lambdas`).
    s : DyadSettings

    Returns
    -------
    (list of dict, soie.sim.dyad.DyadResult)
        One row per partner of each pair (partner 0's rows first), and the recorded
        samples of the batch.
    """
    n = len(pairs)
    hi5 = s.hi5
    dt = hi5.control_period_s
    sides: list[list[SimulatedHuman]] = [[p[0] for p in pairs], [p[1] for p in pairs]]
    gens = [[h.rng(4, b, trial) for h, b in zip(side, blocks, strict=True)] for side in sides]
    coc = np.empty((n, 2))
    for i in range(2):
        for k, (h, g) in enumerate(zip(sides[i], gens[i], strict=True)):
            coc[k, i] = float(h.cocontraction_Nm(lam[k, i], math.inf, g.standard_normal()))
    zeros = s.target.zeros()
    t0 = np.array([zeros[int(g.integers(0, zeros.size))] for g in gens[0]])
    nu = np.empty((round(s.target.duration_s / dt), n, 2))
    k_h = np.empty((n, 2))
    d_h = np.empty((n, 2))
    noisy = np.array([[BLOCKS[b][i] == "N" for i in range(2)] for b in blocks])
    for i in range(2):
        nu[:, :, i], k_h[:, i], d_h[:, i] = wrist_noise(
            sides[i],
            gens[i],
            coc[:, i],
            noisy[:, i],
            np.array([h.wrist.lag_s for h in sides[i]]),
            target=s.target,
            t0_s=t0,
            dt_s=dt,
            inertia_kgm2=hi5.inertia_kgm2,
            disk=s.disk,
            cloud=s.cloud,
        )
    res = simulate_dyad(
        MultisineTarget(s.target, t0),
        k_h,
        d_h,
        nu,
        params=DyadParams(hi5=hi5, spring_Nm_per_rad=s.spring_Nm_per_rad),
    )
    del nu
    tgt = res.target_rad * DEG_PER_RAD
    rows: list[dict[str, Any]] = []
    for i in range(2):
        err = np.asarray(rms_error(tgt, res.angle_rad[:, :, i] * DEG_PER_RAD, axis=0))
        felt = felt_haptics(
            res.interaction_torque_Nm[:, :, i], s.spring_Nm_per_rad, dt_s=hi5.record_period_s
        )
        for k, (pair_h, b) in enumerate(zip(pairs, blocks, strict=True)):
            own, other = BLOCKS[b][i], BLOCKS[b][1 - i]
            rows.append(
                {
                    "pair": pair_h[0].participant // 2,
                    "block": BLOCKS[b],
                    "trial_in_block": trial,
                    "partner": i,
                    "participant": sides[i][k].participant,
                    "condition": own + other,
                    "lambda": float(lam[k, i]),
                    "cocontraction_Nm": float(coc[k, i]),
                    "error_deg": float(err[k]),
                    "felt_haptic_bias_deg": float(felt.bias_deg[k]),
                    "felt_haptic_std_deg": float(felt.std_deg[k]),
                    "felt_haptic_tau_s": float(felt.tau_s[k]),
                    "saturated_steps": int(res.saturated_steps[k].sum()),
                }
            )
    return rows, res


def simulate_human_human(*, seed: int = 0, settings: DyadSettings | None = None) -> HumanHumanDyad:
    """Run the time-domain human-human experiment.

    Parameters
    ----------
    seed : int
        Root seed of the simulated participants (2 per pair) and their trials.
    settings : DyadSettings, optional

    Returns
    -------
    HumanHumanDyad
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    tic = time.perf_counter()
    s = DyadSettings() if settings is None else settings
    humans = draw_humans(2 * s.pairs, seed=int(seed), population=s.population)
    keys = [(p, b) for p in range(s.pairs) for b in range(len(BLOCKS))]
    pairs = [(humans[2 * p], humans[2 * p + 1]) for p, _ in keys]
    blocks = [b for _, b in keys]
    noisy = np.array([[BLOCKS[b][i] == "N" for i in range(2)] for b in blocks])
    # One learner per (pair, block, partner): the haptic bias and std it has felt.
    prior = [[0.0, pr[i].wrist.partner_std_deg, PRIOR_TAU_S] for pr in pairs for i in range(2)]
    learner = RunningMean(prior)
    rows: list[dict[str, Any]] = []
    for j in range(s.trials_per_block):
        est = learner.value.copy()
        flat_h = [pr[i] for pr in pairs for i in range(2)]
        lam = block_lambdas(flat_h, noisy.ravel(), est, s.cloud, s.haptic == "markov").reshape(
            -1, 2
        )
        new: list[dict[str, Any]] = []
        for c0 in range(0, len(keys), s.chunk_trials):
            sl = slice(c0, c0 + s.chunk_trials)
            new += simulate_round(pairs[sl], blocks[sl], j, lam[sl], s)[0]
        # Rows come side by side per chunk; index each by its learner (pair, block, partner).
        felt = np.full((len(prior), 3), math.nan)
        for r in new:
            learner_i = 2 * (r["pair"] * len(BLOCKS) + BLOCKS.index(r["block"])) + r["partner"]
            r["haptic_bias_estimate_deg"] = float(est[learner_i, 0])
            r["haptic_std_estimate_deg"] = float(est[learner_i, 1])
            r["haptic_tau_estimate_s"] = float(est[learner_i, 2])
            felt[learner_i] = (
                r["felt_haptic_bias_deg"],
                r["felt_haptic_std_deg"],
                r["felt_haptic_tau_s"],
            )
        learner.update(felt)
        rows += new
    trials = (
        pd.DataFrame.from_records(rows)
        .sort_values(["pair", "block", "trial_in_block", "partner"])
        .reset_index(drop=True)
    )
    table = condition_table(trials, s.last_trials)
    return HumanHumanDyad(
        trials=trials,
        table=table,
        settings=s,
        seed=int(seed),
        wall_time_s=time.perf_counter() - tic,
    )


def dyad_settings(quick: bool = False, pairs: int | None = None) -> DyadSettings:
    """The time-domain experiment's set-up: 22 pairs, or the quick 4 pairs x 6 trials.

    Parameters
    ----------
    quick : bool
        4 pairs, 6 trials per block of which the last 3 are measured (same code path).
    pairs : int, optional
        Overrides the number of pairs.

    Returns
    -------
    DyadSettings
    """
    s = DyadSettings(pairs=4, trials_per_block=6, last_trials=3) if quick else DyadSettings()
    return s if pairs is None else replace(s, pairs=pairs)


def dyad_summary(dyad: HumanHumanDyad, prediction: pd.DataFrame) -> dict[str, Any]:
    """The time-domain experiment's entries of ``summary.json``, beside the closed form.

    Parameters
    ----------
    dyad : HumanHumanDyad
        The simulated pairs.
    prediction : pandas.DataFrame
        The closed-form prediction (:func:`soie.experiments.human_human.predict_human_human`).

    Returns
    -------
    dict
        ``dyad`` (per condition ``error_deg`` and ``cocontraction_Nm``, each ``mean`` and
        ``se`` over pairs, and ``pairs``), ``dyad_pattern`` and ``dyad_error_pattern`` (the
        Fig. 3 effects of :func:`~soie.experiments.human_data.noise_pattern` on the means,
        with the per-pair standard errors and t-test p values of
        :func:`~soie.experiments.human_human_dyad.pair_effects`), ``dyad_vs_closed_form``
        (per condition both values and their ratio) and ``dyad_settings``.
    """
    table = dyad.table.rename(
        columns={"error_mean_deg": "error_deg", "cocontraction_mean_Nm": "cocontraction_Nm"}
    )
    effects = pair_effects(dyad.trials, dyad.settings.last_trials)
    coc_pat = {**noise_pattern(table, "cocontraction_Nm"), **effects["cocontraction_Nm"]}
    err_pat = {**noise_pattern(table, "error_deg"), **effects["error_deg"]}
    closed = {
        m: dict(zip(prediction["condition"], prediction[m].astype(float), strict=True))
        for m in ("error_deg", "cocontraction_Nm")
    }
    comparison: dict[str, Any] = {}
    for row in table.to_dict(orient="records"):
        c = str(row["condition"])
        if c not in closed["error_deg"]:
            continue
        comparison[c] = {}
        for m in ("error_deg", "cocontraction_Nm"):
            d, cf = float(row[m]), float(closed[m][c])
            # A closed-form value of 0 (no cocontraction) has no ratio.
            comparison[c][m] = {"dyad": d, "closed_form": cf, "ratio": d / cf if cf else math.nan}
    s = dyad.settings
    return {
        "dyad": dyad.to_dict(),
        "dyad_pattern": coc_pat,
        "dyad_error_pattern": err_pat,
        "dyad_vs_closed_form": comparison,
        "dyad_settings": {
            "pairs": s.pairs,
            "trials_per_block": s.trials_per_block,
            "last_trials": s.last_trials,
            "haptic": s.haptic,
            "seed": dyad.seed,
        },
    }
