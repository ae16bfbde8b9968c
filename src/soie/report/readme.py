"""The README's "Paper and soie, side by side" section, generated from a claims table.

The section lies between :data:`BEGIN` and :data:`END` in ``README.md``;
:func:`update_readme` rewrites what is between them from a claims table (the committed
``docs/claims.csv``, or a fresh run of ``soie claims``) and leaves the rest of the file
alone. Every mark and count comes from the table's ``verdict`` and ``robust`` columns
(:func:`soie.claims.summarise`); no text here judges a result. Where a ``soie validate``
summary is given (its JSON, keys ``models`` ->
``median_cost_rel_gap`` ...), the section also prints how well each reading's model
predicts the plant, beside how many claims it keeps.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from soie._errors import InputError
from soie._io import atomic_write_text
from soie.claims import INDEPENDENT, VERDICTS, summarise, verdict_mark, verdict_word

__all__ = [
    "BEGIN",
    "BENCH_BEGIN",
    "BENCH_END",
    "END",
    "KEY_CLAIMS",
    "bench_section",
    "read_claims",
    "readme_section",
    "readme_summary",
    "section_of",
    "update_bench",
    "update_readme",
]

#: The line before the generated section.
BEGIN = "<!-- claims:begin (generated from a claims table by `soie claims --readme`) -->"
#: The line after it.
END = "<!-- claims:end -->"

#: The lines around the README's benchmark figures (:func:`update_bench`).
BENCH_BEGIN = "<!-- bench:begin (generated from docs/bench.json by soie.report.readme) -->"
#: The line after them.
BENCH_END = "<!-- bench:end -->"
#: The headline figures, ``(suite, key, label, unit scale, unit)``.
_BENCH = (
    (
        "core",
        "optimize_exact_s",
        "lambda* for one condition (exact, 101-point grid + zoom)",
        1e3,
        "ms",
    ),
    ("core", "optimize_over_floor", "... over one batched 101-point cost by doubling", 1.0, "x"),
    ("core", "map8x8_exact_s", "the paper's 8 x 8 map", 1e3, "ms"),
    ("core", "map8x8_sampled_s", "the 8 x 8 map of the sampled reading (1 ms)", 1.0, "s"),
    ("sim", "robot_robot_192_s", "the robot-robot experiment, 192 trials at 1 kHz", 1.0, "s"),
    ("sim", "human_robot_12_s", "the human-robot experiment, 12 sensing participants", 1.0, "s"),
    ("sim", "human_human_dyad_s", "human-human in the time domain, 22 pairs", 1.0, "s"),
    ("sim", "controller_update_us", "one controller update", 1.0, "us"),
    (
        "sim",
        "reproduce_full_s",
        "`soie reproduce`, the whole main job (default `--workers`: the machine's cores)",
        1.0,
        "s",
    ),
    ("sim", "reproduce_quick_s", "`soie reproduce --quick`", 1.0, "s"),
    ("sim", "reproduce_quick_1proc_s", "`soie reproduce --quick --workers 1`", 1.0, "s"),
)
#: The five claims the README shows beside the counts: the paper's main results, one or two
#: per experiment (Fig. 2A's two effects, Fig. 2's error, Fig. 4A's ordering, Fig. 4's human
#: cost). Chosen by what the paper's abstract states, not by their verdicts.
KEY_CLAIMS = (
    "map.stiffness_falls_with_own_noise",
    "map.stiffness_rises_with_partner_noise",
    "robot_robot.error_lowest",
    "human_robot.stiffness_order",
    "human_robot.cost_lower.NS",
)

_PARTS = (
    ("map", "The robot-robot SOIE map (Fig. 2A)"),
    ("robot_robot", "Robot-robot experiment (Fig. 2)"),
    ("human_human", "Human-human prediction (Fig. 3; the model at Table I's hyper-parameters)"),
    (
        "human_human_dyad",
        "Human-human in the time domain (Fig. 3; simulated pairs of sensing humans)",
    ),
    ("human_robot", "Human-robot experiment (Fig. 4; simulated participants)"),
)
#: The ``soie validate`` figures printed per reading, with their labels.
_VALIDATE = (
    ("worst_mean_error_gap_deg", "worst mean-error gap (deg)"),
    ("median_cost_rel_gap", "median cost gap (relative)"),
    ("worst_cost_rel_gap", "worst cost gap (relative)"),
    ("median_variance_ratio", "median variance ratio (model / plant)"),
    ("median_regret_rel", "median regret (relative)"),
    ("worst_regret_rel", "worst regret (relative)"),
)


def read_claims(path: str | Path) -> pd.DataFrame:
    """A claims table from ``claims.csv`` (or ``.parquet``), with its types restored.

    Parameters
    ----------
    path : str or pathlib.Path
        The file ``soie claims`` wrote (or the committed ``docs/claims.csv``).

    Returns
    -------
    pandas.DataFrame
        ``variant`` as text ("" where there is none), ``holds`` as True / False / None
        (not modelled).

    Raises
    ------
    InputError
        If the file is missing or lacks the claims columns.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"no claims table at {p}: run `soie claims --out DIR` first")
    df = pd.read_parquet(p) if p.suffix == ".parquet" else pd.read_csv(p, keep_default_na=False)
    need = {"claim", "reading", "measured", "measured_text", "paper"}
    missing = sorted(need - set(df.columns))
    if missing or not ({"verdict", "holds"} & set(df.columns)):
        missing = missing or ["verdict"]
        raise InputError(f"{p} is not a claims table: it lacks {', '.join(missing)}")
    if "holds" not in df:
        df["holds"] = None
    df["holds"] = [_holds(v) for v in df["holds"]]
    df["holds"] = df["holds"].astype(object)
    if "verdict" not in df or not df["verdict"].astype(str).str.len().all():
        df["verdict"] = [
            "not_modelled" if h is None else "held" if h else "failed" for h in df["holds"]
        ]
    bad = sorted(set(df["verdict"]) - set(VERDICTS))
    if bad:
        raise InputError(f"{p}: unknown verdicts {', '.join(map(str, bad))}")
    for col in ("depends_on", "verdicts", "note"):
        df[col] = df[col].fillna("").astype(str) if col in df else ""
    df["robust"] = [_holds(v) is not False for v in df["robust"]] if "robust" in df else True
    for col in ("measured", "contrast", "contrast_se"):
        df[col] = pd.to_numeric(df[col], errors="coerce") if col in df else math.nan
    return df


def _holds(v: Any) -> bool | None:
    text = str(v).strip().lower()
    if v is None or text in ("", "nan", "none", "<na>"):
        return None
    return text in ("true", "1")


def _pm(row: Mapping[Any, Any]) -> str:
    """``contrast ± SE`` (the SE left out where there is none)."""
    c, se = float(row.get("contrast", math.nan)), float(row.get("contrast_se", math.nan))
    if not math.isfinite(c):
        return ""
    return f"{c:.3g} ± {se:.2g}" if math.isfinite(se) else f"{c:.3g}"


def _cell(row: Mapping[Any, Any]) -> str:
    text = str(row["measured_text"]).replace("|", "\\|")
    word = str(row["verdict"])
    if word == "not_modelled":
        return f"{verdict_mark(word)} not modelled"
    out = f"{verdict_mark(word)} {text}"
    pm = _pm(row)
    if pm and word != "by_design" and row.get("kind") != "p-bound":
        out += f" ({pm})"
    if not bool(row.get("robust", True)) and row.get("depends_on"):
        out += f" [not robust: {row['depends_on']}]"
    return out


def _esc(text: Any) -> str:
    return str(text).replace("|", "\\|")


def _name(reading: str) -> str:
    return "reading-independent" if reading == INDEPENDENT else f"`{reading}`"


def _counts(df: pd.DataFrame) -> list[str]:
    summary = summarise(df.to_dict(orient="records"))
    head = [
        "reading",
        "claims",
        "held (robust)",
        "failed",
        "unresolved",
        "by design",
        "not testable",
        "not modelled",
        "held, not robust",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r, c in summary.items():
        keys = ("claims", "held", "failed", "unresolved", "by_design", "not_testable")
        cells = [_name(r), *(str(c[k]) for k in keys)]
        cells += [str(c["not_modelled"]), str(c["held_not_robust"])]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _one_line(df: pd.DataFrame) -> list[str]:
    """One line per reading: robust held / failed / unresolved / by design / not testable."""
    summary = summarise(df.to_dict(orient="records"))
    return [
        f"- {_name(r)}: {c['held']} / {c['failed']} / {c['unresolved']} / {c['by_design']} / "
        f"{c['not_testable']}"
        for r, c in summary.items()
    ]


def _legend() -> str:
    return "Marks: " + ", ".join(f"{verdict_mark(v)} {verdict_word(v)}" for v in VERDICTS) + "."


def _part_table(df: pd.DataFrame) -> list[str]:
    cols = list(dict.fromkeys(df["reading"]))
    head = ["claim", "paper"] + [_name(r) for r in cols]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    by = {(str(x["claim"]), str(x["reading"])): x for x in df.to_dict(orient="records")}
    for claim in dict.fromkeys(df["claim"]):
        first = df[df["claim"] == claim].iloc[0]
        cells = [_esc(first["title"]), _esc(first["paper"])]
        for r in cols:
            row = by.get((claim, r))
            cells.append(_cell(row) if row is not None else "")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _validate_lines(validate: Mapping[str, Any] | None, readings: list[str]) -> list[str]:
    if not validate:
        return [
            "<!-- validate: the plant-prediction figures of `soie validate` go here: "
            "`soie claims --from docs/claims.csv --readme README.md "
            "--validate docs/claims_validate.json` -->"
        ]
    models = validate.get("models", {})
    check = validate.get("consistency_check") or {}
    # The consistency check (dyad_1khz, the sampled reading's model written independently)
    # is not a row of the model table; a summary without the key lists every model.
    rows = {m: v for m, v in models.items() if m != check.get("model")}
    names = [r for r in readings if r in rows] + [m for m in rows if m not in readings]
    head = ["model", *[label for _, label in _VALIDATE]]
    note = (
        f" `{check['model']}` is not a row: it is the `sampled` reading's model written "
        "independently, the consistency check of the simulation (the plant within 3 SE of "
        "it in {mean} / {variance} / {cost} of {rows} rows in mean, variance and cost).".format(
            rows=check.get("rows", "?"), **check.get("plant_within_3_se", {})
        )
        if check.get("plant_within_3_se")
        else " `dyad_1khz` is the two-agent model sampled as the plant is, not a reading."
    )
    lines = [
        "How well each model predicts the simulated 1 kHz robot-robot plant (`soie validate`, "
        f"{validate.get('conditions', '?')} conditions, {validate.get('paths', '?')} paths "
        "each; `docs/validate.md`): the gaps between a model's prediction and the plant's "
        "measurement, and the regret of its lambda in the plant." + note,
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for name in names:
        vals = rows[name] or {}
        cells = [f"`{name}`"]
        for key, _ in _VALIDATE:
            # the mean-error gap over the rows where some robot feeds back, where reported
            v = vals.get(f"{key}_with_feedback", vals.get(key))
            cells.append("" if v is None or not math.isfinite(float(v)) else f"{float(v):.3g}")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _both(table: pd.DataFrame, validate: Mapping[str, Any] | None) -> list[str]:
    """For each pair of readings where one holds fewer robust claims but its model is nearer
    the plant (median cost gap), one sentence with both sets of numbers."""
    if not validate:
        return []
    models = validate.get("models", {})
    summary = summarise(table.to_dict(orient="records"))
    tally = {r: (c["held"], c["claims"] - c["not_modelled"]) for r, c in summary.items()}
    fig = {
        r: models[r]
        for r in tally
        if isinstance(models.get(r), Mapping) and models[r].get("median_cost_rel_gap") is not None
    }
    out = []
    for a in fig:
        for b in fig:
            (ha, na), (hb, nb) = tally[a], tally[b]
            ga, gb = float(fig[a]["median_cost_rel_gap"]), float(fig[b]["median_cost_rel_gap"])
            if ha < hb and ga < gb:
                ea = float(fig[a].get("worst_mean_error_gap_deg") or math.nan)
                eb = float(fig[b].get("worst_mean_error_gap_deg") or math.nan)
                out.append(
                    f"- `{a}` holds {ha} of the {na} claims it judges (robust), `{b}` {hb} of "
                    f"{nb}; `{a}`'s model is nearer the plant: median cost gap {ga:.3g} to "
                    f"{gb:.3g}, worst mean-error gap {ea:.3g} to {eb:.3g} deg."
                )
    return ["", *out] if out else []


def readme_section(
    table: pd.DataFrame,
    *,
    source: str = "docs/claims.csv",
    command: str | None = None,
    validate: Mapping[str, Any] | None = None,
) -> str:
    """The generated Markdown between :data:`BEGIN` and :data:`END` (markers excluded).

    Parameters
    ----------
    table : pandas.DataFrame
        A claims table (:func:`read_claims`).
    source : str
        Where the table is committed (named in the text).
    command : str, optional
        The command that made it (named in the text when given).
    validate : mapping, optional
        The JSON of ``soie validate`` (``models`` -> figures per reading).

    Returns
    -------
    str
        Markdown, ending in a newline.
    """
    readings = [r for r in dict.fromkeys(table["reading"]) if r != INDEPENDENT]
    lines = [
        "Every result of the paper that soie can measure is a claim in `soie/paper.py`: its "
        "sentence, its figure and a criterion as data (a direction, an ordering, a p bound, "
        "or a printed value within half its last digit). `soie claims` runs the experiments "
        "under each model reading (`docs/readings.md`) and under each robustness variant "
        "(robot-robot without the hand; motor noise at half and at double its default; the "
        "sensing humans' Markov reading of tau/k), and judges every claim with its "
        "standard error over the experiment's units, by the rules of `docs/claims.md`: held "
        "or failed only beyond 2 SE (and beyond the measure's resolution), unresolved "
        "otherwise; by design where the design fixes the outcome; not testable where the "
        "design cannot reach the bound. A claim is robust when every variant that applies "
        "to it gives the same verdict; only robust held claims count as held. The claims "
        "that do not depend on the reading are counted once, as reading-independent. "
        f"This section is generated from `{source}`"
        + (f" (made by `{command}`)" if command else "")
        + ". Each cell is the verdict's mark, the measured values it rests on and, in "
        "brackets, the contrast (the measurement in the claim's own direction: positive "
        "supports it) ± its SE (a p value has none).",
        "",
        _legend(),
        "",
        "Robust held / failed / unresolved / by design / not testable:",
        "",
        *_one_line(table),
        "",
        *_counts(table),
        "",
        *_validate_lines(validate, readings),
        *_both(table, validate),
    ]
    for part, title in _PARTS:
        sub = table[table["experiment"] == part] if "experiment" in table else table.iloc[:0]
        if sub.empty:
            continue
        lines += ["", f"### {title}", "", *_part_table(sub)]
    return "\n".join(lines) + "\n"


def readme_summary(
    table: pd.DataFrame, *, source: str = "docs/claims.csv", page: str = "docs/claims.md"
) -> str:
    """The README's short section: each reading's counts and the :data:`KEY_CLAIMS`.

    Parameters
    ----------
    table : pandas.DataFrame
        A claims table (:func:`read_claims`).
    source : str
        Where the table is committed (named in the text).
    page : str
        The page with the full section (:func:`readme_section`), named in the text.

    Returns
    -------
    str
        Markdown, ending in a newline.
    """
    key = table[table["claim"].isin(KEY_CLAIMS)]
    key = key.assign(_order=[KEY_CLAIMS.index(c) for c in key["claim"]]).sort_values(
        "_order", kind="stable"
    )
    lines = [
        f"Every claim of the paper judged under each model reading, generated from `{source}`"
        f" (`soie claims`; the rules, every claim and every variant: `{page}`). Robust held "
        "/ failed / unresolved / by design / not testable:",
        "",
        *_one_line(table),
        "",
        "Five of the paper's main claims (" + _legend()[len("Marks: ") :].rstrip(".") + "):",
        "",
        *_part_table(key.drop(columns="_order")),
    ]
    return "\n".join(lines) + "\n"


def bench_section(results: Mapping[str, Any]) -> str:
    """The README's benchmark lines from one session's ``soie bench --json`` results.

    Parameters
    ----------
    results : mapping
        ``{"machine": str, "core": {...}, "sim": {...}}``: the JSON of
        ``soie bench --suite core --json`` and ``--suite sim --json``, run one after the
        other, and the machine they ran on.

    Returns
    -------
    str
        Markdown, ending in a newline.
    """
    lines = [
        f"Medians of one `soie bench --suite core` and `--suite sim` run on {results['machine']}"
        " (`docs/bench.json`; the machine is shared, so compare ratios within a run):",
        "",
        "| figure | measured |",
        "|---|---|",
    ]
    for suite, key, label, scale, unit in _BENCH:
        v = results.get(suite, {}).get(key)
        if v is None:
            continue
        lines.append(f"| {label} (`{key}`) | {float(v) * scale:.3g} {unit} |")
    return "\n".join(lines) + "\n"


def update_bench(readme: str | Path, results: str | Path) -> bool:
    """Rewrite the README's benchmark lines (between :data:`BENCH_BEGIN` and
    :data:`BENCH_END`) from a results file (:func:`bench_section`).

    Parameters
    ----------
    readme : str or pathlib.Path
        The README.
    results : str or pathlib.Path
        ``docs/bench.json``.

    Returns
    -------
    bool
        Whether the file changed.
    """
    p = Path(readme)
    text = p.read_text(encoding="utf-8")
    i, j = text.find(BENCH_BEGIN), text.find(BENCH_END)
    if i < 0 or j < i:
        raise InputError(f"the README has no benchmark section: add {BENCH_BEGIN} and {BENCH_END}")
    body = bench_section(json.loads(Path(results).read_text(encoding="utf-8")))
    new = text[: i + len(BENCH_BEGIN)] + "\n" + body + text[j:]
    if new == text:
        return False
    atomic_write_text(p, new)
    return True


def section_of(text: str) -> str:
    """The text between :data:`BEGIN` and :data:`END` (markers excluded).

    Parameters
    ----------
    text : str
        A README.

    Returns
    -------
    str

    Raises
    ------
    InputError
        If the markers are missing or out of order.
    """
    i, j = text.find(BEGIN), text.find(END)
    if i < 0 or j < i:
        raise InputError(f"the README has no generated section: add the lines {BEGIN} and {END}")
    return text[i + len(BEGIN) : j].strip("\n") + "\n"


def _rewrite(path: str | Path, body: str) -> bool:
    p = Path(path)
    text = p.read_text(encoding="utf-8")
    section_of(text)
    i, j = text.find(BEGIN), text.find(END)
    new = text[: i + len(BEGIN)] + "\n" + body + text[j:]
    if new == text:
        return False
    atomic_write_text(p, new)
    return True


def update_readme(
    readme: str | Path,
    table: pd.DataFrame,
    *,
    validate: str | Path | Mapping[str, Any] | None = None,
    page: str | Path | None = None,
    **kwargs: Any,
) -> bool:
    """Rewrite the generated sections of the README (and the claims page) from a table.

    Parameters
    ----------
    readme : str or pathlib.Path
        The README (it must have the :data:`BEGIN` and :data:`END` lines): it gets
        :func:`readme_summary`, or :func:`readme_section` when no ``page`` is given.
    table : pandas.DataFrame
        A claims table.
    validate : path or mapping, optional
        ``soie validate``'s JSON (a file or its content), shown in the full section.
    page : str or pathlib.Path, optional
        The claims page (``docs/claims.md``, with the same markers): it gets the full
        :func:`readme_section`, and the README the summary that links to it.
    **kwargs
        ``source`` and ``command`` of :func:`readme_section`.

    Returns
    -------
    bool
        Whether a file changed.
    """
    figures: Mapping[str, Any] | None
    if validate is None or isinstance(validate, Mapping):
        figures = validate
    else:
        figures = json.loads(Path(validate).read_text(encoding="utf-8"))
    full = readme_section(table, validate=figures, **kwargs)
    if page is None:
        return _rewrite(readme, full)
    source = kwargs.get("source", "docs/claims.csv")
    changed = _rewrite(page, full)
    short = readme_summary(table, source=source, page=Path(page).as_posix())
    return _rewrite(readme, short) or changed
