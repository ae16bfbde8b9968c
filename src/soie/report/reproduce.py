"""``soie reproduce``: the SOIE map and the paper's three experiments, one report.

Each part runs through the library's public functions, writes its own folder, and
contributes a :class:`~soie.report.html.ReportSection` with the paper's values
(:mod:`soie.paper`) beside soie's. The page ``report.html``, a machine-readable
``summary.json`` and a Markdown ``results.md`` (included by the documentation) are written
at the end, atomically.
"""

from __future__ import annotations

import importlib.metadata
import math
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from soie import paper
from soie._errors import InputError
from soie._io import atomic_write_json, atomic_write_text
from soie.report.html import Comparison, ReportSection, render_report
from soie.report.store import ResultStore

if TYPE_CHECKING:
    from soie.report.claims_steps import Prefetch, Step

__all__ = ["PAPER", "ReproduceResult", "reproduce"]

#: The paper's reported values that the report compares with (from :mod:`soie.paper`), as
#: ``summary.json`` carries them under ``"paper"``.
PAPER: dict[str, Any] = {
    "soie_stiffness_Nm_per_rad": paper.values("human_robot.soie_stiffness_Nm_per_rad"),
    "robot_robot": {
        name: paper.values(f"robot_robot.{name}")
        for name in ("pearson_r", "snr_db", "delay_s", "error_diff_vs_noise_diff_r")
    },
    "human_robot": {
        name: paper.values(f"human_robot.{name}")
        for name in ("robot_error_reduction_deg", "human_cost_p")
    },
}


def _fmt(x: Any, digits: int = 3) -> str:
    if isinstance(x, bool) or x is None:
        return str(x)
    if isinstance(x, int | float | np.floating):
        f = float(x)
        if not math.isfinite(f):
            return str(f)
        return f"{f:.{digits}g}" if abs(f) < 1e-3 or abs(f) >= 1e4 else f"{f:.{digits}f}"
    return str(x)


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("soie", "numpy", "scipy", "pandas", "pyarrow", "matplotlib", "statsmodels"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


@dataclass(frozen=True)
class _Run:
    seed: int
    quick: bool
    reading: str
    #: The experiments of the run (the same store for every part unless ``no_cache``).
    store: ResultStore
    #: The claims' steps handed to other processes at the start (None: all computed here).
    prefetch: Prefetch | None = None


@dataclass(frozen=True, eq=False)
class _Part:
    section: ReportSection
    summary: dict[str, Any]
    #: The claims table's records (the claims part only): the report's first screen counts them.
    rows: list[dict[Any, Any]] | None = None


# ---------------------------------------------------------------------------- the parts


def _verdicts(
    part: str, summary: dict[str, Any], reading: str, result: Any = None, quick: bool = False
) -> list[Comparison]:
    """The claims of a part, judged on its summary and its run's units and SEs
    (:func:`soie.report.claims.part_verdicts`, :func:`~soie.report.part_measures.part_measures`);
    marked not modelled where the reading does not model the part."""
    from soie.claims import verdict_word
    from soie.report.claims import UNMODELLED, part_measures, part_verdicts

    if (reading, part) in UNMODELLED:
        return [
            Comparison(c.title, c.paper, "", verdict_word(None))
            for c in paper.CLAIMS.values()
            if c.experiment == part
        ]
    return [
        Comparison(c.title, c.paper, v.text, verdict_word(v.verdict))
        for c, v in part_verdicts(
            part,
            summary,
            measured=part_measures(part, reading, summary, result, quick=quick),
        )
    ]


def _part_map(out: Path, run: _Run) -> _Part:
    reading = run.reading
    from soie.params import paper_defaults
    from soie.report.claims import map_summary

    m, summary = map_summary(reading)
    m.save(out)
    section = ReportSection(
        title="SOIE optimal impedance (Fig. 2A, Methods)",
        comparisons=_verdicts("map", summary, reading, quick=run.quick),
        figures=[out / "impedance_map.png"],
        params={
            "method": "exact",
            "grid": "101 points + 2 zoom levels",
            **_flat(m.params or paper_defaults()),
        },
        text=(
            "lambda* by exact moments of the zero-order-hold model (SPEC §2), under the reading "
            f"{reading!r}. The map is the robot-robot experiment's: Table I with the motor "
            "noise sigma_zeta of soie.readings.DEFAULT_MOTOR_STD_NM. "
            "The verdicts are those of the claims in soie.paper, judged by soie.claims."
        ),
    )
    return _Part(section, summary)


def _flat(params: Any) -> dict[str, Any]:
    from dataclasses import asdict

    out: dict[str, Any] = {}
    for part, values in asdict(params).items():
        for k, v in values.items():
            out[f"{part}.{k}"] = v
    return out


def _part_robot_robot(out: Path, run: _Run) -> _Part:
    seed, quick, reading = run.seed, run.quick, run.reading
    from soie.figures.fig2_robot_robot import figures

    r = run.store.robot_robot(reading)
    paths = r.save(out, figures=figures(r))
    s = r.summary
    rows = _verdicts("robot_robot", s, reading, r, quick)
    figs = _figures(paths)
    section = ReportSection(
        title="Robot-robot experiment (Fig. 2)",
        comparisons=rows,
        figures=figs,
        params={"trials": s.get("trials"), "seed": seed, "quick": quick},
        text=(
            "Two simulated Hi5 handles at 1 kHz joined by a 17.2 Nm/rad virtual spring. "
            "Measures are defined in docs/measures.md. The decoded target eta~ + tau/L "
            "contains the sensed target itself (SPEC §4). Every verdict is a claim of "
            "soie.paper judged on this run's summary; `soie claims` judges them under every "
            "model reading, with and without the relaxed hand."
        ),
    )
    return _Part(section, s)


def _figures(paths: dict[str, Path]) -> list[Path]:
    return [p for _, p in sorted(paths.items()) if str(p).endswith(".png")]


def _part_human_human(out: Path, run: _Run) -> _Part:
    seed, quick, reading = run.seed, run.quick, run.reading
    from soie.figures.fig3_human_human import result_figure
    from soie.report.claims import UNMODELLED

    modelled = (reading, "human_human") not in UNMODELLED
    r = run.store.human_human_with_dyad(reading if modelled else "paper")
    paths = r.save(out, figure=result_figure(r))
    s = r.summary
    pat = s["pattern"]
    fit = s["fit"]
    hyper = s["hyper"]
    from soie.report.claims import dyad_part

    rows = [
        *_verdicts("human_human", s, reading, quick=quick),
        *(_verdicts("human_human_dyad", dyad_part(s), reading) if "dyad" in s else []),
        Comparison("predicted cocontraction ordering", "(Fig. 3B)", pat["ordering"]),
        Comparison(
            "swarm fit alone of (sharp noise, noisy noise, effort weight) to the synthetic data",
            "fitted to Börner et al. (not public)",
            f"{fit['swarm']['sharp_bias_deg']:.3f} deg, {fit['swarm']['noisy_bias_deg']:.3f} deg, "
            f"{fit['swarm']['effort_weight']:.3f}",
            f"true {hyper['sharp_bias_deg']}, {hyper['noisy_bias_deg']}, "
            f"{hyper['effort_weight']} (SYNTHETIC data)",
        ),
        Comparison(
            "swarm fit + least-squares polish of the same",
            "the paper fits by swarm only",
            f"{fit['sharp_bias_deg']:.3f} deg, {fit['noisy_bias_deg']:.3f} deg, "
            f"{fit['effort_weight']:.3f}",
            "polish improved the swarm"
            if fit["polished"]["improved"]
            else "polish did not improve; swarm kept",
        ),
    ]
    section = ReportSection(
        title="Human-human prediction (Fig. 3, on SYNTHETIC data)",
        comparisons=rows,
        figures=_figures(paths),
        params={"seed": seed, "quick": quick, "data": s.get("data")},
        text=(
            "The human-human data of the paper are not public. The fit runs on a synthetic "
            "data set made by the model with known hyper-parameters (labelled synthetic); "
            "`soie fit-human --data FILE.csv` fits your own."
        ),
    )
    return _Part(section, s)


def _part_human_robot(out: Path, run: _Run) -> _Part:
    seed, quick, reading = run.seed, run.quick, run.reading
    from soie.figures.fig4_human_robot import figures

    r = run.store.human_robot(reading)
    paths = r.save(out, figures=figures(r))
    s = r.summary
    rows = _verdicts("human_robot", s, reading, r, quick)
    section = ReportSection(
        title="Human-robot experiment (Fig. 4, S1, simulated participants)",
        comparisons=rows,
        figures=_figures(paths),
        params={
            "participants": s.get("participants"),
            "trials": s.get("trials"),
            "seed": seed,
            "quick": quick,
            "HIC stiffness (Nm/rad)": s.get("hic_stiffness_Nm_per_rad"),
        },
        text=(
            "Simulated participants run the paper's protocol (calibration, 10 solo trials, "
            "8 blocks of 10 interaction trials, SOIE and HIC by halves). The cohort is more "
            "homogeneous than real people, so its p values are smaller than the paper's."
        ),
    )
    return _Part(section, s)


def _part_beyond(out: Path, run: _Run) -> _Part:
    quick = run.quick
    from soie._io import write_figure
    from soie.beyond import Dyad, fixed_point, optimal_schedule
    from soie.figures.beyond import schedule_figure
    from soie.model import DEG_PER_RAD
    from soie.params import HUMAN_ROBOT_CONDITIONS, paper_defaults

    paper_k = PAPER["soie_stiffness_Nm_per_rad"]
    rows = []
    summary: dict[str, Any] = {"two_agent_stiffness_Nm_per_rad": {}, "schedule": {}}
    for c in ("NS", "NN"):
        nu, mu = HUMAN_ROBOT_CONDITIONS[c]
        params = paper_defaults().with_(own_bias_deg=nu, partner_bias_deg=mu)
        fp = fixed_point(Dyad.from_params(params, partner_motor_std_Nm=0.2))
        k2 = fp.lambda_self * DEG_PER_RAD
        k1 = fp.lambda_one_agent * DEG_PER_RAD
        summary["two_agent_stiffness_Nm_per_rad"][c] = k2
        rows.append(
            Comparison(
                f"robot stiffness {c}, two-agent fixed point (Nm/rad)",
                _fmt(paper_k[c], 2),
                f"{_fmt(k2, 2)} (one-agent {_fmt(k1, 2)}; {fp.status}, {fp.iterations} rounds)",
                f"{k2 - paper_k[c]:+.2f} Nm/rad from the paper's "
                f"(one-agent {k1 - paper_k[c]:+.2f})",
            )
        )
    params = paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56)
    sched = optimal_schedule(params, n_knots=20 if quick else 30, initial_error_deg=5.0)
    saving = 1.0 - sched.cost_time_varying / sched.cost_constant
    summary["schedule"] = {"NS_initial_error_5deg": sched.to_dict()}
    rows.append(
        Comparison(
            "time-varying lambda(t), NS with a 5 deg initial error: cost",
            "(the paper proposes it; not computed)",
            f"{sched.cost_time_varying:.1f} vs constant {sched.cost_constant:.1f} ("
            + (
                "the optimiser improved on the constant"
                if sched.improved
                else "the optimiser did not improve: the constant is returned"
            )
            + ")",
            f"time-varying / constant cost = {1.0 - saving:.2f}",
        )
    )
    fig = write_figure(schedule_figure(sched), out / "schedule_NS.png")
    section = ReportSection(
        title="Beyond the paper: two agents, impedance in time",
        comparisons=rows,
        figures=[fig],
        params={"partner motor noise (Nm)": 0.2, "knots": 20 if quick else 30},
        text=(
            "Both agents modelled: the partner's haptic noise is its closed-loop error, and "
            "the robot's lambda is its best response to it (the table gives it beside the "
            "one-agent optimum). lambda(t) on a knot grid, optimised over the exact "
            "moments with an adjoint gradient, starting from the constant optimum. The "
            "returned schedule is never costlier than the constant one because the constant "
            "optimum is returned when the optimiser does worse; whether the optimiser "
            "improved is `improved` in the summary (with `cost_optimised`)."
        ),
    )
    return _Part(section, summary)


def _claims_variants(quick: bool) -> tuple[str, ...]:
    from soie.report.claims import VARIANTS

    # --quick judges the defaults only: the robustness variants double the run.
    return () if quick else tuple(VARIANTS)


def _parts_steps(names: tuple[str, ...], reading: str) -> set[Step]:
    """The claims' steps whose experiments the parts of ``names`` run before the claims
    part under ``reading``, into the shared store: the claims part reads them from there."""
    from soie.report.claims_choices import UNMODELLED

    before = names[: names.index("claims")] if "claims" in names else names
    out: set[Step] = set()
    if "robot_robot" in before:
        out.add(("robot_robot", reading, True, 1.0))
    if "human_human" in before:
        # A reading that does not model the closed form shows the paper reading's.
        hh = reading if (reading, "human_human") not in UNMODELLED else "paper"
        out |= {("human_human", hh), ("dyad", "white")}
    if "human_robot" in before:
        out.add(("human_robot", reading, "white"))
    return out


def _part_claims(out: Path, run: _Run) -> _Part:
    from soie.claims import verdict_word
    from soie.figures.claims import matrix_figure
    from soie.report.claims import run_claims

    r = run_claims(
        quick=run.quick,
        seed=run.seed,
        variants=_claims_variants(run.quick),
        store=run.store,
        prefetch=run.prefetch,
    )
    paths = r.save(out, figure=matrix_figure(r.table))
    rows = [
        Comparison(
            f"{x['title']} [{x['reading']}]",
            str(x["paper"]),
            str(x["measured_text"]),
            verdict_word(str(x["verdict"]))
            + ("" if x["robust"] else f" (not robust: {x['depends_on']})"),
        )
        for x in r.table.to_dict(orient="records")
    ]
    section = ReportSection(
        title="Every claim of the paper under every reading (soie claims)",
        comparisons=rows,
        figures=[paths["matrix"]],
        params={"readings": ", ".join(r.settings["readings"]), "seed": run.seed},
        text=(
            "Each claim of soie.paper.CLAIMS judged by soie.claims on the experiments run under "
            "each model reading (docs/readings.md) and each robustness variant, by the rules "
            "of docs/claims.md (with --quick the defaults only: no variant is run, so no "
            "verdict is shown to depend on one). The tables are claims.csv and "
            "claims.parquet beside this report."
        ),
    )
    return _Part(
        section,
        {"summary": r.summary, "settings": r.settings},
        rows=r.table.to_dict(orient="records"),
    )


# ---------------------------------------------------------------------------- the driver


@dataclass(frozen=True, eq=False)
class ReproduceResult:
    """What :func:`reproduce` wrote.

    Attributes
    ----------
    report : Path
        ``report.html``.
    summary : dict
        Every part's summary, its time, the seed and the versions.
    """

    report: Path
    summary: dict[str, Any]


PARTS: dict[str, tuple[str, Callable[[Path, _Run], _Part]]] = {
    "map": ("SOIE impedance map", _part_map),
    "robot_robot": ("robot-robot experiment", _part_robot_robot),
    "human_human": ("human-human prediction", _part_human_human),
    "human_robot": ("human-robot experiment", _part_human_robot),
    "beyond": ("beyond the paper", _part_beyond),
    "claims": ("every claim, every reading", _part_claims),
}


def reproduce(
    out_dir: str | Path,
    *,
    quick: bool = False,
    seed: int = 0,
    parts: tuple[str, ...] | None = None,
    progress: bool = True,
    reading: str = "paper",
    no_cache: bool = False,
    workers: int = 1,
) -> ReproduceResult:
    """Run the SOIE map and the experiments and write ``report.html`` to ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Folder for the report and one sub-folder per part.
    quick : bool
        Fewer trials and participants through the same code paths.
    seed : int
        Seed of every random stream.
    parts : tuple of str, optional
        A subset of the part names ``"map"``, ``"robot_robot"``, ``"human_human"``,
        ``"human_robot"``, ``"beyond"`` and ``"claims"`` (the keys of ``PARTS``; all by
        default).
    progress : bool
        Show rich progress bars on stderr.
    reading : str
        The model reading of the map and experiment parts (:mod:`soie.readings`); the
        ``claims`` part judges every claim under every reading regardless.
    no_cache : bool
        Compute every experiment afresh in each part. By default the parts share one
        :class:`~soie.report.store.ResultStore` (in memory, for this call): the claims part
        reuses the experiments the other parts ran under the same reading, seed and
        ``quick`` (the same results: every experiment is seeded by ``seed``).
    workers : int
        Local processes, this one included, for the claims part's experiments
        (:class:`~soie.report.claims_steps.Prefetch`): with more than 1, those the other
        parts do not run are handed to ``workers - 1`` other processes at the start, and
        this one joins them when its claims part begins. The results are the same bits for
        every ``workers``.

    Returns
    -------
    ReproduceResult
        The path of ``report.html`` and the summary also written to ``summary.json``.
    """
    if int(seed) != seed or seed < 0:
        raise InputError(f"--seed must be a non-negative integer, got {seed!r}")
    from soie.parallel import check_executor
    from soie.readings import check_reading

    check_executor(workers, None)

    check_reading(reading)
    names = tuple(PARTS) if parts is None else parts
    unknown = [n for n in names if n not in PARTS]
    if unknown:
        raise InputError(f"unknown part(s) {', '.join(unknown)}: choose from {', '.join(PARTS)}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder: give a folder path")
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    results: dict[str, _Part] = {}
    timings: dict[str, float] = {}
    shared = ResultStore(int(seed), bool(quick))
    claims_store = ResultStore(int(seed), bool(quick)) if no_cache else shared
    prefetch = None
    if "claims" in names and workers > 1:
        from soie.report.claims import readings
        from soie.report.claims_steps import start

        skip = set() if no_cache else _parts_steps(names, reading)
        variants = _claims_variants(bool(quick))
        prefetch = start(claims_store, readings(), variants, int(workers), skip=skip)
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    try:
        console = Console(stderr=True, quiet=not progress)
        with Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.completed}/{task.total}"),
            TimeElapsedColumn(),
            console=console,
            transient=False,
        ) as bar:
            overall = bar.add_task("soie reproduce", total=len(names))
            for name in names:
                label, fn = PARTS[name]
                task = bar.add_task(f"  {label}", total=1)
                t0 = time.perf_counter()
                if name == "claims":
                    store = claims_store
                else:
                    store = ResultStore(int(seed), bool(quick)) if no_cache else shared
                part = fn(out / name, _Run(int(seed), bool(quick), reading, store, prefetch))
                timings[name] = time.perf_counter() - t0
                results[name] = _Part(
                    ReportSection(
                        **{
                            **part.section.__dict__,
                            "seconds": timings[name],
                            "anchor": f"part-{name}",
                        }
                    ),
                    part.summary,
                    part.rows,
                )
                bar.update(task, completed=1)
                bar.update(overall, advance=1)
    finally:
        if prefetch is not None:
            prefetch.close()
    total = time.perf_counter() - t_start
    versions = _versions()
    meta = {
        "mode": "quick" if quick else "full",
        "seed": seed,
        "reading": reading,
        "total time (s)": f"{total:.1f}",
        **{f"time of {n} (s)": f"{t:.2f}" for n, t in timings.items()},
        **{f"version of {k}": v for k, v in versions.items()},
    }
    sections = [results[n].section for n in names]
    from soie.report.summary import summary_of

    claims_rows = results["claims"].rows if "claims" in results else None
    page = render_report(
        sections,
        title="soie: the SOIE paper and soie",
        meta=meta,
        summary=summary_of({n: results[n].section for n in names}, claims_rows),
    )
    report = atomic_write_text(out / "report.html", page)
    summary = {
        "seed": seed,
        "quick": quick,
        "reading": reading,
        "seconds": {**timings, "total": total},
        "versions": versions,
        "paper": PAPER,
        **{n: results[n].summary for n in names},
    }
    atomic_write_json(out / "summary.json", summary)
    atomic_write_text(out / "results.md", results_markdown(sections, meta))
    return ReproduceResult(report=report, summary=summary)


def results_markdown(sections: list[ReportSection], meta: dict[str, Any]) -> str:
    """The side-by-side tables as Markdown (the documentation's results page).

    Parameters
    ----------
    sections : list of ReportSection
        The parts of the report, in order: one table of comparisons each.
    meta : dict
        Run information, listed at the top.

    Returns
    -------
    str
        The Markdown text, ending in a newline.
    """
    lines = ["# Paper and soie, side by side", "", "Generated by `soie reproduce`.", ""]
    lines += [f"- {k}: {v}" for k, v in meta.items()]
    for s in sections:
        lines += [
            "",
            f"## {s.title}",
            "",
            "| quantity | paper | soie | note |",
            "|---|---|---|---|",
        ]
        for c in s.comparisons:
            cells = [c.quantity, c.paper, c.soie, c.note]
            lines.append("| " + " | ".join(x.replace("|", "\\|") for x in cells) + " |")
    return "\n".join(lines) + "\n"
