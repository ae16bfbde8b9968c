"""The measured values of ``soie claims`` with their uncertainty, per experiment.

Each function turns one experiment's result into the flat measured values its claims read
(:mod:`soie.criteria`): the summary's numbers (:func:`flatten`), and beside them

- **units** (a value as an array over the experiment's units, paired by index): the 64
  robot-robot conditions (one trial per condition and controller), the participants of
  the human-robot experiment (their SOIE - HIC differences);
- **standard errors** (``key:se``) where a value has no units: the least-squares slope's
  SE; Fisher's ``(1 - r^2) / sqrt(n - 3)`` for a Pearson r; the per-pair SEs of the
  time-domain human-human effects;
- for a **deterministic output** (the map, the closed-form human-human prediction, the
  human-robot robot gains), its moves ``key:dirs`` when each fitted input is moved by its
  fit's spread (the SE is their norm, and outputs are paired by input): Table I's fitted sharp bias,
  noisy bias and effort weight R, whose spread the paper does not give, so soie's own
  particle-swarm seed spread is used (:func:`fit_spread`: the swarm alone on the shipped
  synthetic set, seeds ``seed .. seed + 2``); ``se = sqrt(sum_i ((f(x + s_i) - f(x -
  s_i)) / 2)^2)`` (:func:`input_moves`);
- **resolutions** (``key:resolution``): one recording sample (10 ms) for a delay; the
  search's final grid step (:func:`solver_resolution`) for a stiffness from lambda*;
- **floors** (``key:floor``) of the human-robot p values: the smallest Holm-corrected p of
  an exact two-sided Wilcoxon test with n participants over m comparisons,
  ``min(1, m 2^(1 - n))`` (:func:`wilcoxon_floor`);
- **flags**: ``key:at_bound`` for a lambda* on a search bound, ``key:degenerate`` for a
  stiffness that rests on a degenerate modelled partner
  (:func:`soie.experiments.human_partner.partner_fixed_point`).

:func:`soie.report.part_measures.part_measures` gives the same for one part of ``soie
reproduce``; :func:`dyad_part` takes the time-domain human-human part out of a human-human
summary.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from scipy import stats

__all__ = [
    "dyad_part",
    "fit_spread",
    "flatten",
    "human_human_values",
    "input_moves",
    "map_summary",
    "map_values",
    "robot_robot_values",
    "solver_resolution",
    "wilcoxon_floor",
]

#: The fitted inputs of Table I and the names of their spreads.
FITTED = ("sharp_bias_deg", "noisy_bias_deg", "effort_weight")
_RR_MEASURES = ("pearson_r", "snr_db", "delay_s", "effort_rms_Nm", "error_rms_deg")


def flatten(tree: Mapping[str, Any], prefix: str) -> dict[str, float]:
    """The numbers of a nested summary, keyed by their dotted path under ``prefix``.

    Parameters
    ----------
    tree : mapping
        A JSON-like summary (nested dicts; lists, strings and booleans are left out).
    prefix : str
        The first part of every key (the experiment's name).

    Returns
    -------
    dict of str to float
        ``{"prefix.a.b": value}``; None becomes NaN.
    """
    out: dict[str, float] = {}
    for k, v in tree.items():
        key = f"{prefix}.{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key))
        elif v is None:
            out[key] = math.nan
        elif isinstance(v, int | float | np.integer | np.floating) and not isinstance(
            v, bool | np.bool_
        ):
            out[key] = float(v)
    return out


def wilcoxon_floor(n: int, m: int) -> float:
    """The smallest Holm-corrected p of exact two-sided Wilcoxon signed-rank tests.

    With n paired units the smallest two-sided p is ``2 / 2^n`` (every difference of one
    sign); Holm multiplies the smallest of m p values by m.

    Parameters
    ----------
    n : int
        Paired units (participants).
    m : int
        Comparisons in the Holm family.

    Returns
    -------
    float
        ``min(1, m 2^(1 - n))``; 12 participants over 4 conditions: 0.001953.
    """
    return min(1.0, m * 2.0 ** (1 - n))


def solver_resolution(cost: Any, *, grid_points: int = 101, zoom_points: int = 21) -> float:
    """The final grid step of the lambda* search, as a stiffness, Nm/rad.

    :func:`soie.search.optimize_conditions`: a grid of ``grid_points`` over [lambda_min,
    lambda_max], then two zoom levels each ``2 / (zoom_points - 1)`` of the step.

    Parameters
    ----------
    cost : CostParams
        The lambda bounds.
    grid_points, zoom_points : int
        The search's defaults.

    Returns
    -------
    float
        Nm/rad (``lambda * 180 / pi``).
    """
    step = (cost.lambda_max - cost.lambda_min) / (grid_points - 1)
    return float(step * (2 / (zoom_points - 1)) ** 2 * 180.0 / math.pi)


@functools.lru_cache(maxsize=4)
def fit_spread(seed: int = 0, quick: bool = False) -> dict[str, float]:
    """soie's particle-swarm seed spread of Table I's three fitted inputs.

    The swarm alone (no polish), three seeds ``seed, seed + 1, seed + 2``, fitted to the
    shipped synthetic human-human set (made at Table I's values); the sd (ddof 1) of each
    fitted value over the seeds.

    Parameters
    ----------
    seed : int
        First seed.
    quick : bool
        The quick swarm (12 particles, 25 iterations) instead of 24 x 60.

    Returns
    -------
    dict of str to float
        ``{"sharp_bias_deg", "noisy_bias_deg", "effort_weight"}``: deg, deg, dimensionless
        (cached per seed and ``quick``: the same numbers every call; do not change it).
    """
    from soie.data import read_dataset
    from soie.experiments.human_human import fit_human

    n_particles, n_iter = (12, 25) if quick else (24, 60)
    fit = fit_human(
        read_dataset("synthetic_human_human"),
        seed=seed,
        n_particles=n_particles,
        n_iter=n_iter,
        polish=False,
        n_seeds=3,
    )
    spread = fit.result.seed_spread
    if spread is None:
        raise RuntimeError("the fit gave no seed spread")
    return {k: float(np.std(spread.values[k], ddof=1)) for k in FITTED}


def input_moves(
    f: Callable[[dict[str, float]], Mapping[str, float]],
    base: Mapping[str, float],
    spread: Mapping[str, float],
) -> dict[str, list[float]]:
    """How each output of a deterministic ``f`` moves with the spread of its inputs.

    Each input is moved by +- its spread, one at a time; the output's entry for it is half
    the central difference, ``(f(x + s_i) - f(x - s_i)) / 2``. The output's SE is the norm
    of its entries (the inputs' errors taken as independent), and two outputs are paired
    input by input (:mod:`soie.criteria`, ``key:dirs``).

    Parameters
    ----------
    f : callable
        ``f(inputs) -> {output: value}``.
    base : mapping of str to float
        The inputs' values, each in its input's unit.
    spread : mapping of str to float
        The spread of the inputs moved (a subset of ``base``'s keys), each in the same unit
        as its input.

    Returns
    -------
    dict of str to list of float
        ``{output: [entry per input moved]}``, in each output's unit.
    """
    out: dict[str, list[float]] = {}
    for name, s in spread.items():
        up = f({**base, name: base[name] + s})
        down = f({**base, name: base[name] - s})
        for k in up:
            out.setdefault(k, []).append(0.5 * (up[k] - down[k]))
    return out


# ------------------------------------------------------------------------- experiments


def dyad_part(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The ``human_human_dyad`` part of a human-human summary, as its claims read it.

    Parameters
    ----------
    summary : mapping
        A ``soie human-human`` summary with the time-domain entries (``dyad``,
        ``dyad_pattern``, ``dyad_error_pattern``).

    Returns
    -------
    dict
        ``{"pattern", "error_pattern", "conditions"}``.
    """
    return {
        "pattern": summary["dyad_pattern"],
        "error_pattern": summary["dyad_error_pattern"],
        "conditions": summary["dyad"],
    }


def map_summary(reading: str = "paper", imap: Any = None) -> tuple[Any, dict[str, Any]]:
    """The robot-robot experiment's SOIE map (Fig. 2A) and lambda* in the human-robot conditions.

    The map is the one :func:`~soie.experiments.robot_robot.run_robot_robot` uses by default:
    own x partner biases 0..7 deg, Table I with the motor noise
    :data:`soie.readings.DEFAULT_MOTOR_STD_NM`, under ``reading``. The four human-robot
    conditions (SN, SS, NS, NN) use the human-robot experiment's model (Table I, no motor
    noise; :func:`soie.experiments.human_robot.robot_gains`).

    Parameters
    ----------
    reading : str
        The model reading (:mod:`soie.readings`).
    imap : ImpedanceMap, optional
        A map already made under ``reading`` (a robot-robot run's); computed when None.

    Returns
    -------
    ImpedanceMap, dict
        The map, and the summary: ``reading``, the map's ``own_effect_Nm_per_rad`` and
        ``partner_effect_Nm_per_rad``
        (:meth:`~soie.impedance_map.ImpedanceMap.effect_sizes`), ``map_min_lambda``,
        ``map_max_lambda``, ``motor_std_Nm``, and ``stiffness_Nm_per_rad`` and ``lambda``
        by human-robot condition.
    """
    from soie.experiments.robot_robot import FULL_BIASES_DEG
    from soie.impedance_map import impedance_map
    from soie.optimize import optimal_impedance
    from soie.params import HUMAN_ROBOT_CONDITIONS, SOIEParams, paper_defaults
    from soie.readings import DEFAULT_MOTOR_STD_NM, check_reading

    check_reading(reading)
    if imap is None:
        full = np.asarray(FULL_BIASES_DEG)
        model = SOIEParams().with_(motor_std_Nm=DEFAULT_MOTOR_STD_NM)
        imap = impedance_map(full, full, model, reading=reading)
    params = paper_defaults()
    hr = {
        name: optimal_impedance(params.with_(own_bias_deg=nu, partner_bias_deg=mu), reading=reading)
        for name, (nu, mu) in HUMAN_ROBOT_CONDITIONS.items()
    }
    summary = {
        "reading": reading,
        **imap.effect_sizes(),
        "map_min_lambda": imap.lambda_min,
        "map_max_lambda": imap.lambda_max,
        "motor_std_Nm": math.nan if imap.params is None else imap.params.noise.motor_std_Nm,
        "stiffness_Nm_per_rad": {c: r.stiffness_Nm_per_rad for c, r in hr.items()},
        "lambda": {c: r.lambda_ for c, r in hr.items()},
    }
    return imap, summary


def robot_robot_values(result: Any) -> dict[str, Any]:
    """The robot-robot values over its conditions (a run of ``run_robot_robot``).

    Parameters
    ----------
    result : RobotRobotResult
        The run.

    Returns
    -------
    dict
        The flattened summary under ``robot_robot``, each measure of each controller as
        an array over the conditions (sorted by the two biases, so paired across
        controllers), the delays' resolution (one recording sample), the slopes' and the
        Pearson r's SEs.
    """
    from soie.sim.hi5 import Hi5Params

    out: dict[str, Any] = flatten(result.summary, "robot_robot")
    t = result.trials.sort_values(["bias_1_deg", "bias_2_deg"])
    kinds = list(dict.fromkeys(t["controller"]))
    for m in _RR_MEASURES:
        for c in kinds:
            out[f"robot_robot.{m}.{c}"] = t.loc[t["controller"] == c, m].to_numpy(float)
    for c in kinds:
        out[f"robot_robot.delay_s.{c}:resolution"] = Hi5Params().record_period_s
    wide = t.pivot_table(
        index=["bias_1_deg", "bias_2_deg"], columns="controller", values="error_rms_deg"
    )
    nd = np.abs(
        wide.index.get_level_values(0).to_numpy(float)
        - wide.index.get_level_values(1).to_numpy(float)
    )
    for other in ("low", "high"):
        if other not in wide or "soie" not in wide or np.ptp(nd) == 0:
            continue
        y = (wide[other] - wide["soie"]).to_numpy(float)
        if np.ptp(y) == 0:
            continue
        fit = stats.linregress(nd, y)
        out[f"robot_robot.error_diff_vs_noise_diff_slope.{other}:se"] = float(fit.stderr)
        r, n = float(fit.rvalue), nd.size
        se_r = (1 - r * r) / math.sqrt(n - 3) if n > 3 else math.nan
        out[f"robot_robot.error_diff_vs_noise_diff_r.{other}:se"] = se_r
    return out


def map_values(
    reading: str,
    motor_std_Nm: float,
    spread: Mapping[str, float],
    imap: Any = None,
    model: Any = None,
) -> tuple[Any, dict[str, float]]:
    """The map part under one reading and motor noise, with the SE of its effect sizes.

    Parameters
    ----------
    reading : str
        The model reading.
    motor_std_Nm : float
        The map model's motor noise, Nm.
    spread : mapping
        :func:`fit_spread` (the map's fitted input is the effort weight R).
    imap : ImpedanceMap, optional
        The map at these settings, when already made.
    model : SOIEParams, optional
        The map's model in place of Table I with ``motor_std_Nm`` (``soie explain``'s
        fitted settings); its effort weight is the input moved.

    Returns
    -------
    ImpedanceMap, dict
        The map, and its values under ``map`` (:func:`map_summary`),
        with ``:se`` of both effects and their resolution (:func:`solver_resolution`).
    """
    from soie.experiments.robot_robot import FULL_BIASES_DEG
    from soie.impedance_map import impedance_map
    from soie.params import SOIEParams

    full = np.asarray(FULL_BIASES_DEG)
    if model is None:
        model = SOIEParams().with_(motor_std_Nm=motor_std_Nm)
    if imap is None:
        imap = impedance_map(full, full, model, reading=reading)
    imap, summary = map_summary(reading, imap)
    out: dict[str, Any] = dict(flatten(summary, "map"))

    def effects(x: dict[str, float]) -> dict[str, float]:
        m = impedance_map(
            full, full, model.with_(effort_weight=x["effort_weight"]), reading=reading
        )
        return m.effect_sizes()

    r = model.cost.effort_weight
    dirs = input_moves(effects, {"effort_weight": r}, {"effort_weight": spread["effort_weight"]})
    for k, v in dirs.items():
        out[f"map.{k}:dirs"] = np.asarray(v)
        out[f"map.{k}:resolution"] = solver_resolution(model.cost)
    # An effect that reads a lambda* on a search bound (a map flat at lambda_max, as with the
    # doubled motor noise) is a bound, not a value: its claims are unresolved and say so.
    at = np.asarray(imap.at_bound, dtype=bool)
    out["map.own_effect_Nm_per_rad:at_bound"] = float(at[-1, :].any() or at[0, :].any())
    out["map.partner_effect_Nm_per_rad:at_bound"] = float(at[:, -1].any() or at[:, 0].any())
    return imap, out


def human_human_values(
    reading: str,
    summary: Mapping[str, Any],
    spread: Mapping[str, float],
    **model: Any,
) -> dict[str, Any]:
    """The closed-form human-human prediction with its SE from Table I's fitted inputs.

    Parameters
    ----------
    reading : str
        The one-agent reading.
    summary : mapping
        The run's summary (``run_human_human(..., dyad=False).summary``).
    spread : mapping
        :func:`fit_spread`.
    **model
        ``hyper`` (the :class:`~soie.sim.human.HumanHyper` moved, Table I's by default),
        and ``wrist`` and ``cost`` passed to
        :func:`~soie.experiments.human_model.predict_human_human` (``soie explain``'s
        fitted settings).

    Returns
    -------
    dict
        The flattened summary under ``human_human``, with ``:se`` of each pattern effect.
    """
    from soie.experiments.human_data import noise_pattern
    from soie.experiments.human_model import HumanHyper, predict_human_human
    from soie.params import CostParams

    out: dict[str, Any] = dict(flatten(summary, "human_human"))
    h = model.pop("hyper", None) or HumanHyper()
    base = {k: float(getattr(h, k)) for k in FITTED}

    def effects(x: dict[str, float]) -> dict[str, float]:
        table = predict_human_human(HumanHyper(**x), reading=reading, **model)
        got: dict[str, float] = {}
        for part, col in (("pattern", "cocontraction_Nm"), ("error_pattern", "error_deg")):
            p = noise_pattern(table, col)
            for name in ("own_noise_effect", "partner_noise_effect"):
                got[f"{part}.{name}"] = float(p[name])
        return got

    for k, v in input_moves(effects, base, spread).items():
        out[f"human_human.{k}:dirs"] = np.asarray(v)
    # A cocontraction is lambda* (180/pi) / kappa: it resolves no finer than the search's
    # final grid step (as a stiffness, solver_resolution) over kappa. The error effects
    # have no such linear map to lambda* and keep their moves only.
    from soie.sim.human import WristParams

    wrist = model.get("wrist") or WristParams()
    step = solver_resolution(model.get("cost") or CostParams()) / wrist.stiffness_gain_per_rad
    for name in ("own_noise_effect", "partner_noise_effect"):
        out[f"human_human.pattern.{name}:resolution"] = step
    return out
