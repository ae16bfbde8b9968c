"""``soie claims``: run soie's experiments per model reading and variant, judge every claim.

The measurement step runs the library's experiments and turns each result into the flat
measured values its claims read, with their units, standard errors, resolutions, floors
and flags (:mod:`soie.report.claims_measures`), per **case** ``(reading, variant)``:

- ``robot_robot``: :func:`~soie.experiments.robot_robot.run_robot_robot` under the reading
  (motor noise :data:`soie.readings.DEFAULT_MOTOR_STD_NM`, the relaxed hand in handle 2);
- ``map``: its map's effect sizes (Fig. 2A; :func:`map_summary`);
- ``human_human``: the closed-form prediction at Table I's hyper-parameters under the
  reading (:func:`~soie.experiments.human_human.run_human_human`);
- ``human_human_dyad``: the time-domain pairs of sensing humans; it does not use the
  robot's reading, so it is measured once and its claims are judged once, under the
  reading :data:`soie.claims.INDEPENDENT` (``"any"``);
- ``human_robot``: :func:`~soie.experiments.human_robot.run_human_robot` with simulated
  participants, the robot's impedance chosen under the reading.

The default case of a reading (variant ``""``) has every part at the stated defaults. Each
**variant** (:data:`~soie.report.claims_choices.VARIANTS`) changes one modelling choice the
project states and re-runs only the parts it applies to
(:data:`~soie.report.claims_choices.VARIANT_PARTS`): ``no_hand`` (robot-robot without the
relaxed hand), ``motor_half`` / ``motor_double`` (the motor noise of the robot-robot plant
and of the map's model at half / double its default; 0 is the documented degenerate case,
not a plausible alternative), ``markov`` (the sensing humans read tau/k as a Gauss-Markov
disturbance, not white). Every result is computed once per run and shared where the part
does not depend on the reading or the variant (a memo keyed by part, reading, the choices
the part reads, seed and ``quick``: a :class:`~soie.report.store.ResultStore`, which
``soie reproduce`` shares with its other parts).

A reading that does not model an experiment
(:data:`~soie.report.claims_choices.UNMODELLED`: the human-human prediction is a one-agent
model, so it has no ``dyad`` reading) gives its claims a row ``not_modelled``. Every claim
of :data:`soie.paper.CLAIMS` is then judged by :func:`soie.claims.evaluate_cases`;
``quick`` runs smaller designs through the same code paths. :func:`part_verdicts` judges the
claims of one part on one summary, which is how ``soie reproduce`` takes its verdicts.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from soie import paper
from soie._errors import InputError
from soie._io import atomic_write_json, jsonable, write_figure, write_frame
from soie.claims import INDEPENDENT, Claim, Verdict, evaluate, evaluate_cases, summarise
from soie.parallel import check_executor
from soie.report.claims_choices import (
    INDEPENDENT_PARTS,
    PARTS,
    UNMODELLED,
    VARIANT_PARTS,
    VARIANTS,
)
from soie.report.claims_measures import dyad_part, flatten, map_summary
from soie.report.claims_steps import Measurer, Prefetch, plan, start
from soie.report.part_measures import part_measures
from soie.report.store import ResultStore

__all__ = [
    "COLUMNS",
    "INDEPENDENT_PARTS",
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
    "part_measures",
    "part_verdicts",
    "readings",
    "run_claims",
]

#: Columns of ``claims.csv`` / ``claims.parquet``, in order.
COLUMNS: tuple[str, ...] = (
    "claim",
    "reading",
    "verdict",
    "holds",
    "measured",
    "measured_text",
    "contrast",
    "contrast_se",
    "robust",
    "depends_on",
    "verdicts",
    "note",
    "paper",
    "paper_value",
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


def case_ids(
    claims: Iterable[Claim] | None = None,
    reading_names: Sequence[str] | None = None,
) -> list[tuple[str, str]]:
    """The (claim, reading) rows a run of :func:`run_claims` gives, in its order.

    Parameters
    ----------
    claims : iterable of Claim, optional
        Default: :data:`soie.paper.CLAIMS`.
    reading_names : sequence of str, optional
        Default: :func:`readings`.

    Returns
    -------
    list of (str, str)
        One per row: a claim of a part in
        :data:`~soie.report.claims_choices.INDEPENDENT_PARTS` once, under
        :data:`soie.claims.INDEPENDENT`; every other claim once per reading.
    """
    chosen = list(paper.CLAIMS.values()) if claims is None else list(claims)
    names = readings() if reading_names is None else tuple(reading_names)
    out = []
    for c in chosen:
        mine = (INDEPENDENT,) if c.experiment in INDEPENDENT_PARTS else names
        out += [(c.key, r) for r in mine]
    return out


def part_verdicts(
    part: str,
    summary: Mapping[str, Any],
    claims: Iterable[Claim] | None = None,
    *,
    measured: Mapping[str, Any] | None = None,
) -> list[tuple[Claim, Verdict]]:
    """The claims of one experiment judged on its summary (what the report shows).

    From a summary alone a value has no units or SE unless the summary carries one (the
    time-domain human-human effects do); such a claim is ``unresolved``. ``measured``
    (the values of :mod:`soie.report.claims_measures` for the same run) adds them.

    Parameters
    ----------
    part : str
        One of :data:`~soie.report.claims_choices.PARTS`.
    summary : mapping
        The experiment's summary (``summary.json``; :func:`map_summary` for ``"map"``).
    claims : iterable of Claim, optional
        Default: the claims of :data:`soie.paper.CLAIMS` whose experiment is ``part``.
    measured : mapping, optional
        Measured values (units, SEs, flags) that override the flattened summary's.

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
    values: dict[str, Any] = {**flatten(summary, part), **(measured or {})}
    return [(c, evaluate(c, values)) for c in chosen]


# ----------------------------------------------------------------------------- measuring


def measure(
    reading_names: Sequence[str],
    *,
    quick: bool = False,
    seed: int = 0,
    variants: Sequence[str] = tuple(VARIANTS),
    progress: Callable[[str], None] | None = None,
    store: ResultStore | None = None,
    workers: int = 1,
    prefetch: Prefetch | None = None,
) -> tuple[dict[tuple[str, str], dict[str, Any]], dict[str, float]]:
    """Run every experiment for every reading and variant, each result once.

    Parameters
    ----------
    reading_names : sequence of str
        Model readings (:func:`readings`).
    quick : bool
        Smaller designs through the same code paths: robot-robot biases 0, 3, 7 deg (27
        trials per run), a smaller human-human swarm, 4 simulated participants, 4 pairs.
    seed : int
        Root seed of every experiment.
    variants : sequence of str
        Robustness variants, a subset of :data:`~soie.report.claims_choices.VARIANTS` (none:
        the defaults only).
    progress : callable, optional
        Called with a short label before each computed step.
    store : ResultStore, optional
        The run's experiments (made with the same ``seed`` and ``quick``): an experiment
        already in it is reused, and each one computed here is put into it. A new store
        by default.
    workers : int
        Local processes for the steps not in ``store``, this one included
        (:class:`~soie.report.claims_steps.Prefetch`); 1 computes every step here. The
        values are the same bits for every ``workers``.
    prefetch : Prefetch, optional
        Steps already handed to other processes by the caller (``soie reproduce`` starts
        them before its other parts), collected here into ``store``; ``workers`` is then
        not used.

    Returns
    -------
    cases : dict
        ``{(reading, variant): measured}``; the default case of each reading has variant
        ``""``; the time-domain human-human values are under (:data:`~soie.claims.INDEPENDENT`,
        variant).
    seconds : dict
        Wall time of each step computed here or by ``prefetch`` (not of those reused from
        ``store``), s.
    """
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        raise InputError(f"variants must be some of {', '.join(VARIANTS)}, got {variants!r}")
    known = readings()
    unknown = [r for r in reading_names if r not in known]
    if unknown or not reading_names:
        raise InputError(
            f"unknown reading(s) {', '.join(unknown) or '(none)'}: choose from {', '.join(known)}"
        )
    if store is None:
        store = ResultStore(seed, quick)
    elif (store.seed, store.quick) != (int(seed), bool(quick)):
        raise InputError(
            f"the store holds the experiments of seed {store.seed}, quick {store.quick}, "
            f"not of seed {seed}, quick {quick}"
        )
    check_executor(workers, None)
    say = progress or (lambda _label: None)
    run = Measurer(store, say)
    cases_plan = plan(reading_names, variants, INDEPENDENT)
    if prefetch is None:
        prefetch = start(store, reading_names, variants, workers)
    elif prefetch.store is not store:
        prefetch.close()
        raise InputError("the prefetch fills another store than the one measured")
    if prefetch.workers:
        others = f"{prefetch.workers} other process" + ("es" if prefetch.workers > 1 else "")
        say(f"{len(prefetch.steps)} steps shared with {others}")
    prefetch.collect(run)
    cases: dict[tuple[str, str], dict[str, Any]] = {}
    for case, steps in cases_plan:
        cases[case] = {k: v for s in steps for k, v in run.values(s).items()}
    return cases, run.seconds


# ------------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class ClaimsResult:
    """Every claim judged per reading, with its verdict under every variant.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per (claim, reading), the columns of :data:`COLUMNS` (``depends_on`` and
        ``verdicts`` as text).
    summary : dict
        :func:`soie.claims.summarise` of the rows: each claim once per reading.
    measured : dict
        The measured values of each case, ``{"reading/variant": {key: value}}``.
    settings : dict
        ``quick``, ``seed``, ``readings``, ``variants`` and the wall time of each step (s).
    rows : list of dict
        The rows of :func:`soie.claims.evaluate_cases` (``depends_on`` a list,
        ``verdicts`` a dict).
    """

    table: pd.DataFrame
    summary: dict[str, Any]
    measured: dict[str, dict[str, Any]]
    settings: dict[str, Any]
    rows: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """The JSON of ``soie claims --json``: keys ``claims`` (the rows), ``summary``,
        ``settings``."""
        rows = self.rows or self.table.to_dict(orient="records")
        return jsonable({"claims": rows, "summary": self.summary, "settings": self.settings})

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


def _text(x: Any) -> str:
    if isinstance(x, Mapping):
        return "; ".join(f"{k}: {v}" for k, v in x.items() if k)
    if isinstance(x, list | tuple):
        return ", ".join(str(v) for v in x)
    return "" if x is None else str(x)


def claims_table(rows: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """Rows of :func:`soie.claims.evaluate_cases` as the claims table (:data:`COLUMNS`).

    Parameters
    ----------
    rows : sequence of mapping
        The rows.

    Returns
    -------
    pandas.DataFrame
        ``holds`` as Python True / False / None; ``depends_on`` as ``"a, b"``,
        ``verdicts`` as ``"variant: verdict; ..."`` (the variants only), ``robust`` bool.
    """
    df = pd.DataFrame(list(rows), columns=list(COLUMNS))
    df["holds"] = [None if h is None else bool(h) for h in df["holds"]]
    df["holds"] = df["holds"].astype(object)
    df["depends_on"] = [_text(x) for x in df["depends_on"]]
    df["verdicts"] = [_text(x) for x in df["verdicts"]]
    df["robust"] = [bool(x) for x in df["robust"]]
    return df


def run_claims(
    *,
    reading_names: Sequence[str] | None = None,
    quick: bool = False,
    seed: int = 0,
    variants: Sequence[str] = tuple(VARIANTS),
    claims: Iterable[Claim] | None = None,
    progress: Callable[[str], None] | None = None,
    store: ResultStore | None = None,
    workers: int = 1,
    prefetch: Prefetch | None = None,
) -> ClaimsResult:
    """Measure, then judge every claim per reading, under the defaults and every variant.

    Parameters
    ----------
    reading_names : sequence of str, optional
        Model readings; all of :func:`readings` by default.
    quick : bool
        Smaller designs through the same code paths (see :func:`measure`).
    seed : int
        Root seed.
    variants : sequence of str
        Robustness variants (:data:`~soie.report.claims_choices.VARIANTS`; all by default,
        none for the defaults only).
    claims : iterable of Claim, optional
        Default: every claim of :data:`soie.paper.CLAIMS`.
    progress : callable, optional
        Called with a label before each computed step.
    store : ResultStore, optional
        The run's experiments, shared with the caller (``soie reproduce`` passes the one
        its parts filled): see :func:`measure`.
    workers : int
        Local processes for the steps, this one included (see :func:`measure`; the same
        bits for every ``workers``).
    prefetch : Prefetch, optional
        Steps the caller already handed to other processes (see :func:`measure`).

    Returns
    -------
    ClaimsResult
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    names = tuple(readings() if reading_names is None else reading_names)
    t0 = time.perf_counter()
    cases, seconds = measure(
        names,
        quick=quick,
        seed=int(seed),
        variants=tuple(variants),
        progress=progress,
        store=store,
        workers=workers,
        prefetch=prefetch,
    )
    chosen = list(paper.CLAIMS.values()) if claims is None else claims
    rows = evaluate_cases(chosen, cases, unmodelled=UNMODELLED, independent=INDEPENDENT_PARTS)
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
        rows=rows,
    )
