"""``soie validate``: the models that pick lambda against the 1 kHz robot-robot plant."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from soie._errors import InputError
from soie.cli._flags import nonneg_int, positive_int, print_json, ranged_float

__all__ = ["register", "validate_command"]


def register(subparsers: Any) -> None:
    """Add ``validate`` to an argparse subparsers object."""
    from soie.params import RANGES
    from soie.readings import DEFAULT_MOTOR_STD_NM, READINGS

    p = subparsers.add_parser(
        "validate",
        help="check each reading's model against the 1 kHz plant (dyad_1khz: the consistency "
        "check of the sampled reading), 8 x 8 "
        "conditions, with regrets",
        description=(
            "For every robot-robot condition and for lambda* of each reading plus the constant "
            "low/high (min/max of the same reading's map), run the linear 1 kHz plant M times "
            "and compare its mean error, error variance and SOIE cost on the 100 Hz samples "
            "with each reading's model (the sampled one checked against dyad_1khz, its "
            "independent writing); compute robot 1's regret. "
            "Writes validate.parquet/.csv, regret.parquet/.csv, the figures and summary.json "
            "to DIR. See docs/validate.md."
        ),
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--paths",
        type=positive_int,
        default=100,
        metavar="M",
        help="plant paths per condition and controller, >= 3 (default %(default)s)",
    )
    p.add_argument("--seed", type=nonneg_int, default=0, metavar="N", help="root seed (default 0)")
    p.add_argument(
        "--reading",
        nargs="+",
        default=None,
        metavar="NAME",
        help=f"readings whose controllers run: {', '.join(READINGS)} or all (default all)",
    )
    p.add_argument(
        "--motor-std",
        type=ranged_float(*RANGES["motor_std_Nm"], "Nm"),
        default=DEFAULT_MOTOR_STD_NM,
        metavar="NM",
        help="motor noise sigma_zeta of the plant and the models, Nm (default %(default).4g; "
        "0 is the degenerate case)",
    )
    p.add_argument("--json", action="store_true", help="print summary.json as one JSON line")
    p.set_defaults(handler=validate_command)


def validate_command(args: argparse.Namespace) -> int:
    """Handler of ``soie validate``."""
    from soie.experiments.validate import run_validate
    from soie.figures.validate import figures

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} is a file: give a folder")
    if args.paths < 3:
        raise InputError(f"--paths must be >= 3 (standard errors need it), got {args.paths}")
    readings = None
    if args.reading is not None and "all" not in args.reading:
        readings = args.reading
    result = run_validate(
        paths=args.paths, seed=args.seed, readings=readings, motor_std_Nm=args.motor_std
    )
    result.save(out, figures=figures(result))
    s = result.summary
    if args.json:
        print_json(s)
        return 0
    lines = [
        f"{s['conditions']} conditions x {len(s['controllers'])} controllers x {s['paths']} "
        f"paths, motor std {s['motor_std_Nm']:.4g} Nm -> {out}",
        f"{'model':<11}{'mean gap':>10}{'cost gap':>10}{'median':>9}{'var ratio':>10}{'regret':>9}",
    ]
    for m, v in s["models"].items():
        if m == s["consistency_check"]["model"]:
            continue  # not a row of the model table: the sampled reading's check below

        def f(x: Any, fmt: str) -> str:
            return "-" if x is None else format(x, fmt)

        lines.append(
            f"{m:<11}{f(v['worst_mean_error_gap_deg_with_feedback'], '10.4f')}"
            f"{f(v['worst_cost_rel_gap'], '10.3f')}{f(v['median_cost_rel_gap'], '9.3f')}"
            f"{f(v['median_variance_ratio'], '10.3f')}{f(v['worst_regret_rel'], '9.3f')}"
        )
    lines.append("(mean gap: deg, over the rows where some robot feeds back)")
    t = s["tolerances"]
    c = s["consistency_check"]
    lines.append(
        "consistency check of the simulation: dyad_1khz (the sampled model, written "
        "independently) within 3 SE of the plant: mean {mean}, variance {variance}, cost "
        "{cost} of {n} rows; largest difference from sampled {d:.1e}".format(
            n=c["rows"],
            d=max(v for v in c["max_rel_diff_sampled_vs_dyad_1khz"].values() if v is not None),
            **c["plant_within_3_se"],
        )
    )
    a = s.get("sampled_aims")
    if a is not None:
        met = ", ".join(f"{k} {'met' if v else 'MISSED'}" for k, v in a["met"].items())
        lines.append(
            f"sampled aims: worst regret {a['worst_regret']:.2e} (<= 0.01), median "
            f"{a['median_regret']:.2e} (<= 0.002), worst mean-error gap "
            f"{a['worst_mean_error_gap_se']:.2f} SE (<= 3; {a['rows_mean_error_within_3_se']} "
            f"of {a['rows']} rows within, {a['expected_outside_3_se_if_gaussian']:.1f} outside "
            f"expected by chance): {met}"
        )
    d = t["dyad"]
    lines.append(
        f"dyad (a bias >= 1 deg, {d['rows_with_a_bias_at_least_1_deg']} rows): mean within "
        f"0.005 deg {d['mean_within_0.005_deg']}, cost within 0.5 % "
        f"{d['cost_within_0.5_percent']}"
    )
    sys.stdout.write("\n".join(lines) + "\n")
    return 0
