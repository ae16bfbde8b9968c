"""The robot-robot experiment (Section "Impedance adjustment in robot-robot collaboration").

Two simulated Hi5 handles joined by a virtual spring (17.2 Nm/rad) track the multisine
target (alpha 2.031, beta 1.093 rad/s, 10 s). Each robot senses the target with a bias
delta_nu in {0, 1, ..., 7} deg and per-sample std 0.05 deg: 8 x 8 noise conditions, each
run with three controllers,

- ``soie``: robot 1 uses ``map.lookup(b1, b2)``, robot 2 ``map.lookup(b2, b1)``;
- ``high``: both use ``map.lambda_max``; ``low``: both use ``map.lambda_min``,

with the SOIE impedance map over own x partner biases 0..7 deg (Fig. 2A) of one reading of
the model (:mod:`soie.readings`, ``reading=``): the constant low and high impedances are the
minimum and maximum of the same reading's map. 192 trials in one batched simulation.

The disturbance (docs/readings.md): by default an experimenter's relaxed hand
(:class:`soie.sim.hi5.RelaxedHand`, 1.28 Nm/rad, 0.064 Nm s/rad) sits in handle 2, whose
robot's feedforward does not know it, and each motor has a zero-mean torque noise of std
:data:`soie.readings.DEFAULT_MOTOR_STD_NM` per 1 ms control period; the maps are computed
with the same motor-noise std. ``hand=False, motor_std_Nm=0`` is the earlier setup.

The measures are defined in :func:`~soie.experiments.robot_robot_measures.trial_measures`
and in ``docs/measures.md``; the statistics across trials in
:func:`~soie.experiments.robot_robot_measures.summarise` (both re-exported here). The panels
of Fig. 2 are :mod:`soie.figures.fig2_robot_robot`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from soie import paper
from soie._errors import InputError
from soie._io import atomic_write_json, write_figure, write_frame
from soie.control.schedule import ControllerKind, GainSchedule
from soie.experiments.robot_robot_measures import (
    CONTROLLERS,
    MAX_LAG_S,
    summarise,
    trial_measures,
)
from soie.impedance_map import ImpedanceMap
from soie.impedance_map import impedance_map as compute_impedance_map
from soie.model import DEG_PER_RAD
from soie.params import SOIEParams
from soie.readings import DEFAULT_MOTOR_STD_NM, check_reading
from soie.sampled import SampledModel
from soie.sim.dyad import (
    DyadParams,
    DyadResult,
    draw_motor_noise,
    draw_sensing_noise,
    simulate_dyad,
)
from soie.sim.hi5 import RelaxedHand
from soie.sim.target import ROBOT_ROBOT_TARGET, TargetSpec

__all__ = [
    "CONTROLLERS",
    "DEFINITIONS",
    "FULL_BIASES_DEG",
    "PAPER_VALUES",
    "QUICK_BIASES_DEG",
    "RobotRobotResult",
    "run_robot_robot",
    "sampled_model",
    "summarise",
    "trial_measures",
    "trial_seed",
]

FloatArray = NDArray[np.float64]

#: The paper's own-sensing biases of each robot, deg.
FULL_BIASES_DEG: tuple[float, ...] = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0)
#: Biases of ``quick=True`` (3 x 3 conditions x 3 controllers = 27 trials), deg.
QUICK_BIASES_DEG: tuple[float, ...] = (0.0, 3.0, 7.0)

#: Values reported in the paper's robot-robot section (from :mod:`soie.paper`), for
#: comparison only: the ``paper`` of ``summary.json``.
PAPER_VALUES: dict[str, Any] = {
    "pearson_r": paper.values("robot_robot.pearson_r"),
    "snr_db": paper.values("robot_robot.snr_db"),
    "delay_s": paper.values("robot_robot.delay_s"),
    "error_diff_vs_noise_diff_r": paper.values("robot_robot.error_diff_vs_noise_diff_r"),
    "ttest": paper.statement("robot_robot.ttest"),
}

#: One-line definitions written into summary.json (full text: docs/measures.md).
DEFINITIONS: dict[str, str] = {
    "window": "whole trial, t in [0, 10) s, the 1000 samples recorded at 100 Hz",
    "error_rms_deg": "sum over the two robots of sqrt(mean((q* - q_i)^2)), deg (e:error)",
    "effort_rms_Nm": "sqrt(mean(tau^2)) of the measured interaction torque, Nm (e:effort); "
    "mean of the two robots' sensors",
    "decoded_target": "eta_hat_i = eta~_i + tau_i / K_i: sensed target plus measured "
    "interaction torque over control stiffness (Nm/rad) (e:prediction)",
    "pearson_r": "Pearson r(eta_hat_i, q*), mean of the two robots",
    "snr_db": "10 log10(mean(q*^2) / mean((eta_hat_i - q*)^2)), mean of the two robots",
    "delay_s": "lag of eta_hat_i behind q* at the peak of the cross-correlation (overlap "
    "Pearson, lags within +-2 s), mean of the two robots",
    "prediction_rms_deg": "sqrt(mean((eta_hat_i - q*)^2)), mean of the two robots",
    "torque_abs_r": "variant, not the paper's: |Pearson r(tau_i / K_i, q*)|, mean of the "
    "two robots: the target information in the torque term alone",
    "per_controller": "each value is the mean over that controller's trials",
    "ttest": "scipy.stats.ttest_rel(other, soie) paired by noise condition; "
    "mean_diff = mean(other - soie)",
    "error_diff_vs_noise_diff": "least-squares line of error_rms_deg(other) - "
    "error_rms_deg(soie) per condition on |b1 - b2| (deg): Pearson r, slope, intercept",
    "constant_low_high": "constant low / high impedance = the minimum / maximum lambda of the "
    "same reading's impedance map (own x partner biases 0..7 deg), on both robots",
    "reading": "the model that computed the SOIE map (docs/readings.md)",
    "hand": "an experimenter's relaxed hand (1.28 Nm/rad, 0.064 Nm s/rad) in handle 2; "
    "robot 2's feedforward does not know it",
    "motor_std_Nm": "sigma_zeta: each motor's zero-mean Gaussian torque noise, one sample per "
    "robot per 1 ms control period, held; the maps' models get the same std per 10 ms step",
}


def _key(bias_deg: float) -> int:
    """A non-negative integer seed key for a bias (milli-degrees, sign folded in)."""
    c = round(float(bias_deg) * 1000.0)
    return 2 * abs(c) + (1 if c < 0 else 0)


def trial_seed(seed: int, bias_1_deg: float, bias_2_deg: float) -> np.random.SeedSequence:
    """The random stream of one noise condition: ``SeedSequence(seed, spawn_key=(b1, b2))``.

    It draws the trial's start phase t0, then the sensing noise of robot 1 and of robot 2.
    The key names the condition, not its place in the batch, so a trial draws the same
    numbers whichever other trials run with it (``quick`` trials are the same trials as in
    the full run). The three controllers of a condition share the stream (common random
    numbers): their paired differences are due to the controller alone, and Fig. 2C shows
    them on the same target.

    Parameters
    ----------
    seed : int
        Root seed of the experiment (>= 0).
    bias_1_deg, bias_2_deg : float
        Sensing biases of robot 1 and robot 2 in this condition, deg.

    Returns
    -------
    numpy.random.SeedSequence
        Seed of the condition's generator (``numpy.random.default_rng(trial_seed(...))``).
    """
    return np.random.SeedSequence(int(seed), spawn_key=(_key(bias_1_deg), _key(bias_2_deg)))


# ------------------------------------------------------------------------------ the run


@dataclass(frozen=True, eq=False)
class RobotRobotResult:
    """The outcome of :func:`run_robot_robot`.

    Attributes
    ----------
    trials : pandas.DataFrame
        One row per trial: ``trial``, ``controller``, ``bias_1_deg``, ``bias_2_deg``,
        ``noise_diff_deg``, ``t0_s``, ``lambda_1``, ``lambda_2``, ``stiffness_Nm_per_rad_1``,
        ``stiffness_Nm_per_rad_2`` and the measures of
        :func:`~soie.experiments.robot_robot_measures.trial_measures`.
    timeseries : pandas.DataFrame
        Long format, one row per (trial, robot, 100 Hz sample): ``trial``, ``controller``,
        ``robot``, ``time_s``, ``target_deg``, ``angle_deg``, ``sensed_target_deg``,
        ``decoded_target_deg``, ``interaction_torque_Nm`` (sensed), ``motor_torque_Nm``.
    summary : dict
        :func:`~soie.experiments.robot_robot_measures.summarise`, plus ``settings``,
        ``reading``, ``hand``, ``motor_std_Nm``, ``constant_low_high`` and the paper's values
        under ``paper``.
    impedance_map : ImpedanceMap
        The SOIE map the gains came from.
    example_condition : tuple of float
        (b1, b2) shown in Fig. 2C.
    """

    trials: pd.DataFrame
    timeseries: pd.DataFrame
    summary: dict[str, Any]
    impedance_map: ImpedanceMap
    example_condition: tuple[float, float]

    def save(
        self, out_dir: str | Path, *, figures: Mapping[str, Any] | None = None
    ) -> dict[str, Path]:
        """Write the tables, the summary and the given figures to a folder.

        The files are ``trials.parquet``, ``timeseries.parquet``, ``impedance_map.csv``,
        one ``<stem>.png`` per figure and ``summary.json`` (last).

        Parameters
        ----------
        out_dir : str or pathlib.Path
            Output folder (created if missing).
        figures : mapping of str to matplotlib.figure.Figure, optional
            Figures to write, by file stem: the panels of Fig. 2 (``fig2a_...png`` to
            ``fig2e_...png``) are :func:`soie.figures.fig2_robot_robot.figures` of this
            result. None by default.

        Returns
        -------
        dict of str to pathlib.Path
            The written files, keyed by ``trials``, ``timeseries``, ``impedance_map``,
            ``summary`` and the figure stems.

        Raises
        ------
        InputError
            If ``out_dir`` exists and is not a folder.
        """
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise InputError(f"--out {out} exists and is not a folder: give a folder path")
        paths = {
            "trials": write_frame(self.trials, out / "trials.parquet"),
            "timeseries": write_frame(self.timeseries, out / "timeseries.parquet"),
            "impedance_map": write_frame(self.impedance_map.to_frame(), out / "impedance_map.csv"),
        }
        for stem, fig in (figures or {}).items():
            paths[stem] = write_figure(fig, out / f"{stem}.png")
        paths["summary"] = atomic_write_json(out / "summary.json", self.summary)
        return paths


def _biases(biases_deg: Sequence[float] | None, quick: bool) -> tuple[float, ...]:
    if biases_deg is None:
        return QUICK_BIASES_DEG if quick else FULL_BIASES_DEG
    try:
        b = tuple(float(v) for v in biases_deg)
    except (TypeError, ValueError):
        raise InputError("biases_deg must be a sequence of numbers (deg)") from None
    if not b or not all(math.isfinite(v) for v in b):
        raise InputError("biases_deg must be a non-empty sequence of finite numbers (deg)")
    if len(set(b)) != len(b):
        raise InputError("biases_deg must not repeat a value")
    return b


def sampled_model(dyad: DyadParams, params: SOIEParams, sigma_deg: float) -> SampledModel:
    """The ``sampled`` reading's model of a robot-robot run's plant.

    Parameters
    ----------
    dyad : DyadParams
        The run's plant: handle inertia and control period, spring, the relaxed hand in
        handle 2 (or none), each motor's sigma_zeta.
    params : SOIEParams
        The robots' cost (Q, R, bounds) and rho.
    sigma_deg : float
        Both robots' sensing std per control sample, deg.

    Returns
    -------
    SampledModel
        :meth:`soie.sampled.SampledModel.robot_robot` with these settings (10 s trial).
    """
    base = params.with_(
        inertia_kgm2=dyad.hi5.inertia_kgm2, own_std_deg=sigma_deg, partner_std_deg=sigma_deg
    )
    return SampledModel.robot_robot(
        base,
        period_s=dyad.hi5.control_period_s,
        hand=dyad.hand_2 is not None,
        spring_Nm_per_rad=dyad.spring_Nm_per_rad,
        motor_std_Nm=dyad.motor_std_Nm,
        hand_params=dyad.hand_2,
    )


def run_robot_robot(
    *,
    seed: int = 0,
    quick: bool = False,
    biases_deg: Sequence[float] | None = None,
    sigma_deg: float = 0.05,
    controllers: Sequence[str] = CONTROLLERS,
    impedance_map: ImpedanceMap | None = None,
    dyad: DyadParams | None = None,
    target: TargetSpec = ROBOT_ROBOT_TARGET,
    max_lag_s: float = MAX_LAG_S,
    example_condition: tuple[float, float] | None = None,
    reading: str = "paper",
    hand: bool = True,
    motor_std_Nm: float = DEFAULT_MOTOR_STD_NM,
) -> RobotRobotResult:
    """Run the robot-robot experiment as one batch.

    Parameters
    ----------
    seed : int
        Root seed; trial streams are :func:`trial_seed` (seed, b1, b2).
    quick : bool
        Biases 0, 3, 7 deg only (27 trials) instead of 0..7 (192); same code path.
    biases_deg : sequence of float, optional
        Own biases of each robot, deg; overrides ``quick``.
    sigma_deg : float
        Per-sample std of the sensing noise, deg. 0.05.
    controllers : sequence of str
        Subset of ``("soie", "high", "low")``.
    impedance_map : ImpedanceMap, optional
        The SOIE map; by default :func:`soie.impedance_map.impedance_map` over own x partner
        biases 0..7 deg with the paper's parameters and ``motor_std_Nm``, under ``reading``
        (the same map, hence the same lambda_min / lambda_max, in quick runs). A given map
        must have been made under ``reading``.
    dyad : DyadParams, optional
        Handles, spring (17.2 Nm/rad), limits, feedforward, optional relaxed hands; its
        ``hand_2`` and ``motor_std_Nm`` are set by ``hand`` and ``motor_std_Nm``.
    target : TargetSpec
        The multisine target; robot-robot preset by default.
    max_lag_s : float
        Search window of the cross-correlation delay, s.
    example_condition : (float, float), optional
        (b1, b2) shown in Fig. 2C; default (min bias, max bias).
    reading : {"paper", "plant", "dyad", "sampled"}
        The model that computes the SOIE map (:mod:`soie.readings`); default "paper". The
        constant low / high impedances are the min / max of this reading's map. "sampled"
        models this run's plant (:func:`sampled_model`: its control period, spring, hand,
        motor noise and sensing std).
    hand : bool
        Put a relaxed hand (:class:`~soie.sim.hi5.RelaxedHand`: 1.28 Nm/rad,
        0.064 Nm s/rad) in handle 2 (default True, as in the paper's experiment); robot 2's
        feedforward does not know it. False: no hand in handle 2.
    motor_std_Nm : float
        sigma_zeta, Nm: each motor's torque noise per 1 ms control period in the plant, and
        the motor-noise std of the map's model (per 10 ms step). Default
        :data:`soie.readings.DEFAULT_MOTOR_STD_NM` (0.2395 Nm); 0 for none.

    Returns
    -------
    RobotRobotResult
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    if not (math.isfinite(sigma_deg) and sigma_deg >= 0):
        raise InputError(f"sigma_deg must be finite and >= 0, got {sigma_deg!r}")
    kinds = [ControllerKind.parse(c).value for c in controllers]
    if not kinds or len(set(kinds)) != len(kinds):
        raise InputError("controllers must be a non-empty list of distinct soie/high/low")
    biases = _biases(biases_deg, quick)
    name = check_reading(reading)
    if not isinstance(hand, bool):
        raise InputError(f"hand must be True or False, got {hand!r}")
    if isinstance(motor_std_Nm, bool) or not isinstance(motor_std_Nm, int | float):
        raise InputError(f"motor_std_Nm must be a number of Nm, got {motor_std_Nm!r}")
    if not (math.isfinite(motor_std_Nm) and motor_std_Nm >= 0):
        raise InputError(f"motor_std_Nm must be finite and >= 0 Nm, got {motor_std_Nm!r}")
    dyad = DyadParams() if dyad is None else dyad
    if not isinstance(dyad, DyadParams):
        raise InputError("dyad must be a DyadParams (see soie.sim.dyad)")
    dyad = replace(dyad, hand_2=RelaxedHand() if hand else None, motor_std_Nm=float(motor_std_Nm))
    if impedance_map is None:
        full = np.asarray(FULL_BIASES_DEG)
        params = SOIEParams().with_(motor_std_Nm=float(motor_std_Nm))
        model = sampled_model(dyad, params, sigma_deg) if name == "sampled" else None
        imap = compute_impedance_map(full, full, params, reading=name, sampled=model)
    elif isinstance(impedance_map, ImpedanceMap):
        imap = impedance_map
        if imap.reading != name:
            raise InputError(
                f"the impedance map was made under the {imap.reading!r} reading, not {name!r}"
            )
    else:
        raise InputError("impedance_map must be an ImpedanceMap (see soie.impedance_map)")
    if example_condition is None:
        example_condition = (min(biases), max(biases))

    rows = [(b1, b2, kind) for b1 in biases for b2 in biases for kind in kinds]
    n = len(rows)
    b1 = np.array([r[0] for r in rows])
    b2 = np.array([r[1] for r in rows])
    lam = np.empty((n, 2))
    for kind in kinds:
        sel = np.array([r[2] == kind for r in rows])
        sched = GainSchedule(imap, kind)
        lam[sel, 0] = sched.lambdas(b1[sel], b2[sel])
        lam[sel, 1] = sched.lambdas(b2[sel], b1[sel])
    K = lam * DEG_PER_RAD
    D = imap.rho_s * K

    rngs = [np.random.default_rng(trial_seed(seed, r[0], r[1])) for r in rows]
    zeros = target.zeros()
    t0 = np.array([zeros[rng.integers(0, zeros.size)] for rng in rngs])
    n_steps = round(target.duration_s / dyad.hi5.control_period_s)
    nu = draw_sensing_noise(rngs, n_steps, np.stack([b1, b2], axis=1), sigma_deg)
    torque_noise = None
    if dyad.hi5.torque_noise_std_Nm > 0:
        torque_noise = np.stack(
            [rng.normal(0.0, dyad.hi5.torque_noise_std_Nm, (n_steps, 2)) for rng in rngs], axis=1
        )
    zeta = draw_motor_noise(rngs, n_steps, dyad.motor_std_Nm) if dyad.motor_std_Nm > 0 else None
    result = simulate_dyad(
        target.at(t0), K, D, nu, params=dyad, torque_noise_Nm=torque_noise, motor_noise_Nm=zeta
    )

    trials = pd.DataFrame(
        {
            "trial": np.arange(n),
            "controller": [r[2] for r in rows],
            "bias_1_deg": b1,
            "bias_2_deg": b2,
            "noise_diff_deg": np.abs(b1 - b2),
            "t0_s": t0,
            "lambda_1": lam[:, 0],
            "lambda_2": lam[:, 1],
            "stiffness_Nm_per_rad_1": K[:, 0],
            "stiffness_Nm_per_rad_2": K[:, 1],
        }
    )
    trials = pd.concat([trials, trial_measures(result, max_lag_s=max_lag_s)], axis=1)
    timeseries = _timeseries(result, trials["controller"].to_numpy())
    summary = summarise(trials)
    summary["paper"] = PAPER_VALUES
    summary["definitions"] = DEFINITIONS
    summary["reading"] = name
    summary["hand"] = hand
    summary["motor_std_Nm"] = float(motor_std_Nm)
    summary["constant_low_high"] = (
        f"constant low / high = min / max lambda of the {name} reading's impedance map: "
        f"{imap.lambda_min:.6g} / {imap.lambda_max:.6g}"
    )
    summary["settings"] = {
        "reading": name,
        "hand": hand,
        "hand_handle": 2 if hand else None,
        "motor_std_Nm": float(motor_std_Nm),
        "seed": int(seed),
        "quick": bool(quick),
        "biases_deg": list(biases),
        "sigma_deg": float(sigma_deg),
        "controllers": kinds,
        "lambda_min": imap.lambda_min,
        "lambda_max": imap.lambda_max,
        "spring_Nm_per_rad": dyad.spring_Nm_per_rad,
        "feedforward": dyad.feedforward,
        "hands": [dyad.hand_1 is not None, dyad.hand_2 is not None],
        "initial": dyad.initial,
        "duration_s": target.duration_s,
        "control_period_s": dyad.hi5.control_period_s,
        "record_period_s": dyad.hi5.record_period_s,
        "max_lag_s": max_lag_s,
        "measures": "docs/measures.md",
    }
    return RobotRobotResult(
        trials=trials,
        timeseries=timeseries,
        summary=summary,
        impedance_map=imap,
        example_condition=(float(example_condition[0]), float(example_condition[1])),
    )


def _timeseries(result: DyadResult, controllers: NDArray[Any]) -> pd.DataFrame:
    """Long-format table of the recorded samples: (trial, robot, sample) rows."""
    n_rec, n, _ = result.angle_rad.shape

    def per_robot(a: FloatArray, scale: float = 1.0) -> FloatArray:
        return np.asarray(np.transpose(a, (1, 2, 0)).reshape(-1) * scale)  # (n, 2, T) order

    tgt = np.broadcast_to(result.target_rad.T[:, None, :], (n, 2, n_rec)).reshape(-1)
    trial = np.repeat(np.arange(n), 2 * n_rec)
    return pd.DataFrame(
        {
            "trial": trial,
            "controller": pd.Categorical(
                np.repeat(controllers, 2 * n_rec), categories=list(CONTROLLERS)
            ),
            "robot": np.tile(np.repeat(np.array([1, 2], dtype=np.int8), n_rec), n),
            "time_s": np.tile(result.time_s, 2 * n),
            "target_deg": tgt * DEG_PER_RAD,
            "angle_deg": per_robot(result.angle_rad, DEG_PER_RAD),
            "sensed_target_deg": per_robot(result.sensed_target_rad, DEG_PER_RAD),
            "decoded_target_deg": per_robot(result.decoded_target_rad, DEG_PER_RAD),
            "interaction_torque_Nm": per_robot(result.sensed_torque_Nm),
            "motor_torque_Nm": per_robot(result.motor_torque_Nm),
        }
    )
