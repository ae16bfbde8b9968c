"""``soie claims``: run soie's experiments per model reading and variant, judge every claim.

The measurement step runs the library's experiments and flattens their summaries into one
dict of measured values per **case** ``(reading, variant)``:

- ``robot_robot``: :func:`~soie.experiments.robot_robot.run_robot_robot` under the reading
  (its default disturbance: motor noise :data:`soie.readings.DEFAULT_MOTOR_STD_NM`), once
  with the experimenter's relaxed hand in handle 2 (variant ``"hand"``) and once without
  (``"no_hand"``), both with the same map;
- ``map``: that map's effect sizes (Fig. 2A; :func:`map_summary`);
- ``human_human``: :func:`~soie.experiments.human_human.run_human_human` (the prediction
  at Table I's hyper-parameters under the reading, its cocontraction and error patterns);
- ``human_robot``: :func:`~soie.experiments.human_robot.run_human_robot` with simulated
  participants, the robot's impedance chosen under the reading (its stiffness in the four
  conditions is the Fig. 4A claims' measurement).

A reading that does not model an experiment (:data:`UNMODELLED`: the human-human
prediction is a one-agent model, so it has no ``dyad`` reading) gives its claims a row
marked not modelled, neither held nor failed.

A summary ``{"a": {"b": 1.0}}`` of part ``p`` becomes the key ``"p.a.b"``
(:func:`flatten`; only numbers are kept, never the booleans an experiment computed about
itself). Every claim of :data:`soie.paper.CLAIMS` is then judged by
:func:`soie.claims.evaluate_cases`; ``quick`` runs smaller designs through the same code
paths. :func:`part_verdicts` judges the claims of one part on one summary, which is how
``soie reproduce`` takes its verdicts.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from soie import paper
from soie._errors import InputError
from soie._io import atomic_write_json, jsonable, write_figure, write_frame
from soie.claims import Claim, Verdict, evaluate, evaluate_cases, summarise

__all__ = [
    "COLUMNS",
    "PARTS",
    "UNMODELLED",
    "VARIANTS",
    "VARIANT_PARTS",
    "ClaimsResult",
    "case_ids",
    "claims_table",
    "dyad_part",
    "flatten",
    "map_summary",
    "measure",
    "part_verdicts",
    "readings",
    "run_claims",
]

#: The experiments measured, in the order of the paper (the first part of a claim's key).
PARTS: tuple[str, ...] = ("map", "robot_robot", "human_human", "human_human_dyad", "human_robot")
#: Robot-robot variants: the relaxed hand in handle 2, or no hand (the setup before it).
VARIANTS: tuple[str, ...] = ("hand", "no_hand")
#: (reading, experiment) pairs a reading does not model: the human-human closed form is a
#: one-agent model (paper and plant readings). The time-domain human-human experiment
#: (``human_human_dyad``) does not use the robot's reading: the same numbers under each.
UNMODELLED: frozenset[tuple[str, str]] = frozenset({("dyad", "human_human")})
#: Experiments measured once per variant (the others once per reading, variant "").
VARIANT_PARTS: frozenset[str] = frozenset({"robot_robot"})
#: Columns of ``claims.csv`` / ``claims.parquet``, in order.
COLUMNS: tuple[str, ...] = (
    "claim",
    "reading",
    "variant",
    "measured",
    "measured_text",
    "paper",
    "paper_value",
    "holds",
    "criterion",
    "kind",
    "title",
    "experiment",
    "source",
)


def readings() -> tuple[str, ...]:
    """The model readings soie knows (:data:`soie.readings.READINGS`)."""
    from soie.readings import READINGS

    return tuple(READINGS)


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


def case_ids(
    claims: Iterable[Claim] | None = None,
    reading_names: Sequence[str] | None = None,
    variants: Sequence[str] = VARIANTS,
) -> list[tuple[str, str, str]]:
    """The (claim, reading, variant) rows a run of :func:`run_claims` gives, in its order.

    Parameters
    ----------
    claims : iterable of Claim, optional
        Default: :data:`soie.paper.CLAIMS`.
    reading_names : sequence of str, optional
        Default: :func:`readings`.
    variants : sequence of str
        Robot-robot variants.

    Returns
    -------
    list of (str, str, str)
        One per row: a claim of a part in :data:`VARIANT_PARTS` once per variant, unless the
        reading does not model it (:data:`UNMODELLED`); every other claim once, variant "".
    """
    chosen = list(paper.CLAIMS.values()) if claims is None else list(claims)
    names = readings() if reading_names is None else tuple(reading_names)
    out = []
    for c in chosen:
        for r in names:
            per = c.experiment in VARIANT_PARTS and (r, c.experiment) not in UNMODELLED
            out += [(c.key, r, v) for v in (variants if per else ("",))]
    return out


def part_verdicts(
    part: str, summary: Mapping[str, Any], claims: Iterable[Claim] | None = None
) -> list[tuple[Claim, Verdict]]:
    """The claims of one experiment judged on its summary (what the report shows).

    Parameters
    ----------
    part : str
        One of :data:`PARTS`.
    summary : mapping
        The experiment's summary (``summary.json``; :func:`map_summary` for ``"map"``).
    claims : iterable of Claim, optional
        Default: the claims of :data:`soie.paper.CLAIMS` whose experiment is ``part``.

    Returns
    -------
    list of (Claim, Verdict)
        In the order of the claims.
    """
    if part not in PARTS:
        raise InputError(f"unknown part {part!r}: choose from {', '.join(PARTS)}")
    chosen = (
        [c for c in paper.CLAIMS.values() if c.experiment == part] if claims is None else claims
    )
    measured = flatten(summary, part)
    return [(c, evaluate(c, measured)) for c in chosen]


# ----------------------------------------------------------------------------- measuring


def _robot_robot(reading: str, variant: str, imap: Any, seed: int, quick: bool) -> Any:
    from soie.experiments.robot_robot import run_robot_robot

    hand = variant == "hand"
    return run_robot_robot(seed=seed, quick=quick, reading=reading, hand=hand, impedance_map=imap)


@functools.lru_cache(maxsize=4)
def _dyad(seed: int, quick: bool) -> dict[str, Any]:
    """The time-domain human-human part: it does not depend on the robot's reading."""
    from soie.experiments.human_human import dyad_settings, predict_human_human
    from soie.experiments.human_human_dyad import dyad_summary, simulate_human_human

    d = simulate_human_human(seed=seed, settings=dyad_settings(quick))
    return dyad_part(dyad_summary(d, predict_human_human()))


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


def _human_human(reading: str, seed: int, quick: bool) -> dict[str, Any]:
    from soie.experiments.human_human import run_human_human

    return run_human_human(seed=seed, quick=quick, reading=reading, dyad=False).summary


def _human_robot(reading: str, seed: int, quick: bool) -> dict[str, Any]:
    from soie.experiments.human_robot import run_human_robot
    from soie.experiments.human_robot_sim import HumanRobotSettings

    settings = HumanRobotSettings(reading=reading)
    return run_human_robot(seed=seed, quick=quick, settings=settings).summary


def measure(
    reading_names: Sequence[str],
    *,
    quick: bool = False,
    seed: int = 0,
    variants: Sequence[str] = VARIANTS,
    progress: Callable[[str], None] | None = None,
) -> tuple[dict[tuple[str, str], dict[str, float]], dict[str, float]]:
    """Run every experiment for every reading and variant; flatten the summaries.

    Parameters
    ----------
    reading_names : sequence of str
        Model readings (:func:`readings`).
    quick : bool
        Smaller designs through the same code paths: robot-robot biases 0, 3, 7 deg (27
        trials per variant), a smaller human-human swarm, 4 simulated participants.
    seed : int
        Root seed of every experiment.
    variants : sequence of str
        Robot-robot variants, a subset of :data:`VARIANTS`.
    progress : callable, optional
        Called with a short label before each step.

    Returns
    -------
    cases : dict
        ``{(reading, variant): measured}``: the map, human-human and human-robot values under
        variant ``""``, the robot-robot values under each variant.
    seconds : dict
        Wall time of each step, s (keys ``"<part> <reading>[ <variant>]"``).
    """
    bad = [v for v in variants if v not in VARIANTS]
    if bad or not variants:
        raise InputError(f"variants must be some of {', '.join(VARIANTS)}, got {variants!r}")
    known = readings()
    unknown = [r for r in reading_names if r not in known]
    if unknown or not reading_names:
        raise InputError(
            f"unknown reading(s) {', '.join(unknown) or '(none)'}: choose from {', '.join(known)}"
        )
    say = progress or (lambda _label: None)
    cases: dict[tuple[str, str], dict[str, float]] = {}
    seconds: dict[str, float] = {}

    def step(label: str, fn: Callable[[], Any]) -> Any:
        say(label)
        t0 = time.perf_counter()
        out = fn()
        seconds[label] = time.perf_counter() - t0
        return out

    for reading in reading_names:
        base: dict[str, float] = {}
        imap = None
        for variant in variants:
            label = f"robot_robot {reading} {variant}"
            rr = step(label, partial(_robot_robot, reading, variant, imap, seed, quick))
            imap = rr.impedance_map  # the same map for every variant of a reading
            cases[(reading, variant)] = flatten(rr.summary, "robot_robot")
        _, msum = step(f"map {reading}", partial(map_summary, reading, imap))
        base.update(flatten(msum, "map"))
        if (reading, "human_human") not in UNMODELLED:
            hh = step(f"human_human {reading}", partial(_human_human, reading, seed, quick))
            base.update(flatten(hh, "human_human"))
        dy = step(f"human_human_dyad {reading}", partial(_dyad, seed, quick))
        base.update(flatten(dy, "human_human_dyad"))
        hr = step(f"human_robot {reading}", partial(_human_robot, reading, seed, quick))
        base.update(flatten(hr, "human_robot"))
        cases[(reading, "")] = base
    return cases, seconds


# ------------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class ClaimsResult:
    """Every claim judged in every case.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per (claim, reading, variant), the columns of :data:`COLUMNS`.
    summary : dict
        :func:`soie.claims.summarise` of the rows: held and failed per reading.
    measured : dict
        The measured values of each case, ``{"reading/variant": {key: value}}``.
    settings : dict
        ``quick``, ``seed``, ``readings``, ``variants`` and the wall time of each step (s).
    """

    table: pd.DataFrame
    summary: dict[str, Any]
    measured: dict[str, dict[str, float]]
    settings: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        """The JSON of ``soie claims --json``: keys ``claims`` (the rows) and ``summary``."""
        return jsonable(
            {
                "claims": self.table.to_dict(orient="records"),
                "summary": self.summary,
                "settings": self.settings,
            }
        )

    def save(self, out_dir: str | Path, *, figure: Any | None = None) -> dict[str, Path]:
        """Write ``claims.csv``, ``claims.parquet``, ``measured.json``, ``claims.json``.

        Parameters
        ----------
        out_dir : str or pathlib.Path
            Output folder (created if missing).
        figure : matplotlib.figure.Figure, optional
            The matrix (:func:`soie.figures.claims.matrix_figure` of ``table``), written
            as ``claims_matrix.png``.

        Returns
        -------
        dict of str to pathlib.Path
            The files written, by kind.
        """
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise InputError(f"--out {out} exists and is not a folder: give a folder path")
        paths = {
            "csv": write_frame(self.table, out / "claims.csv"),
            "parquet": write_frame(self.table, out / "claims.parquet"),
            "measured": atomic_write_json(out / "measured.json", jsonable(self.measured)),
        }
        if figure is not None:
            paths["matrix"] = write_figure(figure, out / "claims_matrix.png")
        paths["json"] = atomic_write_json(out / "claims.json", self.to_json())
        return paths


def claims_table(rows: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """Rows of :func:`soie.claims.evaluate_cases` as the claims table (:data:`COLUMNS`).

    Parameters
    ----------
    rows : sequence of mapping
        The rows.

    Returns
    -------
    pandas.DataFrame
        ``holds`` as Python True / False / None (not modelled).
    """
    df = pd.DataFrame(list(rows), columns=list(COLUMNS))
    df["holds"] = [None if h is None else bool(h) for h in df["holds"]]
    df["holds"] = df["holds"].astype(object)
    return df


def run_claims(
    *,
    reading_names: Sequence[str] | None = None,
    quick: bool = False,
    seed: int = 0,
    variants: Sequence[str] = VARIANTS,
    claims: Iterable[Claim] | None = None,
    progress: Callable[[str], None] | None = None,
) -> ClaimsResult:
    """Measure, then judge every claim per reading and variant.

    Parameters
    ----------
    reading_names : sequence of str, optional
        Model readings; all of :func:`readings` by default.
    quick : bool
        Smaller designs through the same code paths (see :func:`measure`).
    seed : int
        Root seed.
    variants : sequence of str
        Robot-robot variants (:data:`VARIANTS`).
    claims : iterable of Claim, optional
        Default: every claim of :data:`soie.paper.CLAIMS`.
    progress : callable, optional
        Called with a label before each step.

    Returns
    -------
    ClaimsResult
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    names = tuple(readings() if reading_names is None else reading_names)
    t0 = time.perf_counter()
    cases, seconds = measure(
        names, quick=quick, seed=int(seed), variants=variants, progress=progress
    )
    chosen = list(paper.CLAIMS.values()) if claims is None else claims
    rows = evaluate_cases(chosen, cases, unmodelled=UNMODELLED)
    seconds["total"] = time.perf_counter() - t0
    return ClaimsResult(
        table=claims_table(rows),
        summary=summarise(rows),
        measured={f"{r}/{v}" if v else r: m for (r, v), m in cases.items()},
        settings={
            "quick": bool(quick),
            "seed": int(seed),
            "readings": list(names),
            "variants": list(variants),
            "seconds": seconds,
        },
    )
