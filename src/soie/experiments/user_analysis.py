"""Your own human-robot experiment, analysed like the paper: a trial table in, the statistics out.

The trial table is ``soie session export``'s ``trials.parquet`` / ``trials.csv``, or a
lab's own table with the columns of :data:`REQUIRED_COLUMNS` (one row per trial; see
``docs/howto/analyse_experiment.md``). :func:`read_trials` reads it,
:func:`check_trials` checks it (one-line :class:`~soie._errors.InputError` naming what is
wrong) and :func:`analyse_trials` runs the paper's pipeline on it by calling
:func:`soie.experiments.human_analysis.analyse`, the code ``soie human-robot`` runs: the
LME check on the last trials, per-participant normalisation and J_h, Shapiro-Wilk and
Friedman, the 3-way ART ANOVA, paired Wilcoxon with Holm. Nothing here computes a
statistic of its own.

Trials flagged ``flag_device_fault`` (the session store's mark of a trial with link faults
or watchdog trips) are left out, as ``soie session export``'s ``condition_means.csv``
leaves them out. :meth:`UserAnalysis.save` writes the tables (CSV), ``summary.md`` and
``analysis.json``; the figures are :func:`soie.figures.fig4_human_robot.trial_figures`,
passed in by the caller.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from soie._errors import InputError
from soie._io import atomic_write_json, atomic_write_text, write_figure, write_frame
from soie.experiments.human_analysis import HumanRobotAnalysis, analyse
from soie.experiments.protocol import CONDITIONS, CONTROLLERS

__all__ = [
    "DIFFERENCES",
    "MEASURE_COLUMNS",
    "OPTIONAL_COLUMNS",
    "PHASES",
    "REQUIRED_COLUMNS",
    "TABLES",
    "UserAnalysis",
    "analyse_file",
    "analyse_trials",
    "check_trials",
    "read_trials",
]

#: Columns every trial table needs, with what they hold.
REQUIRED_COLUMNS: dict[str, str] = {
    "participant": "participant ID (any label; the same for all of one person's trials)",
    "phase": "'interaction' (analysed) or 'solo' (ignored)",
    "controller": "the robot's controller: 'SOIE' or 'HIC'",
    "condition": "noise condition robot-human: 'SN', 'SS', 'NS' or 'NN' (S sharp, N noisy)",
    "trial_in_block": "integer position of the trial in its block, 0 for the first",
    "human_error_deg": "RMS tracking error of the human's handle, deg",
    "effort_Nm": "human effort, mean of tau_f + |tau_e| from the calibrated EMG, Nm",
    "robot_error_deg": "RMS tracking error of the robot's handle, deg",
}
#: Columns read when present.
OPTIONAL_COLUMNS: dict[str, str] = {
    "flag_device_fault": "True for a trial with device faults: left out of the analysis",
    "emg_cocontraction_Nm": "mean co-contraction min(tau_f, |tau_e|), Nm: Fig. S1's lower row",
    "index": "the trial's number in its session (only to name a trial in messages)",
}
#: The measures that must have a finite value in every analysed trial.
MEASURE_COLUMNS: tuple[str, ...] = ("human_error_deg", "effort_Nm", "robot_error_deg")
#: Allowed values of ``phase``.
PHASES: tuple[str, ...] = ("solo", "interaction")
#: measure -> (a, b) of the paired difference reported (a minus b): the human measures
#: SOIE - HIC, the robot's error HIC - SOIE (its reduction under SOIE), as ``summary.json``
#: of ``soie human-robot`` reports them.
DIFFERENCES: dict[str, tuple[str, str]] = {
    "human_error_deg": ("SOIE", "HIC"),
    "effort_Nm": ("SOIE", "HIC"),
    "J_h": ("SOIE", "HIC"),
    "robot_error_deg": ("HIC", "SOIE"),
}
#: Table name -> file written by :meth:`UserAnalysis.save`.
TABLES: dict[str, str] = {
    "condition_means": "condition_means.csv",
    "learning_check": "learning_check.csv",
    "shapiro": "shapiro.csv",
    "friedman": "friedman.csv",
    "art_anova": "art_anova.csv",
    "wilcoxon": "wilcoxon.csv",
    "differences": "differences.csv",
}
_STRINGS = ("participant", "phase", "controller", "condition")


def read_trials(path: str | Path) -> pd.DataFrame:
    """Read a trial table from ``.parquet`` or ``.csv``.

    CSV floats are read back exactly (the round-trip parser), and the label
    columns (``participant``, ``phase``, ``controller``, ``condition``) as text, so that
    ``trials.csv`` and ``trials.parquet`` of one export give the same analysis.

    Parameters
    ----------
    path : str or Path
        The table: ``trials.parquet`` / ``trials.csv`` of ``soie session export``, or a
        lab's own with :data:`REQUIRED_COLUMNS`.

    Returns
    -------
    pandas.DataFrame
        The table as read, one row per trial.

    Raises
    ------
    InputError
        A missing file, another suffix, or a file that is not a readable table.
    """
    p = Path(path)
    if p.suffix not in (".parquet", ".csv"):
        raise InputError(f"--trials {p}: use a .parquet or .csv trial table")
    if not p.is_file():
        raise InputError(f"--trials {p}: no such file")
    try:
        if p.suffix == ".parquet":
            return pd.read_parquet(p)
        exact: dict[str, Any] = {}
        if int(pd.__version__.split(".")[0]) < 3:  # round trip is the default from pandas 3
            exact["float_precision"] = "round_trip"
        return pd.read_csv(p, dtype=dict.fromkeys(_STRINGS, str), **exact)
    except (ValueError, OSError, ImportError) as exc:
        first = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise InputError(f"--trials {p}: cannot read it as {p.suffix[1:]}: {first}") from None


def _flag(values: pd.Series, source: str) -> pd.Series:
    """``flag_device_fault`` as bool (missing counts as False); other values are refused."""
    text = values.astype(object).where(values.notna(), False).astype(str).str.strip().str.lower()
    bad = ~text.isin(["true", "false", "1", "0", "1.0", "0.0"])
    if bad.any():
        raise InputError(
            f"{source}: flag_device_fault must be True/False (or 1/0), "
            f"found {values[bad.to_numpy()].iloc[0]!r}"
        )
    return text.isin(["true", "1", "1.0"])


def _where(row: pd.Series) -> str:
    """A trial, named for a message."""
    at = f"trial {row['index']} " if "index" in row else ""
    return (
        f"{at}(participant {row['participant']}, {row['controller']} {row['condition']}, "
        f"trial_in_block {row['trial_in_block']})"
    )


def check_trials(trials: pd.DataFrame, *, source: str = "the trial table") -> pd.DataFrame:
    """Check a trial table; return the trials the analysis uses.

    Parameters
    ----------
    trials : pandas.DataFrame
        One row per trial with :data:`REQUIRED_COLUMNS`.
    source : str
        How messages name the table (e.g. its file name).

    Returns
    -------
    pandas.DataFrame
        ``trials`` without the rows flagged ``flag_device_fault``, in the order given,
        otherwise unchanged (solo rows included; the analysis skips them).

    Raises
    ------
    InputError
        One line naming the first problem: a missing column; a ``phase``, ``controller``
        or ``condition`` outside the allowed values; a non-integer ``trial_in_block``; a
        missing or non-numeric measure; fewer than 2 participants; a controller x condition
        cell with no trials, overall or for one participant; two trials with the same
        ``trial_in_block`` in one participant's cell.
    """
    if not isinstance(trials, pd.DataFrame):
        raise InputError(f"{source}: trials must be a pandas DataFrame")
    missing = [c for c in REQUIRED_COLUMNS if c not in trials.columns]
    if missing:
        raise InputError(
            f"{source} lacks column {missing[0]!r} "
            f"(required: {', '.join(REQUIRED_COLUMNS)}; see docs/howto/analyse_experiment.md)"
        )
    if trials.empty:
        raise InputError(f"{source} has no rows")
    if trials["participant"].isna().any():
        raise InputError(f"{source}: column 'participant' has missing values")
    phase = trials["phase"].astype(object)
    bad_phase = sorted({str(v) for v in phase.unique().tolist() if v not in PHASES})
    if bad_phase:
        raise InputError(
            f"{source}: phase {bad_phase[0]!r} is not one of {', '.join(PHASES)} "
            "(interaction trials are analysed, solo trials ignored)"
        )
    good = trials
    if "flag_device_fault" in trials.columns:
        good = trials[~_flag(trials["flag_device_fault"], source).to_numpy()]
    it = good[good["phase"] == "interaction"]
    if it.empty:
        raise InputError(f"{source} has no interaction trials (phase 'interaction')")
    for col, allowed in (("controller", CONTROLLERS), ("condition", CONDITIONS)):
        bad = sorted({str(v) for v in it[col].astype(object).unique().tolist() if v not in allowed})
        if bad:
            raise InputError(
                f"{source}: {col} {bad[0]!r} of an interaction trial is not one of "
                f"{', '.join(allowed)}"
            )
    tib = pd.to_numeric(it["trial_in_block"], errors="coerce")
    if tib.isna().any() or not np.all(np.isfinite(tib)) or not np.all(tib == np.round(tib)):
        row = it[tib.isna() | (tib != np.round(tib))].iloc[0]
        raise InputError(
            f"{source}: trial_in_block must be an integer, found {row['trial_in_block']!r}"
        )
    for col in MEASURE_COLUMNS:
        y = pd.to_numeric(it[col], errors="coerce").astype(float)
        bad_rows = ~np.isfinite(y.to_numpy())
        if bad_rows.all():
            hint = " (a session recorded without EMG has no effort)" if col == "effort_Nm" else ""
            raise InputError(
                f"{source}: column {col!r} has no value in any interaction trial{hint}"
            )
        if bad_rows.any():
            raise InputError(
                f"{source}: column {col!r} is missing or not a finite number in "
                f"{int(bad_rows.sum())} interaction trial(s), first {_where(it[bad_rows].iloc[0])}"
                ": drop those rows or flag them flag_device_fault"
            )
    people = list(pd.unique(it["participant"]))
    if len(people) < 2:
        raise InputError(
            f"{source} has 1 participant ({people[0]}): the paired tests need at least 2"
        )
    present = set(zip(it["controller"], it["condition"], strict=True))
    for cond in CONDITIONS:
        lacking = [c for c in CONTROLLERS if (c, cond) not in present]
        if lacking:
            which = " or ".join(lacking)
            raise InputError(
                f"{source} has no interaction trials of condition {cond} under {which}: the "
                "analysis needs all 8 controller x condition cells"
            )
    cells = it.groupby(["participant", "controller", "condition"], observed=True).size()
    for pid in people:
        for ctrl in CONTROLLERS:
            for cond in CONDITIONS:
                if (pid, ctrl, cond) not in cells.index:
                    raise InputError(
                        f"{source}: participant {pid} has no interaction trials of {ctrl} in "
                        f"condition {cond}: every participant needs all 8 cells "
                        "(the tests are within-participant)"
                    )
    dup = it.duplicated(["participant", "controller", "condition", "trial_in_block"])
    if dup.any():
        raise InputError(
            f"{source}: two trials with the same trial_in_block, {_where(it[dup].iloc[0])}: "
            "one block per participant, controller and condition, its trials numbered 0, 1, ..."
        )
    return good


def _measure_first(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with its ``measure`` column first."""
    return frame[["measure", *[c for c in frame.columns if c != "measure"]]]


def _md_value(v: Any) -> str:
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, float | np.floating):
        f = float(v)
        if not math.isfinite(f):
            return "n/a"
        return f"{f:.3g}" if f != 0 and (abs(f) < 1e-3 or abs(f) >= 1e4) else f"{f:.4f}"
    return str(v)


def _md_table(frame: pd.DataFrame) -> str:
    """A DataFrame as a GitHub Markdown table."""
    cols = [str(c) for c in frame.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join(_md_value(v) for v in row) + " |")
    return "\n".join(lines)


@dataclass(frozen=True, eq=False)
class UserAnalysis:
    """The paper's analysis of a trial table.

    Attributes
    ----------
    trials : pandas.DataFrame
        The trials analysed (:func:`check_trials`: device-fault trials left out).
    analysis : HumanRobotAnalysis
        :func:`soie.experiments.human_analysis.analyse` of ``trials``.
    source : str
        Where the table came from (a file name), for the reports.
    rows : int
        Rows of the table as given.
    excluded_device_fault : int
        Trials left out because they are flagged ``flag_device_fault``.
    """

    trials: pd.DataFrame
    analysis: HumanRobotAnalysis
    source: str
    rows: int
    excluded_device_fault: int

    @property
    def participants(self) -> list[str]:
        """The participant IDs analysed, in the order of ``analysis.means``."""
        return [str(p) for p in pd.unique(self.analysis.means["participant"])]

    def tables(self) -> dict[str, pd.DataFrame]:
        """The statistics as tidy tables, by the names of :data:`TABLES`.

        Returns
        -------
        dict of str to pandas.DataFrame
            ``condition_means`` (per participant, controller and condition: the means of
            the last trials, deg / Nm, normalised, J_h), ``learning_check`` (LME slope per
            measure and cell), ``shapiro`` (per measure and cell), ``friedman`` (``measure``,
            ``Q``, ``df``, ``p_val``, ``n``, ``k``), ``art_anova`` (``measure``, ``strata``
            "separate" or "pooled", then the ART ANOVA's ``term``, ``F``, ``df1``, ``df2``,
            ``p_val``, ``error``), ``wilcoxon`` (SOIE vs HIC per measure and condition,
            Holm-corrected) and ``differences`` (``measure``, ``condition``, ``a``, ``b``,
            ``mean_difference`` over participants of a minus b, units of the measure).
        """
        a = self.analysis
        friedman = pd.DataFrame([{"measure": m, **v} for m, v in a.friedman.items()])
        art = [
            t.assign(measure=m, strata=strata)
            for strata, by in (("separate", a.art_separate), ("pooled", a.art_pooled))
            for m, t in by.items()
        ]
        art_table = pd.concat(art, ignore_index=True) if art else pd.DataFrame()
        if not art_table.empty:
            lead = ["measure", "strata"]
            art_table = art_table[lead + [c for c in art_table.columns if c not in lead]]
        diffs = [
            {"measure": m, "condition": c, "a": x, "b": y, "mean_difference": v}
            for m, (x, y) in DIFFERENCES.items()
            for c, v in a.mean_difference(m, x, y).items()
        ]
        return {
            "condition_means": a.means,
            "learning_check": a.learning,
            "shapiro": _measure_first(a.shapiro),
            "friedman": friedman,
            "art_anova": art_table,
            "wilcoxon": _measure_first(a.wilcoxon),
            "differences": pd.DataFrame(diffs),
        }

    def to_dict(
        self,
        *,
        figures: tuple[str, ...] | list[str] = (),
        skipped: Mapping[str, str] | None = None,
    ) -> dict[str, Any]:
        """The content of ``analysis.json``.

        Parameters
        ----------
        figures : sequence of str
            Stems of the figures written (``<stem>.png``).
        skipped : mapping of str to str, optional
            Figures not drawn from this table, stem -> why.

        Returns
        -------
        dict
            JSON-ready: ``source``, counts (``rows``, ``interaction_trials``,
            ``excluded_device_fault``, ``participants``), ``participant_ids``,
            ``differences`` (measure -> ``"<a>_minus_<b>"`` -> condition -> mean, units of
            the measure), ``statistics``
            (:meth:`~soie.experiments.human_analysis.HumanRobotAnalysis.to_dict`, the
            statistics ``summary.json`` of ``soie human-robot`` reports), ``files``,
            ``figures`` and ``figures_skipped``.
        """
        a = self.analysis
        return {
            "source": self.source,
            "rows": self.rows,
            "interaction_trials": int((self.trials["phase"] == "interaction").sum()),
            "excluded_device_fault": self.excluded_device_fault,
            "participants": len(self.participants),
            "participant_ids": self.participants,
            "differences": {
                m: {f"{x}_minus_{y}": a.mean_difference(m, x, y)}
                for m, (x, y) in DIFFERENCES.items()
            },
            "statistics": a.to_dict(),
            "files": [*TABLES.values(), "summary.md", "analysis.json"],
            "figures": [f"{s}.png" for s in figures],
            "figures_skipped": dict(skipped or {}),
        }

    def summary_markdown(
        self,
        *,
        figures: tuple[str, ...] | list[str] = (),
        skipped: Mapping[str, str] | None = None,
    ) -> str:
        """``summary.md``: the counts and every statistic as Markdown tables.

        Parameters
        ----------
        figures : sequence of str
            Stems of the figures written.
        skipped : mapping of str to str, optional
            Figures not drawn, stem -> why.

        Returns
        -------
        str
            Markdown text.
        """
        t = self.tables()
        d = self.to_dict(figures=figures, skipped=skipped)
        cells = t["condition_means"].groupby(["controller", "condition"], sort=True)
        cols = ["human_error_deg", "effort_Nm", "J_h", "robot_error_deg"]
        overall = cells[cols].mean().reset_index()
        flat = t["learning_check"].groupby("measure")["flat"].mean().reset_index()
        non_normal = pd.DataFrame(
            [
                {"measure": m, "non-normal cells (of 8)": n}
                for m, n in d["statistics"]["shapiro_non_normal_cells"].items()
            ]
        )
        parts = [
            f"# Analysis of {self.source}",
            "",
            f"{d['participants']} participants, {d['interaction_trials']} interaction trials "
            f"analysed ({self.excluded_device_fault} left out: flagged device fault); "
            "per participant, controller and condition the mean of the last 4 trials of the "
            "block. The statistics are the paper's (Methods, 'Statistical analysis').",
            "",
            "## Condition means (mean over participants)",
            "",
            _md_table(overall),
            "",
            "## Paired differences (mean over participants)",
            "",
            _md_table(t["differences"]),
            "",
            "## Learning check: LME slope over the last 4 trials",
            "",
            "Fraction of the 8 cells whose slope is flat (p > 0.05):",
            "",
            _md_table(flat.rename(columns={"flat": "fraction flat"})),
            "",
            _md_table(
                t["learning_check"][
                    ["measure", "controller", "condition", "slope", "p_val", "flat"]
                ]
            ),
            "",
            "## Shapiro-Wilk per cell",
            "",
            _md_table(non_normal)
            if not non_normal.empty
            else "not computed (too few participants)",
            "",
            "## Friedman across the 8 cells",
            "",
            _md_table(t["friedman"]),
            "",
            "## 3-way ART ANOVA (human noise x robot noise x controller), separate error strata",
            "",
        ]
        art = t["art_anova"]
        for m in self.analysis.art_separate:
            sub = art[(art["measure"] == m) & (art["strata"] == "separate")]
            parts += [f"### {m}", "", _md_table(sub[["term", "F", "df1", "df2", "p_val"]]), ""]
        parts += [
            "## Paired Wilcoxon SOIE vs HIC per condition (Holm over the 4 conditions)",
            "",
            _md_table(
                t["wilcoxon"][["measure", "condition", "n", "W", "p_unc", "p_corr", "median_diff"]]
            )
            if not t["wilcoxon"].empty
            else "not computed",
            "",
            "## Figures",
            "",
        ]
        parts += [f"- `{f}`" for f in d["figures"]] or ["- none written"]
        parts += [f"- `{s}` not drawn: {why}" for s, why in d["figures_skipped"].items()]
        return "\n".join(parts) + "\n"

    def save(
        self,
        out_dir: str | Path,
        *,
        figures: Mapping[str, Any] | None = None,
        skipped: Mapping[str, str] | None = None,
    ) -> dict[str, Path]:
        """Write the tables of :data:`TABLES`, the figures, ``summary.md``, ``analysis.json``.

        Parameters
        ----------
        out_dir : str or Path
            Output folder (made if missing).
        figures : mapping of str to matplotlib.figure.Figure, optional
            Figures to write as ``<stem>.png``, by stem
            (:func:`soie.figures.fig4_human_robot.trial_figures`).
        skipped : mapping of str to str, optional
            Figures not drawn from this table, stem -> why (recorded in the reports).

        Returns
        -------
        dict of str to pathlib.Path
            The written files by table name, figure stem, ``summary`` and ``analysis``
            (written last).
        """
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise InputError(f"--out {out} exists and is not a folder")
        out.mkdir(parents=True, exist_ok=True)
        stems = list(figures or {})
        paths = {
            name: write_frame(table, out / TABLES[name]) for name, table in self.tables().items()
        }
        for stem, fig in (figures or {}).items():
            paths[stem] = write_figure(fig, out / f"{stem}.png")
        paths["summary"] = atomic_write_text(
            out / "summary.md", self.summary_markdown(figures=stems, skipped=skipped)
        )
        paths["analysis"] = atomic_write_json(
            out / "analysis.json", self.to_dict(figures=stems, skipped=skipped)
        )
        return paths


def analyse_trials(trials: pd.DataFrame, *, source: str = "the trial table") -> UserAnalysis:
    """Check a trial table and run the paper's analysis on it.

    Parameters
    ----------
    trials : pandas.DataFrame
        One row per trial with :data:`REQUIRED_COLUMNS` (:func:`check_trials`).
    source : str
        How the reports and messages name the table.

    Returns
    -------
    UserAnalysis
    """
    good = check_trials(trials, source=source)
    return UserAnalysis(
        trials=good,
        analysis=analyse(good),
        source=source,
        rows=len(trials),
        excluded_device_fault=len(trials) - len(good),
    )


def analyse_file(path: str | Path) -> UserAnalysis:
    """:func:`read_trials` then :func:`analyse_trials`, the table named by its file name.

    Parameters
    ----------
    path : str or Path
        A ``.parquet`` or ``.csv`` trial table.

    Returns
    -------
    UserAnalysis
    """
    return analyse_trials(read_trials(path), source=Path(path).name)
