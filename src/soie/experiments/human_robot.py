"""The human-robot experiment (Fig. 4, Fig. S1) with simulated participants.

A Hi5 handle under SOIE or high-impedance control (HIC) is joined by the virtual spring
(17.2 Nm/rad) to a handle held by a participant; both track the target
``18.5 sin(3.04 t*) sin(2.51 t*)`` deg for 20 s. The protocol (calibration, 10 solo trials,
8 blocks of 10 interaction trials, SOIE and HIC by halves, conditions in random order, start
gate) is :mod:`soie.experiments.protocol`; the participants are the simulated wrists of
:mod:`soie.sim.human`, with the visual feedback of :mod:`soie.sim.visual`.

Robot
    Noise condition robot-human: robot own bias 0 (S) or 7.01 deg (N), std 0.05 deg per
    1 kHz sample; the robot's SOIE assumes a human partner bias of 2.56 (S) or 3.67 deg (N)
    (Table I). **SOIE** uses lambda* of that condition (paper defaults, one-agent model);
    **HIC** a constant high impedance: SN's SOIE stiffness (``hic="sn"``, default: the
    paper's HIC equals SN's 40.93 Nm/rad) or the largest stiffness of the 0-7 x 0-7 deg
    impedance map (``hic="map_max"``).

Simulation
    :func:`soie.sim.dyad.simulate_dyad` runs both handles at 1 kHz with the exact
    zero-order-hold step, saturation and the watchdog, recording at 100 Hz. Handle 0 is the
    robot (the controller law of :mod:`soie.control.controller`); handle 1 is the wrist,
    whose command about its own reference is passed as an equivalent sensing noise
    (:func:`soie.sim.human.dyad_reference_noise_rad`, exact sample by sample). Solo trials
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
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from soie._errors import InputError
from soie._io import atomic_write_json, write_figure, write_frame
from soie.analysis.emg import CalibrationProtocol, cocontraction, envelope, human_effort
from soie.analysis.metrics import rms, rms_error
from soie.experiments.human_analysis import HumanRobotAnalysis, analyse
from soie.experiments.protocol import (
    CONDITIONS,
    CalibrationResult,
    ProtocolSpec,
    TrialSpec,
    cohort_schedule,
    run_session,
    trial_specs,
)
from soie.model import DEG_PER_RAD
from soie.optimize import optimal_impedance
from soie.parallel import check_executor, parallel_map
from soie.params import HUMAN_ROBOT_CONDITIONS, SOIEParams, paper_defaults
from soie.sim.dyad import DyadParams, simulate_dyad
from soie.sim.emg import (
    calibration_recording,
    fit_muscle_calibration,
    muscle_torques,
    synthetic_muscle_emg,
)
from soie.sim.hi5 import SPRING_NM_PER_RAD, Hi5Params
from soie.sim.human import dyad_reference_noise_rad, effective_partner_bias_deg, soie_lambda
from soie.sim.population import SimulatedHuman, draw_humans
from soie.sim.target import HUMAN_ROBOT_TARGET, MultisineTarget, TargetSpec
from soie.sim.visual import DotCloud, SharpDisk

__all__ = [
    "PAPER",
    "PARTICIPANTS_PER_TASK",
    "HumanRobotResult",
    "HumanRobotSettings",
    "SimulatedParticipant",
    "TrialBatch",
    "robot_gains",
    "run_human_robot",
    "simulate_trials",
]

FloatArray = NDArray[np.float64]

#: The paper's human-robot values.
PAPER: dict[str, Any] = {
    "stiffness_Nm_per_rad": {"SN": 40.93, "SS": 29.12, "NS": 8.74, "NN": 11.20},
    "hic_stiffness_Nm_per_rad": 40.93,
    "robot_error_reduction_deg": {"NS": 2.08, "NN": 1.52},
    "robot_error_reduction_p": "p < 0.001 (NS and NN, paired Wilcoxon)",
    "human_cost_p": {"NS": 0.024, "NN": 0.019},
    "human_cost": "J_h lower with SOIE than HIC in NS and NN",
    "sharp_robot": "error and effort similar with SOIE and HIC (p > 0.05)",
    "NS_effort": "lower with SOIE (p < 0.05), error not clearly affected",
    "participants": 12,
}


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
        The HIC stiffness (module docstring).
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
    chunk_trials: int = 360
    emg_fs_hz: float = 100.0
    samples: Literal["figure", "all", "none"] = "figure"

    def __post_init__(self) -> None:
        if self.hic not in ("sn", "map_max"):
            raise InputError(f"hic must be 'sn' or 'map_max', got {self.hic!r}")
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


def robot_gains(settings: HumanRobotSettings | None = None) -> pd.DataFrame:
    """The robot's impedance for each controller and condition.

    Parameters
    ----------
    settings : HumanRobotSettings, optional
        The robot's SOIE model and the HIC rule.

    Returns
    -------
    pandas.DataFrame
        ``controller``, ``condition``, ``own_bias_deg``, ``partner_bias_deg``, ``lambda``,
        ``stiffness_Nm_per_rad``, ``damping_Nms_per_rad``, ``at_bound``.
    """
    s = HumanRobotSettings() if settings is None else settings
    rows = []
    soie: dict[str, Any] = {}
    for cond in CONDITIONS:
        own, partner = HUMAN_ROBOT_CONDITIONS[cond]
        r = optimal_impedance(s.soie.with_(own_bias_deg=own, partner_bias_deg=partner))
        soie[cond] = (own, partner, r)
    if s.hic == "sn":
        hic_lambda = soie["SN"][2].lambda_
    else:
        from soie.impedance_map import impedance_map

        grid = np.arange(8.0)
        hic_lambda = impedance_map(grid, grid, s.soie).lambda_max
    rho = s.soie.agent.rho_s
    for cond in CONDITIONS:
        own, partner, r = soie[cond]
        for ctrl, lam, bound in (("SOIE", r.lambda_, r.at_bound), ("HIC", hic_lambda, False)):
            k = lam * DEG_PER_RAD
            rows.append(
                {
                    "controller": ctrl,
                    "condition": cond,
                    "own_bias_deg": own,
                    "partner_bias_deg": partner,
                    "lambda": lam,
                    "stiffness_Nm_per_rad": k,
                    "damping_Nms_per_rad": rho * k,
                    "at_bound": bool(bound),
                }
            )
    return pd.DataFrame(rows)


def _gains_dict(gains: pd.DataFrame) -> dict[tuple[str, str], tuple[float, float]]:
    return {
        (str(r["controller"]), str(r["condition"])): (
            float(r["stiffness_Nm_per_rad"]),
            float(r["damping_Nms_per_rad"]),
        )
        for r in gains.to_dict(orient="records")
    }


# ------------------------------------------------------------------------------ simulation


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
    lam = _human_lambdas(hs, specs, s.spring_Nm_per_rad)
    per_block = max(t.trial_in_block for t in specs) + 1
    rows: list[dict[str, Any]] = []
    samples: list[pd.DataFrame] = []
    groups = {"solo": [i for i, t in enumerate(specs) if t.phase == "solo"]}
    groups["interaction"] = [i for i, t in enumerate(specs) if t.phase != "solo"]
    for phase, idx in groups.items():
        spring = 0.0 if phase == "solo" else s.spring_Nm_per_rad
        for c0 in range(0, len(idx), s.chunk_trials):
            chunk = idx[c0 : c0 + s.chunk_trials]
            r, smp = _simulate_chunk(
                hs, [specs[i] for i in chunk], lam[chunk], calibrations, s, spring, per_block
            )
            rows.extend(r)
            samples.extend(smp)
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
    coc = np.array(
        [
            float(h.cocontraction_Nm(lam_star[i], t.trial_in_block, g.standard_normal()))
            for i, (h, t, g) in enumerate(zip(humans, specs, gens, strict=True))
        ]
    )
    # 2. target start phase.
    zeros = s.target.zeros()
    t0 = np.array([zeros[int(g.integers(0, zeros.size))] for g in gens])
    k_h = np.array(
        [float(h.wrist.stiffness_Nm_per_rad(c)) for h, c in zip(humans, coc, strict=True)]
    )
    d_h = np.array(
        [float(h.wrist.damping_Nms_per_rad(c)) for h, c in zip(humans, coc, strict=True)]
    )
    lag = np.array(
        [
            float(h.learning.lag(t.trial_in_block, h.wrist.lag_s))
            if t.phase == "solo"
            else h.wrist.lag_s
            for h, t in zip(humans, specs, strict=True)
        ]
    )
    # 3. visual feedback (second draw).
    time_grid = np.arange(n_steps) * dt
    offset = np.zeros((n_steps, n))
    offset_v = np.zeros((n_steps, n))
    noisy = np.array([t.human_noisy for t in specs])
    sharp_i = np.flatnonzero(~noisy)
    noisy_i = np.flatnonzero(noisy)
    if sharp_i.size:
        disk = s.disk.draw([gens[i] for i in sharp_i])
        offset[:, sharp_i] = disk.bias_deg[None, :]
    if noisy_i.size:
        cloud = s.cloud.draw([gens[i] for i in noisy_i], duration_s=T)
        offset[:, noisy_i] = cloud.offset_deg(time_grid)
        offset_v[:, noisy_i] = cloud.offset_velocity_deg_s(time_grid)
    # 4. motor noise, one sample per hold (third draw).
    motor = np.empty((n_steps, n))
    for i, (h, g, c) in enumerate(zip(humans, gens, coc, strict=True)):
        hold = max(1, round(h.wrist.motor_noise_hold_s / dt))
        z = g.standard_normal(-(-n_steps // hold))
        motor[:, i] = np.repeat(z, hold)[:n_steps] * float(h.wrist.motor_noise_std(c))
    # 5. the robot's sensing noise per control sample (fourth draw).
    nu = np.empty((n_steps, n, 2))
    for i, (g, t) in enumerate(zip(gens, specs, strict=True)):
        nu[:, i, 0] = (
            t.robot_bias_deg + s.robot_std_deg * g.standard_normal(n_steps)
        ) / DEG_PER_RAD
    target = MultisineTarget(s.target, t0)
    kin = np.stack(target.kinematics(time_grid), axis=-1)
    lagged = np.stack(MultisineTarget(s.target, t0 - lag).kinematics(time_grid), axis=-1)
    nu[:, :, 1] = dyad_reference_noise_rad(
        target_rad=kin,
        lagged_target_rad=lagged,
        offset_deg=offset,
        offset_velocity_deg_s=offset_v,
        motor_noise_Nm=motor,
        stiffness_Nm_per_rad=k_h,
        damping_Nms_per_rad=d_h,
        inertia_kgm2=hi5.inertia_kgm2,
    )
    del kin, lagged, offset, offset_v, motor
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
    with np.errstate(invalid="ignore"):
        pred_err = np.sqrt(np.mean((pred_deg - tgt_deg) ** 2, axis=0))
    tau_rms = np.asarray(rms(res.interaction_torque_Nm[:, :, 0], axis=0))
    u_h = res.motor_torque_Nm[:, :, 1]  # the wrist's net active torque, Nm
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


# ------------------------------------------------------------------------------ the device


class SimulatedParticipant:
    """A simulated participant behind the :class:`~soie.experiments.protocol.Participant` protocol.

    Calibration, start gating and trials are simulated (simulated time); the score shown
    after a trial is recorded in ``scores`` (the learning it drives is the participant's
    learning curve).

    Parameters
    ----------
    human : SimulatedHuman
    settings : HumanRobotSettings, optional
    countdown_failure : float
        Probability, in [0, 1), that the cursor leaves the centre during a countdown. 0.02.
    """

    batch_trials = True

    def __init__(
        self,
        human: SimulatedHuman,
        settings: HumanRobotSettings | None = None,
        *,
        countdown_failure: float = 0.02,
    ) -> None:
        if not 0.0 <= countdown_failure < 1.0:
            raise InputError(f"countdown_failure must be in [0, 1), got {countdown_failure!r}")
        self.human = human
        self.settings = HumanRobotSettings() if settings is None else settings
        self.countdown_failure = float(countdown_failure)
        self._gate = human.rng(1)
        self.calibration: CalibrationResult | None = None
        self.scores: list[tuple[int, float]] = []

    def calibrate(self, protocol: CalibrationProtocol) -> CalibrationResult:
        """Simulate the calibration holds and fit each muscle's ``tau = a u + b``.

        Parameters
        ----------
        protocol : CalibrationProtocol
            The holds.
        """
        rec = calibration_recording(
            self.human, self.human.rng(0), protocol=protocol, fs_hz=self.settings.emg_fs_hz
        )
        flexor, extensor = fit_muscle_calibration(rec)
        self.calibration = CalibrationResult(flexor, extensor, protocol.duration_s, rec)
        return self.calibration

    def time_to_centre(self) -> float:
        """Simulated seconds to bring the cursor to the centre (sometimes a break)."""
        return self.human.time_to_centre_s(self._gate)

    def hold_centre(self, seconds: float) -> bool:
        """Whether the cursor stayed at the centre during the countdown.

        Parameters
        ----------
        seconds : float
            Countdown length, s (simulated time).
        """
        return bool(self._gate.random() >= self.countdown_failure)

    def run_trials(self, trials: Sequence[TrialSpec]) -> pd.DataFrame:
        """Simulate the trials (one batch); one row per trial.

        Parameters
        ----------
        trials : sequence of TrialSpec
            This participant's trials.
        """
        if self.calibration is None:
            raise InputError("calibrate the participant before running trials")
        batch = simulate_trials(
            {self.human.participant: self.human},
            trials,
            {self.human.participant: self.calibration},
            settings=self.settings,
        )
        return batch.trials

    def show_score(self, trial: TrialSpec, error_deg: float) -> None:
        """Record the score shown after a trial.

        Parameters
        ----------
        trial : TrialSpec
            The trial.
        error_deg : float
            Its tracking error, deg.
        """
        self.scores.append((trial.index, float(error_deg)))


# ------------------------------------------------------------------------------ the run


@dataclass(frozen=True, eq=False)
class HumanRobotResult:
    """The simulated human-robot experiment.

    Attributes
    ----------
    trials : pandas.DataFrame
        One row per trial of every participant (schedule, timeline, measures).
    samples : pandas.DataFrame
        100 Hz samples of the kept trials (see :class:`TrialBatch`).
    gains : pandas.DataFrame
        :func:`robot_gains`.
    calibration : pandas.DataFrame
        True and fitted a, b of each participant's muscles.
    analysis : HumanRobotAnalysis
    summary : dict
        The content of ``summary.json``.
    """

    trials: pd.DataFrame
    samples: pd.DataFrame
    gains: pd.DataFrame
    calibration: pd.DataFrame
    analysis: HumanRobotAnalysis
    summary: dict[str, Any]

    def figures(self) -> dict[str, Any]:
        """Fig. 4 A-D and Fig. S1 as matplotlib figures, by file stem."""
        return _make_figures(self)

    def save(self, out_dir: str | Path) -> dict[str, Path]:
        """Write ``trials.parquet``, ``samples.parquet``, tables, figures, ``summary.json``.

        Parameters
        ----------
        out_dir : str or Path
            Output folder (made if missing).
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {
            "trials": write_frame(self.trials, out / "trials.parquet"),
            "condition_means": write_frame(self.analysis.means, out / "condition_means.csv"),
            "gains": write_frame(self.gains, out / "robot_gains.csv"),
            "calibration": write_frame(self.calibration, out / "calibration.csv"),
            "learning_check": write_frame(self.analysis.learning, out / "learning_check.csv"),
        }
        if not self.samples.empty:
            paths["samples"] = write_frame(self.samples, out / "samples.parquet")
        for stem, fig in self.figures().items():
            paths[stem] = write_figure(fig, out / f"{stem}.png")
        paths["summary"] = atomic_write_json(out / "summary.json", self.summary)
        return paths


#: Participants simulated together in one task of the participant loop (fixed, so the
#: batching, and with it every bit of the result, does not depend on the executor).
PARTICIPANTS_PER_TASK = 4


def _simulate_group(
    task: tuple[
        Sequence[SimulatedHuman], list[TrialSpec], dict[int, CalibrationResult], HumanRobotSettings
    ],
) -> TrialBatch:
    humans, specs, cals, settings = task
    return simulate_trials(humans, specs, cals, settings=settings)


def run_human_robot(
    *,
    participants: int = 12,
    seed: int = 0,
    quick: bool = False,
    settings: HumanRobotSettings | None = None,
    protocol: ProtocolSpec | None = None,
    workers: int = 1,
    scheduler: str | None = None,
) -> HumanRobotResult:
    """Run the human-robot protocol for a cohort of simulated participants.

    Parameters
    ----------
    participants : int
        Cohort size (12 in the paper).
    seed : int
        Root seed (participants, randomisation, trials).
    quick : bool
        At most 4 participants; otherwise the same protocol and code path.
    settings : HumanRobotSettings, optional
    protocol : ProtocolSpec, optional
    workers : int
        Local processes for the participant loop (joblib).
    scheduler : str, optional
        Address of a dask.distributed scheduler for the participant loop instead.
        Participants are simulated in fixed groups of :data:`PARTICIPANTS_PER_TASK`
        whatever the executor, so the tables are the same bits with any of them.

    Returns
    -------
    HumanRobotResult
    """
    check_executor(workers, scheduler)
    if (
        isinstance(participants, bool)
        or not isinstance(participants, int | np.integer)
        or participants < 2
    ):
        raise InputError(
            f"participants must be an integer >= 2 (paired tests), got {participants!r}"
        )
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    tic = time.perf_counter()
    s = HumanRobotSettings() if settings is None else settings
    p = ProtocolSpec(trial_s=s.target.duration_s) if protocol is None else protocol
    if abs(p.trial_s - s.target.duration_s) > 1e-9:
        raise InputError(
            f"the protocol's trials last {p.trial_s:g} s but the target's "
            f"{s.target.duration_s:g} s: make them equal"
        )
    n = min(int(participants), 4) if quick else int(participants)
    gains = robot_gains(s)
    humans = draw_humans(n, seed=int(seed))
    schedule = cohort_schedule(n, seed=int(seed), spec=p)
    gd = _gains_dict(gains)
    sessions = []
    all_specs: list[TrialSpec] = []
    for h in humans:
        specs = trial_specs(schedule, gd, participant=h.participant)
        sessions.append(run_session(SimulatedParticipant(h, s), specs, spec=p, execute=False))
        all_specs.extend(specs)
    cals = {h.participant: ses.calibration for h, ses in zip(humans, sessions, strict=True)}
    tasks = []
    for g0 in range(0, n, PARTICIPANTS_PER_TASK):
        group = humans[g0 : g0 + PARTICIPANTS_PER_TASK]
        ids = {h.participant for h in group}
        tasks.append(
            (
                group,
                [t for t in all_specs if t.participant in ids],
                {i: cals[i] for i in ids},
                s,
            )
        )
    parts = parallel_map(_simulate_group, tasks, workers=workers, scheduler=scheduler)
    batch = TrialBatch(
        trials=pd.concat([b.trials for b in parts], ignore_index=True)
        .sort_values(["participant", "index"])
        .reset_index(drop=True),
        samples=pd.concat([b.samples for b in parts], ignore_index=True),
    )
    timeline = pd.concat(
        [
            ses.timeline.assign(participant=h.participant)
            for h, ses in zip(humans, sessions, strict=True)
        ],
        ignore_index=True,
    )
    first = schedule[["participant", "index", "first_controller"]]
    trials = batch.trials.merge(timeline, on=["participant", "index"]).merge(
        first, on=["participant", "index"]
    )
    calib = pd.DataFrame(
        [
            {
                "participant": h.participant,
                "flexor_a_true": h.flexor.a,
                "flexor_b_true": h.flexor.b,
                "flexor_a_fit": cals[h.participant].flexor.a,
                "flexor_b_fit": cals[h.participant].flexor.b,
                "extensor_a_true": h.extensor.a,
                "extensor_b_true": h.extensor.b,
                "extensor_a_fit": cals[h.participant].extensor.a,
                "extensor_b_fit": cals[h.participant].extensor.b,
            }
            for h in humans
        ]
    )
    analysis = analyse(trials)
    summary = _summary(trials, gains, analysis, calib, n=n, seed=int(seed), quick=quick, settings=s)
    summary["wall_time_s"] = time.perf_counter() - tic
    return HumanRobotResult(
        trials=trials,
        samples=batch.samples,
        gains=gains,
        calibration=calib,
        analysis=analysis,
        summary=summary,
    )


def _summary(
    trials: pd.DataFrame,
    gains: pd.DataFrame,
    analysis: HumanRobotAnalysis,
    calib: pd.DataFrame,
    *,
    n: int,
    seed: int,
    quick: bool,
    settings: HumanRobotSettings,
) -> dict[str, Any]:
    stiff_of = {
        (str(r["controller"]), str(r["condition"])): float(r["stiffness_Nm_per_rad"])
        for r in gains.to_dict(orient="records")
    }
    stiff = {c: stiff_of[("SOIE", c)] for c in CONDITIONS}
    robot_red = {
        k: -v for k, v in analysis.mean_difference("robot_error_deg").items()
    }  # HIC - SOIE
    jh = analysis.mean_difference("J_h")
    err = analysis.mean_difference("human_error_deg")
    eff = analysis.mean_difference("effort_Nm")
    stats = analysis.to_dict()
    means = analysis.means.groupby(["controller", "condition"])[
        ["human_error_deg", "effort_Nm", "robot_error_deg", "J_h", "cocontraction_Nm"]
    ].mean()
    rel = {}
    for m in ("flexor", "extensor"):
        for c in ("a", "b"):
            rel[f"{m}_{c}"] = float(
                np.mean(np.abs(calib[f"{m}_{c}_fit"] / calib[f"{m}_{c}_true"] - 1.0))
            )
    return {
        "simulated_participants": True,
        "participants": n,
        "seed": seed,
        "quick": quick,
        "hic": settings.hic,
        "stiffness_Nm_per_rad": stiff,
        "hic_stiffness_Nm_per_rad": stiff_of[("HIC", "SN")],
        "robot_error_reduction_deg": {c: robot_red[c] for c in ("NS", "NN")},
        "robot_error_reduction_all_deg": robot_red,
        "human_cost_difference": {c: jh[c] for c in ("NS", "NN")},
        "human_cost_difference_all": jh,
        "human_error_difference_deg": err,
        "effort_difference_Nm": eff,
        "wilcoxon": {
            m: {c: v["p_holm"] for c, v in d.items()} for m, d in stats["wilcoxon"].items()
        },
        "wilcoxon_detail": stats["wilcoxon"],
        "art_anova": stats["art_anova"].get("J_h", []),
        "art_anova_strata": "separate (classical repeated-measures error terms, subject x effect)",
        "art_anova_by_measure": stats["art_anova"],
        "art_anova_pooled": stats["art_anova_pooled"],
        "friedman": stats["friedman"],
        "shapiro_non_normal_cells": stats["shapiro_non_normal_cells"],
        "learning_check": stats["learning_check"],
        "condition_means": {
            f"{r['controller']}_{r['condition']}": {
                k: float(r[k])
                for k in (
                    "human_error_deg",
                    "effort_Nm",
                    "robot_error_deg",
                    "J_h",
                    "cocontraction_Nm",
                )
            }
            for r in means.reset_index().to_dict(orient="records")
        },
        "calibration_mean_abs_rel_error": rel,
        "trials": len(trials),
        "saturated_trials": int((trials["saturated_steps"] > 0).sum()),
        "watchdog_trips": int(trials["watchdog_trips"].sum()),
        "paper": PAPER,
    }


# ------------------------------------------------------------------------------ figures

_COLOURS = {"SOIE": "C0", "HIC": "C1"}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _p_text(p: float) -> str:
    return "p = n/a" if not math.isfinite(p) else (f"p = {p:.3f}" if p >= 0.001 else "p < 0.001")


def _make_figures(r: HumanRobotResult) -> dict[str, Any]:
    return {
        "fig4A_error_effort": _fig_error_effort(r),
        "fig4B_human_cost": _fig_difference(
            r, "J_h", "SOIE", "HIC", "B  human cost J_h: SOIE minus HIC", "J_h difference"
        ),
        "fig4C_robot_error": _fig_difference(
            r,
            "robot_error_deg",
            "HIC",
            "SOIE",
            "C  robot tracking error: HIC minus SOIE",
            "error reduction (deg)",
        ),
        "fig4D_prediction": _fig_prediction(r),
        "figS1_learning": _fig_learning(r),
    }


def _fig_error_effort(r: HumanRobotResult) -> Any:
    plt = _pyplot()
    m = r.analysis.means
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.4), sharex=True, sharey=True)
    for ax, cond in zip(axes, CONDITIONS, strict=True):
        sub = m[m["condition"] == cond]
        wide = sub.pivot_table(
            index="participant", columns="controller", values=["human_error_deg", "effort_Nm"]
        )
        for pid in wide.index:
            ax.plot(
                [
                    wide.loc[pid, ("human_error_deg", "SOIE")],
                    wide.loc[pid, ("human_error_deg", "HIC")],
                ],
                [wide.loc[pid, ("effort_Nm", "SOIE")], wide.loc[pid, ("effort_Nm", "HIC")]],
                color="0.8",
                lw=0.8,
                zorder=1,
            )
        for ctrl in ("SOIE", "HIC"):
            c = sub[sub["controller"] == ctrl]
            ax.scatter(
                c["human_error_deg"],
                c["effort_Nm"],
                color=_COLOURS[ctrl],
                label=ctrl,
                s=22,
                zorder=2,
            )
        ax.set_title(f"{cond} (robot-human)")
        ax.set_xlabel("human tracking error (deg)")
    axes[0].set_ylabel("human effort (Nm)")
    axes[0].legend(fontsize=8)
    fig.suptitle(
        f"A  last 4 trials per condition, {r.summary['participants']} SIMULATED participants",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def _fig_difference(
    r: HumanRobotResult, measure: str, a: str, b: str, title: str, ylabel: str
) -> Any:
    plt = _pyplot()
    d = r.analysis.difference(measure, a, b)
    col = d.columns[-1]
    ps = r.analysis.wilcoxon_p(measure)
    fig, ax = plt.subplots(figsize=(4.2, 3.4))
    values = []
    for k, cond in enumerate(("NS", "NN")):
        v = d.loc[d["condition"] == cond, col].to_numpy(dtype=float)
        values.append(v)
        se = float(np.std(v, ddof=1) / math.sqrt(v.size)) if v.size > 1 else 0.0
        ax.bar(k, float(np.mean(v)), yerr=se, color="0.75", capsize=4)
        ax.scatter(
            np.full(v.size, k) + np.linspace(-0.15, 0.15, v.size), v, s=12, color="k", zorder=3
        )
    allv = np.concatenate([*values, [0.0]])
    lo, hi = float(np.min(allv)), float(np.max(allv))
    pad = 0.25 * (hi - lo if hi > lo else 1.0)
    ax.set_ylim(lo - 0.05 * pad, hi + pad)
    for k, cond in enumerate(("NS", "NN")):
        text = _p_text(ps.get(cond, math.nan)) + " (Holm)"
        ax.text(k, hi + 0.6 * pad, text, ha="center", va="center", fontsize=8)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks([0, 1], ["NS", "NN"])
    ax.set_ylabel(ylabel)
    ax.set_title(f"{title}\n(SIMULATED participants)", fontsize=9)
    fig.tight_layout()
    return fig


def _fig_prediction(r: HumanRobotResult) -> Any:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.4))
    smp = r.samples
    tr = r.trials
    if smp.empty:
        ax.text(0.5, 0.5, "no samples kept (samples='none')", ha="center", transform=ax.transAxes)
        return fig
    last = tr[(tr["condition"] == "NS") & (tr["phase"] == "interaction")]
    last = last[last["trial_in_block"] == last["trial_in_block"].max()]
    ref = None
    for ctrl in ("HIC", "SOIE"):
        keys = last[last["controller"] == ctrl][["participant", "index"]]
        sub = smp.merge(keys, on=["participant", "index"])
        if sub.empty:
            continue
        wide_err = sub.assign(e=sub["prediction_deg"] - sub["target_deg"]).pivot_table(
            index="time_s", columns="participant", values="e"
        )
        if ref is None:
            first = sub[sub["participant"] == sub["participant"].min()]
            ref = first.set_index("time_s")["target_deg"]
            ax.plot(ref.index, ref.to_numpy(), color="k", lw=1.2, label="target (one trial)")
        mu = wide_err.mean(axis=1).to_numpy()
        sd = wide_err.std(axis=1, ddof=0).to_numpy()
        t = wide_err.index.to_numpy()
        base = ref.reindex(wide_err.index).to_numpy()
        ax.fill_between(
            t,
            base + mu - sd,
            base + mu + sd,
            color=_COLOURS[ctrl],
            alpha=0.35,
            lw=0,
            label=f"{ctrl} prediction: mean ± sd over participants",
        )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angle (deg)")
    ax.set_title(
        "D  robot's predicted target eta~ + tau / L, NS, last trial (SIMULATED participants)",
        fontsize=9,
    )
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig


def _fig_learning(r: HumanRobotResult) -> Any:
    plt = _pyplot()
    it = r.trials[r.trials["phase"] == "interaction"].copy()
    grp = it.groupby("participant")["emg_cocontraction_Nm"]
    lo, hi = grp.transform("min"), grp.transform("max")
    it["cocontraction_n"] = (
        (it["emg_cocontraction_Nm"] - lo) / (hi - lo).where(hi > lo, 1.0)
    ).astype(float)
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True, sharey="row")
    for col, ctrl in enumerate(("SOIE", "HIC")):
        for row, (measure, label) in enumerate(
            (
                ("human_error_deg", "tracking error (deg)"),
                ("cocontraction_n", "normalised cocontraction"),
            )
        ):
            ax = axes[row, col]
            sub = it[it["controller"] == ctrl]
            for k, cond in enumerate(CONDITIONS):
                g = sub[sub["condition"] == cond].groupby("trial_in_block")[measure]
                mu = g.mean()
                se: pd.Series = g.std(ddof=1) / np.sqrt(g.count().to_numpy(dtype=float))
                ax.errorbar(
                    mu.index + 1 + 0.06 * (k - 1.5),
                    mu,
                    yerr=se,
                    marker="o",
                    ms=3,
                    capsize=2,
                    label=cond,
                    color=f"C{k + 2}",
                )
            ax.set_title(f"{'AB'[row]}  {ctrl}", loc="left", fontsize=9)
            if col == 0:
                ax.set_ylabel(label)
            if row == 1:
                ax.set_xlabel("trial in block")
    axes[0, 0].legend(fontsize=7, title="robot-human", title_fontsize=7)
    fig.suptitle(
        "Fig. S1  error and cocontraction over trials, mean ± SE (SIMULATED participants)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig
