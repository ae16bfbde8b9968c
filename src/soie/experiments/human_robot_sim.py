"""The trials of the human-robot experiment, simulated in batches.

A Hi5 handle under SOIE or high-impedance control (HIC) is joined by the virtual spring
(17.2 Nm/rad) to a handle held by a simulated participant (:mod:`soie.sim.human`, with the
visual feedback of :mod:`soie.sim.visual`); both track the target
``18.5 sin(3.04 t*) sin(2.51 t*)`` deg for 20 s. :class:`HumanRobotSettings` is the set-up;
:func:`simulate_trials` runs any set of trials whose robot gains are set. The protocol around
them is :func:`soie.experiments.human_robot.run_human_robot`.

Simulation
    :func:`soie.sim.dyad.simulate_dyad` runs both handles at 1 kHz with the exact
    zero-order-hold step, saturation and the watchdog, recording at 100 Hz. Handle 0 is the
    robot (the controller law of :mod:`soie.control.controller`); handle 1 is the wrist,
    whose command about its own reference is passed as an equivalent sensing noise
    (:func:`soie.sim.wrist_trial.dyad_reference_noise_rad`, exact sample by sample). Solo trials
    have no spring. Every trial draws its noise from its own stream
    (``SeedSequence(seed, spawn_key=(participant, 2, trial))``), so the results do not
    depend on how trials are batched.

Measures per trial
    Human and robot tracking error (eq. e:error, deg), the robot's predicted target
    ``eta~ + tau / K`` (e:prediction) and its RMS error, the RMS interaction torque, and
    the human effort (e:humaneffort) from synthetic EMG: flexor/extensor torques
    ``c + max(+-u, 0)`` -> EMG -> envelope -> the participant's calibration fitted from
    their simulated calibration holds -> ``mean(tau_f + |tau_e|)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, MutableMapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from soie._errors import InputError
from soie.analysis.emg import cocontraction, envelope, human_effort
from soie.analysis.metrics import rms, rms_error
from soie.experiments.protocol import CalibrationResult, TrialSpec
from soie.model import DEG_PER_RAD
from soie.params import SOIEParams, paper_defaults
from soie.readings import check_reading
from soie.sim.dyad import DyadParams, simulate_dyad
from soie.sim.emg import muscle_torques, synthetic_muscle_emg
from soie.sim.hi5 import SPRING_NM_PER_RAD, Hi5Params
from soie.sim.human import effective_partner_bias_deg, soie_lambda
from soie.sim.population import SimulatedHuman
from soie.sim.senses import (
    PRIOR_TAU_S,
    HapticSense,
    RunningMean,
    felt_haptics,
    sensed_lambda,
    visual_sense,
)
from soie.sim.target import HUMAN_ROBOT_TARGET, MultisineTarget, TargetSpec
from soie.sim.visual import DotCloud, SharpDisk
from soie.sim.wrist_trial import wrist_noise

__all__ = ["HumanRobotSettings", "TrialBatch", "simulate_trials"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class HumanRobotSettings:
    """Set-up of the simulated human-robot experiment.

    Attributes
    ----------
    target : TargetSpec
        The human-robot target (alpha 3.04, beta 2.51 rad/s, 20 s).
    hi5 : Hi5Params
        The handles (1 kHz control, 100 Hz recording, saturation, sensor range).
    spring_Nm_per_rad : float
        Virtual spring k, Nm/rad. 17.2.
    robot_std_deg : float
        Robot sensing noise std per sample, deg. 0.05.
    disk, cloud : SharpDisk, DotCloud
        The human's sharp and noisy visual feedback.
    soie : SOIEParams
        The robot's SOIE model (paper defaults).
    hic : {"sn", "map_max"}
        The HIC stiffness: SN's SOIE stiffness (``"sn"``, the paper's HIC) or the largest
        stiffness of the 0-7 x 0-7 deg impedance map (``"map_max"``); see
        :func:`soie.experiments.human_robot.robot_gains`.
    human : {"senses", "formula"}
        How the simulated human picks its cocontraction. ``"senses"`` (default): SOIE on what
        it senses, learnt over the trials of a block (:mod:`soie.sim.senses`): own bias 0,
        the cloud as a Gauss-Markov disturbance, the haptic bias and std felt as ``tau / k``
        in the previous trials. ``"formula"``: the former labelled comparison, SOIE on the
        own bias of its hyper-parameters and a haptic bias computed from the robot's bias
        and stiffness (:func:`soie.sim.human.effective_partner_bias_deg`), with the extra
        cocontraction of :class:`soie.sim.human.LearningCurve`.
    haptic : {"white", "markov"}
        How the sensing human models what it feels (:func:`soie.sim.senses.sensed_lambda`):
        the std of ``tau / k`` as white noise per step (default), or as a Gauss-Markov
        disturbance with the felt time scale (the comparison without that choice).
    reading : {"paper", "plant", "dyad"}
        The reading of the model that picks the robot's SOIE impedance (and the HIC, which
        is derived from it): :mod:`soie.readings`; ``"paper"`` by default.
    chunk_trials : int
        Trials simulated together (memory vs speed; results do not depend on it).
    emg_fs_hz : float
        EMG rate, Hz. 100.
    samples : {"figure", "all", "none"}
        Which trials keep their 100 Hz samples: the last trial of every block
        ("figure", for Fig. 4D; the last is the highest ``trial_in_block`` among the trials
        simulated together, so a one-trial call keeps its trial), every trial, or none.
    """

    target: TargetSpec = HUMAN_ROBOT_TARGET
    hi5: Hi5Params = field(default_factory=Hi5Params)
    spring_Nm_per_rad: float = SPRING_NM_PER_RAD
    robot_std_deg: float = 0.05
    disk: SharpDisk = field(default_factory=SharpDisk)
    cloud: DotCloud = field(default_factory=DotCloud)
    soie: SOIEParams = field(default_factory=paper_defaults)
    hic: Literal["sn", "map_max"] = "sn"
    human: Literal["senses", "formula"] = "senses"
    haptic: Literal["white", "markov"] = "white"
    reading: str = "paper"
    chunk_trials: int = 360
    emg_fs_hz: float = 100.0
    samples: Literal["figure", "all", "none"] = "figure"

    def __post_init__(self) -> None:
        if self.hic not in ("sn", "map_max"):
            raise InputError(f"hic must be 'sn' or 'map_max', got {self.hic!r}")
        check_reading(self.reading)
        if self.human not in ("senses", "formula"):
            raise InputError(f"human must be 'senses' or 'formula', got {self.human!r}")
        if self.haptic not in ("white", "markov"):
            raise InputError(f"haptic must be 'white' or 'markov', got {self.haptic!r}")
        if self.samples not in ("figure", "all", "none"):
            raise InputError(f"samples must be 'figure', 'all' or 'none', got {self.samples!r}")
        if (
            isinstance(self.chunk_trials, bool)
            or not isinstance(self.chunk_trials, int)
            or self.chunk_trials < 1
        ):
            raise InputError(f"chunk_trials must be an integer >= 1, got {self.chunk_trials!r}")
        for name in ("spring_Nm_per_rad", "robot_std_deg"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be finite and >= 0, got {v!r}")


@dataclass(frozen=True, eq=False)
class TrialBatch:
    """Output of :func:`simulate_trials`.

    Attributes
    ----------
    trials : pandas.DataFrame
        One row per trial (the :class:`~soie.experiments.protocol.TrialSpec` fields plus
        the measures).
    samples : pandas.DataFrame
        100 Hz samples of the kept trials: ``participant``, ``index``, ``time_s``,
        ``target_deg``, ``human_deg``, ``robot_deg``, ``prediction_deg``,
        ``interaction_torque_Nm``, ``human_torque_Nm``.
    """

    trials: pd.DataFrame
    samples: pd.DataFrame


def _human_lambdas(
    humans: Mapping[int, SimulatedHuman], specs: Sequence[TrialSpec], spring: float
) -> FloatArray:
    """The SOIE optimum lambda* of each trial's participant in that trial's condition."""
    out = np.empty(len(specs))
    by_p: dict[int, list[int]] = {}
    for i, t in enumerate(specs):
        by_p.setdefault(t.participant, []).append(i)
    for p, idx in by_p.items():
        h = humans[p]
        own = np.array([h.hyper.own_bias_deg(specs[i].human_noisy) for i in idx])
        partner = effective_partner_bias_deg(
            np.array([specs[i].robot_bias_deg for i in idx]),
            np.array([specs[i].robot_stiffness_Nm_per_rad for i in idx]),
            spring_Nm_per_rad=spring,
            floor_deg=h.wrist.haptic_floor_deg,
        )
        keys = np.stack([own, partner], axis=1)
        uniq, inv = np.unique(keys, axis=0, return_inverse=True)
        lam = soie_lambda(uniq[:, 0], uniq[:, 1], h.hyper.effort_weight, wrist=h.wrist)
        out[idx] = lam[np.asarray(inv).ravel()]
    return out


def _sensing_rounds(
    hs: Mapping[int, SimulatedHuman],
    specs: list[TrialSpec],
    solo: list[int],
    inter: list[int],
    s: HumanRobotSettings,
    run: Callable[[list[int], FloatArray, float], list[dict[str, Any]]],
    felt: MutableMapping[tuple[int, int], list[tuple[float, float, float]]],
) -> list[dict[str, Any]]:
    """Trials of sensing humans (:mod:`soie.sim.senses`), round by round of a block.

    Every block (participant, interaction block) starts from the prior of a perfect partner
    and learns only from its own trials, so round j simulates trial j of every block at
    once. Solo trials have no partner: they keep the prior.
    """
    rows: list[dict[str, Any]] = []
    prior_std = {p: h.wrist.partner_std_deg for p, h in hs.items()}

    def lambdas(idx: list[int], est: FloatArray) -> FloatArray:
        who = [hs[specs[i].participant] for i in idx]
        return sensed_lambda(
            [visual_sense(specs[i].human_noisy, cloud=s.cloud) for i in idx],
            est[:, 0],
            est[:, 1],
            np.array([h.hyper.effort_weight for h in who]),
            wrist=[h.wrist for h in who],
            haptic_tau_s=est[:, 2] if s.haptic == "markov" else None,
        )

    def record(new: list[dict[str, Any]], est: FloatArray) -> None:
        for r, e in zip(new, est, strict=True):
            r["haptic_bias_estimate_deg"] = float(e[0])
            r["haptic_std_estimate_deg"] = float(e[1])
            r["haptic_tau_estimate_s"] = float(e[2])
        rows.extend(new)

    if solo:
        est = np.array([[0.0, prior_std[specs[i].participant], PRIOR_TAU_S] for i in solo])
        record(run(solo, lambdas(solo, est), 0.0), est)
    blocks: dict[tuple[int, int], list[int]] = {}
    for i in sorted(
        inter, key=lambda i: (specs[i].participant, specs[i].block, specs[i].trial_in_block)
    ):
        blocks.setdefault((specs[i].participant, specs[i].block), []).append(i)
    keys = list(blocks)
    learner = RunningMean([[0.0, prior_std[p], PRIOR_TAU_S] for p, _ in keys])
    for b, k in enumerate(keys):  # what the block's earlier trials (other calls) felt
        for x in felt.get(k, []):
            learner.update([x], [b])
    for j in range(max((len(v) for v in blocks.values()), default=0)):
        live = [b for b, k in enumerate(keys) if len(blocks[k]) > j]
        idx = [blocks[keys[b]][j] for b in live]
        est = learner.value[live].copy()
        new = run(idx, lambdas(idx, est), s.spring_Nm_per_rad)
        record(new, est)
        now = np.array(
            [
                [r["felt_haptic_bias_deg"], r["felt_haptic_std_deg"], r["felt_haptic_tau_s"]]
                for r in new
            ]
        )
        learner.update(now, live)
        for b, x in zip(live, now, strict=True):
            felt.setdefault(keys[b], []).append((float(x[0]), float(x[1]), float(x[2])))
    return rows


def _keep_samples(t: TrialSpec, mode: str, per_block: int) -> bool:
    if mode == "all":
        return True
    if mode == "none":
        return False
    return t.phase == "interaction" and t.trial_in_block == per_block - 1


def simulate_trials(
    humans: Mapping[int, SimulatedHuman] | Sequence[SimulatedHuman],
    specs: Sequence[TrialSpec],
    calibrations: Mapping[int, CalibrationResult],
    *,
    settings: HumanRobotSettings | None = None,
    felt: MutableMapping[tuple[int, int], list[tuple[float, float, float]]] | None = None,
) -> TrialBatch:
    """Simulate trials of simulated participants against the robot, batched.

    Parameters
    ----------
    humans : mapping or sequence of SimulatedHuman
        By participant index.
    specs : sequence of TrialSpec
        Trials with the robot's gains set (:func:`soie.experiments.protocol.trial_specs`).
    calibrations : mapping of CalibrationResult
        Each participant's fitted EMG calibration (for the effort).
    settings : HumanRobotSettings, optional
    felt : mutable mapping, optional
        What the sensing humans felt in earlier trials of their blocks, by
        ``(participant, block)``: one ``(bias_deg, std_deg, tau_s)`` per trial, in order.
        Read before and extended after the trials simulated here, so that trials run one
        call at a time (a session) learn as a block run in one call does. The trials given
        must then follow those already felt in each block. None: nothing felt before.

    Returns
    -------
    TrialBatch
    """
    s = HumanRobotSettings() if settings is None else settings
    hs = {h.participant: h for h in humans} if not isinstance(humans, Mapping) else dict(humans)
    specs = list(specs)
    if not specs:
        raise InputError("no trials to simulate")
    for t in specs:
        if t.participant not in hs or t.participant not in calibrations:
            raise InputError(f"trial {t.index} is of participant {t.participant}, who is not given")
        if not (
            math.isfinite(t.robot_stiffness_Nm_per_rad)
            and math.isfinite(t.robot_damping_Nms_per_rad)
        ):
            raise InputError(f"trial {t.index} of participant {t.participant} has no robot gains")
    per_block = max(t.trial_in_block for t in specs) + 1
    rows: list[dict[str, Any]] = []
    samples: list[pd.DataFrame] = []
    solo = [i for i, t in enumerate(specs) if t.phase == "solo"]
    inter = [i for i, t in enumerate(specs) if t.phase != "solo"]

    def run(idx: list[int], lam: FloatArray, spring: float) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = []
        for c0 in range(0, len(idx), s.chunk_trials):
            chunk = idx[c0 : c0 + s.chunk_trials]
            r, smp = _simulate_chunk(
                hs,
                [specs[i] for i in chunk],
                lam[c0 : c0 + len(chunk)],
                calibrations,
                s,
                spring,
                per_block,
            )
            out.extend(r)
            samples.extend(smp)
        return out

    if s.human == "formula":
        lam = _human_lambdas(hs, specs, s.spring_Nm_per_rad)
        rows += run(solo, lam[solo], 0.0)
        rows += run(inter, lam[inter], s.spring_Nm_per_rad)
    else:
        rows += _sensing_rounds(hs, specs, solo, inter, s, run, {} if felt is None else felt)
    trials = (
        pd.DataFrame.from_records(rows).sort_values(["participant", "index"]).reset_index(drop=True)
    )
    smp_df = (
        pd.concat(samples, ignore_index=True)
        if samples
        else pd.DataFrame(
            columns=[
                "participant",
                "index",
                "time_s",
                "target_deg",
                "human_deg",
                "robot_deg",
                "prediction_deg",
                "interaction_torque_Nm",
                "human_torque_Nm",
            ]
        )
    )
    return TrialBatch(trials=trials, samples=smp_df)


def _simulate_chunk(
    hs: Mapping[int, SimulatedHuman],
    specs: list[TrialSpec],
    lam_star: FloatArray,
    calibrations: Mapping[int, CalibrationResult],
    s: HumanRobotSettings,
    spring: float,
    per_block: int,
) -> tuple[list[dict[str, Any]], list[pd.DataFrame]]:
    n = len(specs)
    hi5 = s.hi5
    dt = hi5.control_period_s
    T = s.target.duration_s
    n_steps = round(T / dt)
    humans = [hs[t.participant] for t in specs]
    gens = [h.rng(2, t.index) for h, t in zip(humans, specs, strict=True)]
    # 1. the wrist in this trial (each trial's first draw: its cocontraction variation).
    # The sensing human learns through its estimates alone: no extra cocontraction curve.
    extra = s.human == "formula"
    coc = np.array(
        [
            float(
                h.cocontraction_Nm(
                    lam_star[i], t.trial_in_block if extra else math.inf, g.standard_normal()
                )
            )
            for i, (h, t, g) in enumerate(zip(humans, specs, gens, strict=True))
        ]
    )
    # 2. target start phase.
    zeros = s.target.zeros()
    t0 = np.array([zeros[int(g.integers(0, zeros.size))] for g in gens])
    lag = np.array(
        [
            float(h.learning.lag(t.trial_in_block, h.wrist.lag_s))
            if t.phase == "solo"
            else h.wrist.lag_s
            for h, t in zip(humans, specs, strict=True)
        ]
    )
    # 3.-4. visual feedback and motor noise (second and third draws).
    noisy = np.array([t.human_noisy for t in specs])
    nu_h, k_h, d_h = wrist_noise(
        humans,
        gens,
        coc,
        noisy,
        lag,
        target=s.target,
        t0_s=t0,
        dt_s=dt,
        inertia_kgm2=hi5.inertia_kgm2,
        disk=s.disk,
        cloud=s.cloud,
    )
    # 5. the robot's sensing noise per control sample (fourth draw).
    nu = np.empty((n_steps, n, 2))
    for i, (g, t) in enumerate(zip(gens, specs, strict=True)):
        nu[:, i, 0] = (
            t.robot_bias_deg + s.robot_std_deg * g.standard_normal(n_steps)
        ) / DEG_PER_RAD
    nu[:, :, 1] = nu_h
    del nu_h
    target = MultisineTarget(s.target, t0)
    k_r = np.array([t.robot_stiffness_Nm_per_rad for t in specs])
    d_r = np.array([t.robot_damping_Nms_per_rad for t in specs])
    res = simulate_dyad(
        target,
        np.stack([k_r, k_h], axis=1),
        np.stack([d_r, d_h], axis=1),
        nu,
        params=DyadParams(hi5=hi5, spring_Nm_per_rad=spring),
    )
    del nu
    tgt_deg = res.target_rad * DEG_PER_RAD  # (n_rec, n)
    q_deg = res.angle_rad * DEG_PER_RAD  # (n_rec, n, 2)
    pred_deg = res.decoded_target_rad[:, :, 0] * DEG_PER_RAD
    human_err = np.asarray(rms_error(tgt_deg, q_deg[:, :, 1], axis=0))
    robot_err = np.asarray(rms_error(tgt_deg, q_deg[:, :, 0], axis=0))
    # The same RMS as the device session: samples without a decoded target (NaN) are omitted.
    pred_err = np.asarray(rms_error(tgt_deg, pred_deg, axis=0))
    tau_rms = np.asarray(rms(res.interaction_torque_Nm[:, :, 0], axis=0))
    u_h = res.motor_torque_Nm[:, :, 1]  # the wrist's net active torque, Nm
    felt = (
        felt_haptics(res.interaction_torque_Nm[:, :, 1], spring, dt_s=hi5.record_period_s)
        if spring > 0
        else HapticSense(*(np.full(n, math.nan) for _ in range(3)))
    )
    rows: list[dict[str, Any]] = []
    keep: list[pd.DataFrame] = []
    fs = s.emg_fs_hz
    # Muscle torques and EMG per trial (each from the trial's own EMG stream), envelopes
    # of the whole chunk at once.
    tau_f, tau_e = muscle_torques(u_h, coc[None, :])  # (n_rec, n)
    emg = np.empty((2, n, tau_f.shape[0]))
    for i, (h, t) in enumerate(zip(humans, specs, strict=True)):
        emg[0, i], emg[1, i] = synthetic_muscle_emg(
            h, tau_f[:, i], tau_e[:, i], h.rng(3, t.index), fs_hz=fs
        )
    env = envelope(emg, fs)
    for i, t in enumerate(specs):
        cal = calibrations[t.participant]
        tf_hat = np.asarray(cal.flexor.torque(env[0, i]))
        te_hat = np.asarray(cal.extensor.torque(env[1, i]))
        row = dict(t.__dict__)
        row.update(
            human_noise="N" if t.human_noisy else "S",
            robot_noise="N" if t.robot_noisy else "S",
            t0_s=float(t0[i]),
            human_lambda_star=float(lam_star[i]),
            felt_haptic_bias_deg=float(felt.bias_deg[i]),
            felt_haptic_std_deg=float(felt.std_deg[i]),
            felt_haptic_tau_s=float(felt.tau_s[i]),
            cocontraction_Nm=float(coc[i]),
            human_stiffness_Nm_per_rad=float(k_h[i]),
            human_damping_Nms_per_rad=float(d_h[i]),
            lag_s=float(lag[i]),
            human_error_deg=float(human_err[i]),
            robot_error_deg=float(robot_err[i]),
            prediction_error_deg=float(pred_err[i]) if t.phase != "solo" else math.nan,
            interaction_torque_rms_Nm=float(tau_rms[i]),
            effort_Nm=float(human_effort(tf_hat, te_hat)),
            effort_true_Nm=float(np.mean(tau_f[:, i] + tau_e[:, i])),
            emg_cocontraction_Nm=float(np.mean(cocontraction(tf_hat, te_hat))),
            saturated_steps=int(res.saturated_steps[i].sum()),
            watchdog_trips=int(res.watchdog_trips[i].sum()),
        )
        rows.append(row)
        if _keep_samples(t, s.samples, per_block):
            keep.append(
                pd.DataFrame(
                    {
                        "participant": t.participant,
                        "index": t.index,
                        "time_s": res.time_s,
                        "target_deg": tgt_deg[:, i],
                        "human_deg": q_deg[:, i, 1],
                        "robot_deg": q_deg[:, i, 0],
                        "prediction_deg": pred_deg[:, i],
                        "interaction_torque_Nm": res.interaction_torque_Nm[:, i, 0],
                        "human_torque_Nm": u_h[:, i],
                    }
                )
            )
    return rows, keep
