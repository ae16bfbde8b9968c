"""``soie analyse``: your own human-robot experiment, analysed like the paper."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from soie.cli._flags import print_json

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add ``analyse`` to an argparse subparsers object."""
    p = sub.add_parser(
        "analyse",
        help="the paper's statistics and Fig. 4 / S1 from a trial table of your own",
        description=(
            "Run the paper's human-robot analysis (LME check on the last 4 trials, "
            "per-participant normalisation and J_h, Shapiro-Wilk, Friedman, 3-way ART ANOVA, "
            "paired Wilcoxon SOIE vs HIC with Holm) on a trial table: `soie session export`'s "
            "trials.parquet or trials.csv, or your own with the columns participant, phase, "
            "controller, condition, trial_in_block, human_error_deg, effort_Nm, "
            "robot_error_deg (docs/howto/analyse_experiment.md). Writes the tables (CSV), "
            "summary.md, Fig. 4 A-C and S1 (PNG) and analysis.json to --out."
        ),
    )
    p.add_argument(
        "--trials",
        required=True,
        type=Path,
        metavar="FILE",
        help="the trial table, .parquet or .csv, one row per trial",
    )
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument(
        "--protocol",
        choices=("human-robot", "robot-robot", "human-human"),
        default="human-robot",
        help="the experiment the trials come from (default %(default)s); robot-robot: "
        "Fig. 2's measures and statistics, computed as soie robot-robot computes them; "
        "human-human: Fig. 3's condition table and noise effects, and human_data.csv",
    )
    p.add_argument("--json", action="store_true", help="print analysis.json as one JSON line")
    p.set_defaults(handler=_analyse)


def _analyse(args: argparse.Namespace) -> int:
    if args.protocol == "robot-robot":
        return _analyse_robot_robot(args)
    if args.protocol == "human-human":
        return _analyse_human_human(args)
    from soie.experiments.user_analysis import analyse_file
    from soie.figures.fig4_human_robot import NOT_FROM_TRIALS, trial_figures

    ua = analyse_file(args.trials)
    figs = trial_figures(ua.trials, ua.analysis)
    ua.save(args.out, figures=figs, skipped=NOT_FROM_TRIALS)
    report = ua.to_dict(figures=list(figs), skipped=NOT_FROM_TRIALS)
    if args.json:
        print_json(report)
        return 0
    wp = ua.analysis.wilcoxon_p
    print(
        f"{report['participants']} participants, {report['interaction_trials']} interaction "
        f"trials analysed ({report['excluded_device_fault']} flagged device fault left out)"
    )
    d = report["differences"]
    for c in ("SN", "SS", "NS", "NN"):
        print(
            f"{c}: robot error reduction {d['robot_error_deg']['HIC_minus_SOIE'][c]:+.2f} deg "
            f"(Holm p {wp('robot_error_deg').get(c, float('nan')):.3g}), J_h SOIE-HIC "
            f"{d['J_h']['SOIE_minus_HIC'][c]:+.3f} (Holm p {wp('J_h').get(c, float('nan')):.3g})"
        )
    for stem, why in NOT_FROM_TRIALS.items():
        print(f"not drawn: {stem} ({why})")
    print(f"wrote {args.out}")
    return 0


def _analyse_robot_robot(args: argparse.Namespace) -> int:
    """``--protocol robot-robot``: :func:`soie.session.robot_robot.analyse_robot_robot`."""
    import pandas as pd

    from soie._errors import InputError
    from soie._io import atomic_write_json, write_frame
    from soie.experiments.user_analysis import read_trials
    from soie.session.robot_robot import analyse_robot_robot

    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out {args.out} exists and is not a folder")
    trials = read_trials(args.trials)
    summary = analyse_robot_robot(trials)
    names = ("error_rms_deg", "effort_rms_Nm", "pearson_r", "snr_db", "delay_s")
    table = pd.DataFrame(
        [{"controller": c, **{n: summary[n][c] for n in names}} for c in summary[names[0]]]
    )
    args.out.mkdir(parents=True, exist_ok=True)
    write_frame(table, args.out / "measures.csv")
    from soie._io import write_figure

    figs = _robot_robot_figures(trials, summary, args.trials.parent / "samples.parquet")
    for stem, fig in figs.items():
        write_figure(fig, args.out / f"{stem}.png")
    summary["figures"] = sorted(figs)
    atomic_write_json(args.out / "analysis.json", summary)
    if args.json:
        print_json(summary)
        return 0
    print(
        f"{summary['trials']} robot-robot trials analysed "
        f"({summary['excluded_device_fault']} flagged device fault left out)"
    )
    for _, r in table.iterrows():
        print(
            f"{r['controller']:<4}: error {r['error_rms_deg']:.3f} deg, effort "
            f"{r['effort_rms_Nm']:.3f} Nm, r {r['pearson_r']:.3f}, SNR {r['snr_db']:.2f} dB, "
            f"delay {r['delay_s']:.3f} s"
        )
    print(f"wrote {args.out}")
    return 0


def _analyse_human_human(args: argparse.Namespace) -> int:
    """``--protocol human-human``: :func:`soie.session.human_human.analyse_human_human`."""
    import pandas as pd

    from soie._errors import InputError
    from soie._io import atomic_write_json, write_frame
    from soie.experiments.user_analysis import read_trials
    from soie.session.human_human_tables import analyse_human_human, human_data_table

    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out {args.out} exists and is not a folder")
    trials = read_trials(args.trials)
    summary = analyse_human_human(trials)
    args.out.mkdir(parents=True, exist_ok=True)
    write_frame(pd.DataFrame(summary["table"]), args.out / "condition_table.csv")
    table = human_data_table(trials)
    if len(table) >= 2:  # soie fit-human needs two conditions or more
        write_frame(table, args.out / "human_data.csv")
    atomic_write_json(args.out / "analysis.json", summary)
    if args.json:
        print_json(summary)
        return 0
    print(
        f"{summary['pairs']} pairs, {summary['participants']} participants analysed "
        f"({summary['excluded_device_fault']} flagged device fault left out)"
    )
    for r in summary["table"]:
        print(
            f"{r['condition']}: error {r['error_mean_deg']:.3f} deg (SE {r['error_se_deg']:.3f}), "
            f"cocontraction {r['cocontraction_mean_Nm']:.3f} Nm (SE {r['cocontraction_se_Nm']:.3f})"
        )
    print(f"wrote {args.out}")
    return 0


def _robot_robot_figures(
    trials: Any, summary: dict[str, Any], samples_path: Path
) -> dict[str, Any]:
    """Fig. 2's panels from an export: A from its reading's map, C from samples.parquet.

    Panel C (robot 1's decoded target in the condition of the lowest and the highest bias)
    is drawn when the export's ``samples.parquet`` lies beside the trial table.
    """
    import pandas as pd

    from soie.figures.fig2_robot_robot import (
        decoded_figure,
        effort_figure,
        error_difference_figure,
        prediction_figure,
    )
    from soie.model import DEG_PER_RAD
    from soie.session.robot_robot import reading_impedance_map

    good = trials
    if "flag_device_fault" in trials:
        good = trials.loc[~trials["flag_device_fault"].fillna(False).astype(bool)]
    good = good.copy()
    for i in (1, 2):
        if f"stiffness_Nm_per_rad_{i}" not in good and f"lambda_{i}" in good:
            good[f"stiffness_Nm_per_rad_{i}"] = good[f"lambda_{i}"] * DEG_PER_RAD
    figs: dict[str, Any] = {}
    if "reading" in good and good["reading"].nunique() == 1:
        figs["fig2a_impedance_map"] = reading_impedance_map(str(good["reading"].iloc[0])).plot()
    figs["fig2b_effort"] = effort_figure(good)
    b = sorted(set(good["bias_1_deg"]))
    if samples_path.is_file() and {"session_id", "index", "trial"} <= set(good.columns):
        cond = (b[0], b[-1])
        sel = good[(good["bias_1_deg"] == cond[0]) & (good["bias_2_deg"] == cond[1])]
        smp = pd.read_parquet(samples_path)
        parts = []
        for _, row in sel.iterrows():
            ts = smp[(smp["session_id"] == row["session_id"]) & (smp["index"] == row["index"])]
            parts.append(
                pd.DataFrame(
                    {
                        "trial": row["trial"],
                        "robot": 1,
                        "time_s": ts["time_s"].to_numpy(float),
                        "target_deg": ts["target_deg"].to_numpy(float),
                        "decoded_target_deg": ts["decoded_target_deg_1"].to_numpy(float),
                        "interaction_torque_Nm": ts["interaction_torque_Nm_1"].to_numpy(float),
                    }
                )
            )
        if parts:
            figs["fig2c_decoded_target"] = decoded_figure(sel, pd.concat(parts), cond)
    figs["fig2d_error_difference"] = error_difference_figure(good, summary)
    figs["fig2e_prediction"] = prediction_figure(good)
    return figs
