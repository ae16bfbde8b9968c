"""The model-plant check (``soie validate``): do the models that pick lambda predict the plant?

For every robot-robot condition (own biases b1, b2 in 0..7 deg, sensing std 0.05 deg) and
for each controller, the 1 kHz plant (:mod:`soie.sim.linear_dyad`, the linear regime of
:func:`soie.sim.dyad.simulate_dyad`: no hand, no saturation) runs M paths. The controllers,
per reading r of :mod:`soie.readings`:

- ``soie``: robot 1 at ``lambda*_r(b1, b2)``, robot 2 at ``lambda*_r(b2, b1)``;
- ``low`` / ``high``: both at the minimum / maximum of the same reading's map;
- ``best_response``: robot 1 at its best lambda against robot 2 held at
  ``lambda*_r(b2, b1)``, from the exact 1 kHz moments
  (:func:`~soie.experiments.validate_models.best_response_1khz`);

and, as a reference that is not a reading, ``soie`` and ``best_response`` of
``dyad_1khz``: the fixed point of the two robots' exact plant best responses.

On the plant's 100 Hz samples (10 ms ... 10 s) each row (condition, controller, robot)
gets the measured mean error, error variance (position, deg) and SOIE cost Jbar (the
Methods' sum with P_hat over the M paths, R lambda^2 per sample), with standard errors, and
each model's prediction of the same (:mod:`soie.experiments.validate_models`). The regret
of a reading in a condition is ``(J(lambda*) - J(best)) / J(lambda*)`` for robot 1,
exact (dyad_1khz) and measured (Monte Carlo, paired paths).

Errors are in the plant's frame, ``e = q - q*`` (deg). The motor noise sigma_zeta is the
same number in the plant (held 1 ms) and in the models (held per model step), as
:mod:`soie.readings` states; the readings' lambda* are computed with it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from soie._errors import InputError
from soie._io import atomic_write_json, write_figure, write_frame
from soie.experiments.robot_robot import FULL_BIASES_DEG, trial_seed
from soie.experiments.validate_models import (
    SampledMoments,
    best_response_1khz,
    dyad_1khz,
    reading_moments,
)
from soie.experiments.validate_summary import CHECK, MODELS, summarise
from soie.impedance_map import ImpedanceMap, impedance_map
from soie.model import DEG_PER_RAD
from soie.params import SOIEParams, paper_defaults
from soie.readings import DEFAULT_MOTOR_STD_NM, READINGS, check_reading
from soie.sampled import SampledModel, sampled_moments
from soie.sampled_equilibrium import sampled_equilibria
from soie.sim.dyad import DyadParams
from soie.sim.linear_dyad import LinearDyadStats, simulate_linear_dyad
from soie.sim.target import ROBOT_ROBOT_TARGET

__all__ = [
    "CONTROLLERS",
    "ValidateResult",
    "run_validate",
]

FloatArray = NDArray[np.float64]

#: The controllers run for each reading (and for the dyad_1khz reference: soie, best_response).
CONTROLLERS: tuple[str, ...] = ("soie", "low", "high", "best_response")

_SAMPLES = 1000  # 100 Hz samples of a 10 s trial


@dataclass(frozen=True)
class _Controller:
    name: str
    reading: str
    lam_1: FloatArray  # (B, B): robot 1's lambda in condition (i, j)
    lam_2: FloatArray  # (B, B): robot 2's


@dataclass(frozen=True, eq=False)
class ValidateResult:
    """The outcome of :func:`run_validate`.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per (condition, controller, robot): ``bias_1_deg``, ``bias_2_deg``,
        ``controller``, ``reading``, ``robot``, ``own_bias_deg``, ``partner_bias_deg``,
        ``lambda_own``, ``lambda_partner``; the plant's ``measured_mean_error_deg``,
        ``measured_variance_deg2``, ``measured_cost`` and their ``_se``; per model m of
        :data:`~soie.experiments.validate_models.MODELS`: ``m_mean_error_deg``,
        ``m_variance_deg2``, ``m_cost``, ``m_mean_gap_deg`` (model - plant),
        ``m_cost_rel_gap`` ((model - plant) / plant), ``m_variance_ratio`` (model / plant)
        and ``m_mean_z``, ``m_variance_z``, ``m_cost_z`` (gap / standard error).
    regrets : pandas.DataFrame
        One row per (reading, condition): ``lambda_star_1``, ``lambda_star_2``,
        ``lambda_best_1``, ``cost_star_exact``, ``cost_best_exact``, ``regret_exact``,
        ``cost_star_mc``, ``cost_best_mc``, ``regret_mc``, ``regret_mc_se``, ``confirmed``
        (the two within 3 standard errors).
    maps : dict of str to ImpedanceMap
        The readings' lambda* maps (own x partner bias).
    equilibrium : ndarray, shape (B, B)
        The sampled reading's fixed point
        (:func:`soie.sampled_equilibrium.sampled_equilibria`): robot 1's lambda in
        condition (b1, b2).
    summary : dict
        :func:`~soie.experiments.validate_summary.summarise` of the two tables, with the
        settings.
    """

    table: pd.DataFrame
    regrets: pd.DataFrame
    maps: dict[str, ImpedanceMap]
    equilibrium: FloatArray
    summary: dict[str, Any]

    def save(
        self, out_dir: str | Path, *, figures: Mapping[str, Any] | None = None
    ) -> dict[str, Path]:
        """Write ``validate.parquet/.csv``, ``regret.parquet/.csv``, figures, ``summary.json``.

        Parameters
        ----------
        out_dir : str or pathlib.Path
            Output folder (created if missing).
        figures : mapping of str to matplotlib.figure.Figure, optional
            Figures by file stem (:func:`soie.figures.validate.figures`).

        Returns
        -------
        dict of str to pathlib.Path
            The written files by key; ``summary.json`` is written last.
        """
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise InputError(f"--out {out} exists and is not a folder: give a folder path")
        paths = {
            "table": write_frame(self.table, out / "validate.parquet"),
            "table_csv": write_frame(self.table, out / "validate.csv"),
            "regret": write_frame(self.regrets, out / "regret.parquet"),
            "regret_csv": write_frame(self.regrets, out / "regret.csv"),
        }
        for stem, fig in (figures or {}).items():
            paths[stem] = write_figure(fig, out / f"{stem}.png")
        paths["summary"] = atomic_write_json(out / "summary.json", self.summary)
        return paths


def _readings(readings: Sequence[str] | None) -> tuple[str, ...]:
    if readings is None:
        return READINGS
    if isinstance(readings, str):
        readings = [readings]
    out = tuple(dict.fromkeys(check_reading(r) for r in readings))
    if not out:
        raise InputError("give at least one reading")
    return out


def _plant_rows(
    stats: LinearDyadStats, lam: FloatArray, params: SOIEParams
) -> dict[str, FloatArray]:
    """Measured mean error, variance and cost (with SEs) per (cond, ctrl, robot)."""
    c = params.cost
    M = stats.n_paths
    d2 = DEG_PER_RAD**2
    out: dict[str, FloatArray] = {}
    mean = stats.mean()[..., :2] * DEG_PER_RAD
    out["mean"], out["mean_se"] = mean, stats.mean_se()[..., :2] * DEG_PER_RAD
    out["var"], out["var_se"] = stats.variance()[..., :2] * d2, stats.variance_se()[..., :2] * d2
    per = c.q_position * stats.path_sq[..., :2] + c.q_velocity * stats.path_sq[..., 2:]
    costs = stats.n_samples * (per * d2 + c.effort_weight * lam[:, :, None, :] ** 2)
    out["path_cost"] = costs  # (cond, ctrl, M, robot)
    out["cost"] = costs.mean(axis=2)
    out["cost_se"] = costs.std(axis=2, ddof=1) / math.sqrt(M)
    return out


def _model_rows(
    params: SOIEParams,
    model: SampledModel,
    own_b: FloatArray,
    par_b: FloatArray,
    l_own: FloatArray,
    l_par: FloatArray,
) -> dict[str, SampledMoments]:
    motor = params.noise.motor_std_Nm
    out = {
        r: reading_moments(r, params, own_b, par_b, l_own, l_par, n_samples=_SAMPLES)
        for r in READINGS
        if r != "sampled"
    }
    out["sampled"] = sampled_moments(model, own_b, par_b, l_own, l_par)[0]
    out[CHECK] = dyad_1khz(
        own_b, par_b, l_own, l_par, std_deg=params.noise.own_std_deg, motor_std_Nm=motor
    )[0]
    return out


def run_validate(
    *,
    paths: int = 100,
    seed: int = 0,
    readings: Sequence[str] | None = None,
    motor_std_Nm: float = DEFAULT_MOTOR_STD_NM,
    biases_deg: Sequence[float] = FULL_BIASES_DEG,
    sigma_deg: float = 0.05,
    chunk_steps: int = 500,
) -> ValidateResult:
    """Run the model-plant check.

    Parameters
    ----------
    paths : int
        Plant paths M per (condition, controller), >= 3; the controllers of a condition
        share them (common random numbers). 100.
    seed : int
        Root seed: condition (b1, b2) uses
        :func:`soie.experiments.robot_robot.trial_seed` (seed, b1, b2) and path p its child p.
    readings : sequence of str, optional
        Readings whose controllers run (default: all of :data:`soie.readings.READINGS`).
        Every model is compared on every row whatever this is.
    motor_std_Nm : float
        sigma_zeta, Nm, of the plant and of every model
        (:data:`soie.readings.DEFAULT_MOTOR_STD_NM`); 0 is the degenerate case.
    biases_deg : sequence of float
        Own biases of each robot, deg (the 8 of the paper).
    sigma_deg : float
        Sensing std of each robot per sample, deg.
    chunk_steps : int
        Control steps of noise drawn at once (memory only; the bits do not depend on it).

    Returns
    -------
    ValidateResult
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    if isinstance(paths, bool) or not isinstance(paths, int | np.integer) or paths < 3:
        raise InputError(f"paths must be an integer >= 3, got {paths!r}")
    if not (isinstance(motor_std_Nm, int | float) and math.isfinite(motor_std_Nm)):
        raise InputError(f"motor std must be a finite number of Nm, got {motor_std_Nm!r}")
    if motor_std_Nm < 0:
        raise InputError(f"motor std must be >= 0 Nm, got {motor_std_Nm!r}")
    if not (math.isfinite(sigma_deg) and sigma_deg >= 0):
        raise InputError(f"sigma_deg must be finite and >= 0, got {sigma_deg!r}")
    names = _readings(readings)
    b = np.asarray([float(v) for v in biases_deg])
    if b.ndim != 1 or b.size < 1 or not np.all(np.isfinite(b)) or np.unique(b).size != b.size:
        raise InputError("biases_deg must be distinct finite numbers (deg)")
    B = b.size
    timing: dict[str, float] = {}
    t_all = time.perf_counter()
    params = paper_defaults().with_(own_std_deg=sigma_deg, motor_std_Nm=float(motor_std_Nm))
    opts: dict[str, Any] = {"std_deg": sigma_deg, "motor_std_Nm": float(motor_std_Nm)}

    # The sampled reading's model of this plant: both robots' sensing std sigma_deg, the
    # plant's motor noise (0 too: the degenerate case is the plant's here).
    model = SampledModel.robot_robot(
        params.with_(partner_std_deg=sigma_deg), motor_std_Nm=float(motor_std_Nm)
    )
    b1 = np.repeat(b, B)
    b2 = np.tile(b, B)
    t = time.perf_counter()
    maps = {r: impedance_map(b, b, params, reading=r) for r in names if r != "sampled"}
    timing["maps_s"] = time.perf_counter() - t
    t = time.perf_counter()
    eq = sampled_equilibria(model, b1, b2)
    eq_lam = eq.lam[:, 0].reshape(B, B)
    if "sampled" in names:
        c = model.dyad.own.cost
        span = c.lambda_max - c.lambda_min
        on_bound = (eq_lam <= c.lambda_min + 1e-9 * span) | (eq_lam >= c.lambda_max - 1e-9 * span)
        maps["sampled"] = ImpedanceMap(
            own_bias_deg=b,
            partner_bias_deg=b,
            lambda_=eq_lam,
            cost=eq.cost[:, 0].reshape(B, B),
            cost_se=np.zeros((B, B)),  # exact: no sampling error
            at_bound=on_bound,
            params=params,
            reading="sampled",
            period_s=model.period_s,
            other_equilibria=int(np.count_nonzero(eq.several)),
        )
        maps = {r: maps[r] for r in names}
    timing["sampled_equilibria_s"] = time.perf_counter() - t
    t = time.perf_counter()
    ctrls: list[_Controller] = []
    stars: dict[str, FloatArray] = {r: maps[r].lambda_ for r in names}
    best: dict[str, FloatArray] = {}
    for r, L in stars.items():
        lb, _ = best_response_1khz(b1, b2, L.T.ravel(), cost=params.cost, **opts)
        best[r] = lb.reshape(B, B)
        ctrls.append(_Controller("soie", r, L, L.T))
        lo, hi = np.full((B, B), L.min()), np.full((B, B), L.max())
        ctrls.append(_Controller("low", r, lo, lo))
        ctrls.append(_Controller("high", r, hi, hi))
        ctrls.append(_Controller("best_response", r, best[r], L.T))
    timing["best_responses_s"] = time.perf_counter() - t

    lam = np.stack(
        [np.stack([c.lam_1.ravel(), c.lam_2.ravel()], axis=-1) for c in ctrls], axis=1
    )  # (cond, ctrl, 2)
    K = lam * DEG_PER_RAD
    rho = params.agent.rho_s
    seeds = [trial_seed(seed, x, y) for x, y in zip(b1, b2, strict=True)]
    t = time.perf_counter()
    stats = simulate_linear_dyad(
        K,
        rho * K,
        bias_deg=np.stack([b1, b2], axis=-1),
        std_deg=sigma_deg,
        seeds=seeds,
        n_paths=int(paths),
        params=DyadParams(motor_std_Nm=float(motor_std_Nm)),
        target=ROBOT_ROBOT_TARGET,
        chunk_steps=chunk_steps,
    )
    timing["plant_s"] = time.perf_counter() - t
    if stats.n_samples != _SAMPLES:
        raise InputError("the robot-robot trial must give 1000 samples at 100 Hz")

    t = time.perf_counter()
    plant = _plant_rows(stats, lam, params)
    n_cond, n_ctrl = lam.shape[:2]
    # Rows: (cond, ctrl, robot); robot 2's own bias is b2 and its partner's b1.
    own_b = np.stack([b1, b2], axis=-1)[:, None, :].repeat(n_ctrl, axis=1)
    par_b = np.stack([b2, b1], axis=-1)[:, None, :].repeat(n_ctrl, axis=1)
    l_own = lam
    l_par = lam[..., ::-1]
    models = _model_rows(params, model, own_b, par_b, l_own, l_par)
    timing["models_s"] = time.perf_counter() - t

    cols: dict[str, Any] = {
        "bias_1_deg": np.repeat(b1, n_ctrl * 2),
        "bias_2_deg": np.repeat(b2, n_ctrl * 2),
        "controller": np.tile(np.repeat([c.name for c in ctrls], 2), n_cond),
        "reading": np.tile(np.repeat([c.reading for c in ctrls], 2), n_cond),
        "robot": np.tile([1, 2], n_cond * n_ctrl),
        "own_bias_deg": own_b.ravel(),
        "partner_bias_deg": par_b.ravel(),
        "lambda_own": l_own.ravel(),
        "lambda_partner": l_par.ravel(),
    }
    pm, pv, pc = plant["mean"].ravel(), plant["var"].ravel(), plant["cost"].ravel()
    pm_se, pv_se, pc_se = (plant[k].ravel() for k in ("mean_se", "var_se", "cost_se"))
    cols.update(
        measured_mean_error_deg=pm,
        measured_mean_error_se_deg=pm_se,
        measured_variance_deg2=pv,
        measured_variance_se_deg2=pv_se,
        measured_cost=pc,
        measured_cost_se=pc_se,
    )
    fb = stats.max_feedback_Nm.ravel()
    cols["measured_max_feedback_Nm"] = fb
    with np.errstate(divide="ignore", invalid="ignore"):
        for m in (*MODELS, CHECK):
            mom = models[m]
            mm = mom.mean[..., 0].ravel()
            mv = mom.variance[..., 0].ravel()
            mc = mom.cost(l_own, params.cost).ravel()
            cols[f"{m}_mean_error_deg"] = mm
            cols[f"{m}_variance_deg2"] = mv
            cols[f"{m}_cost"] = mc
            cols[f"{m}_mean_gap_deg"] = mm - pm
            cols[f"{m}_cost_rel_gap"] = (mc - pc) / pc
            cols[f"{m}_variance_ratio"] = mv / pv
            cols[f"{m}_mean_z"] = (mm - pm) / pm_se
            cols[f"{m}_variance_z"] = (mv - pv) / pv_se
            cols[f"{m}_cost_z"] = (mc - pc) / pc_se
    table = pd.DataFrame(cols)

    regrets = _regrets(ctrls, stars, best, plant, b1, b2, params, opts)
    timing["total_s"] = time.perf_counter() - t_all
    summary = summarise(table, regrets)
    summary.update(
        conditions=int(n_cond),
        paths=int(paths),
        seed=int(seed),
        motor_std_Nm=float(motor_std_Nm),
        sigma_deg=float(sigma_deg),
        readings=list(names),
        controllers=[f"{c.name}:{c.reading}" for c in ctrls],
        constant_low_high="the minimum and maximum of the same reading's lambda* map",
        maps={r: {"lambda_min": m.lambda_min, "lambda_max": m.lambda_max} for r, m in maps.items()},
        equilibrium_iterations=int(np.max(eq.iterations)),
        equilibrium={
            "reading": "sampled",
            "start": eq.start.tolist(),
            "converged": int(np.count_nonzero(eq.status == "converged")),
            "conditions_with_another_equilibrium": int(np.count_nonzero(eq.several)),
            "others_checked_from": "the four corners of the lambda bounds",
        },
        hand=False,
        plant="linear 1 kHz kernel (soie.sim.linear_dyad): no hand, no saturation; "
        "feedforward of the handle inertia, start on the target",
        linear_regime={
            "max_mean_feedback_Nm": float(np.max(fb)),
            "motor_limit_Nm": DyadParams().hi5.motor_max_torque_Nm,
        },
        frame="e = q - q* (deg): positive where the handle leads the target",
        samples="the plant's 100 Hz samples at 10 ms ... 10 s (1000); the 10 ms models' "
        "grid i = 1..1000 (10 s); sampled and dyad_1khz at the plant's sample times",
        timing_s=timing,
    )
    return ValidateResult(
        table=table, regrets=regrets, maps=maps, equilibrium=eq_lam, summary=summary
    )


def _regrets(
    ctrls: list[_Controller],
    stars: dict[str, FloatArray],
    best: dict[str, FloatArray],
    plant: dict[str, FloatArray],
    b1: FloatArray,
    b2: FloatArray,
    params: SOIEParams,
    opts: dict[str, Any],
) -> pd.DataFrame:
    """Robot 1's regret per (reading, condition), exact and by Monte Carlo (paired paths)."""
    index = {(c.name, c.reading): k for k, c in enumerate(ctrls)}
    frames = []
    for r, L in stars.items():
        ls1, ls2, lb1 = L.ravel(), L.T.ravel(), best[r].ravel()
        o_star, _ = dyad_1khz(b1, b2, ls1, ls2, **opts)
        o_best, _ = dyad_1khz(b1, b2, lb1, ls2, **opts)
        j_star = o_star.cost(ls1, params.cost)
        j_best = o_best.cost(lb1, params.cost)
        cs = plant["path_cost"][:, index[("soie", r)], :, 0]  # (cond, M)
        cb = plant["path_cost"][:, index[("best_response", r)], :, 0]
        M = cs.shape[1]
        Js, Jb = cs.mean(axis=1), cb.mean(axis=1)
        # A zero cost at lambda* (no disturbance, lambda* = 0) leaves nothing to regret.
        with np.errstate(divide="ignore", invalid="ignore"):
            reg = np.where(Js > 0, (Js - Jb) / Js, 0.0)
            infl = (cs - cb) - reg[:, None] * cs  # delta method of the ratio
            se = np.where(Js > 0, infl.std(axis=1, ddof=1) / math.sqrt(M) / Js, 0.0)
            reg_exact = np.where(j_star > 0, (j_star - j_best) / j_star, 0.0)
        frames.append(
            pd.DataFrame(
                {
                    "reading": r,
                    "bias_1_deg": b1,
                    "bias_2_deg": b2,
                    "lambda_star_1": ls1,
                    "lambda_star_2": ls2,
                    "lambda_best_1": lb1,
                    "cost_star_exact": j_star,
                    "cost_best_exact": j_best,
                    "regret_exact": reg_exact,
                    "cost_star_mc": Js,
                    "cost_best_mc": Jb,
                    "regret_mc": reg,
                    "regret_mc_se": se,
                    "confirmed": np.abs(reg - reg_exact) <= 3.0 * se + 1e-9,
                }
            )
        )
    return pd.concat(frames, ignore_index=True)
