"""``soie claims``: every claim of the paper, judged per model reading and variant."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from soie._errors import InputError
from soie.cli._flags import add_jobs_flag, nonneg_int, print_json

__all__ = ["claims_command", "register", "summary_line"]


def register(sub: Any) -> None:
    """Add ``claims`` to an argparse subparsers object."""
    from soie.readings import READINGS
    from soie.report.claims_choices import VARIANTS

    readings = tuple(READINGS)
    p = sub.add_parser(
        "claims",
        help="judge every claim of the paper per model reading (claims.csv, claims_matrix.png)",
        description=(
            "Runs the SOIE map, the robot-robot experiment, the human-human prediction and "
            "pairs, and the human-robot experiment under each model reading and each "
            "robustness variant (no hand; motor noise half and double; markov haptics), and "
            "judges every claim of soie.paper.CLAIMS: held, failed, unresolved, by design, "
            "not testable or not modelled (docs/claims.md). Writes claims.csv, "
            "claims.parquet, claims_matrix.png, measured.json and claims.json to DIR. "
            "With --from CSV it reads a claims table instead of running."
        ),
    )
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="output folder")
    p.add_argument(
        "--quick",
        action="store_true",
        help="smaller designs through the same code paths",
    )
    p.add_argument("--seed", type=nonneg_int, default=0, metavar="N", help="seed (default 0)")
    p.add_argument(
        "--reading",
        nargs="+",
        choices=list(readings),
        default=None,
        metavar="NAME",
        help=f"model readings (default: all of {', '.join(readings)})",
    )
    p.add_argument(
        "--variant",
        nargs="+",
        choices=[*VARIANTS, "none"],
        default=None,
        metavar="NAME",
        help=f"robustness variants (default: all of {', '.join(VARIANTS)}; 'none': defaults only)",
    )
    add_jobs_flag(p)
    p.add_argument(
        "--from",
        dest="from_table",
        type=Path,
        default=None,
        metavar="CSV",
        help="read this claims table (claims.csv) instead of running",
    )
    p.add_argument(
        "--readme",
        type=Path,
        default=None,
        metavar="FILE",
        help="rewrite FILE's generated 'Paper and soie, side by side' section from the table",
    )
    p.add_argument(
        "--claims-page",
        type=Path,
        default=None,
        metavar="FILE",
        help="with --readme: the full section goes to FILE (docs/claims.md) and the README "
        "gets the summary (each reading's counts and five main claims)",
    )
    p.add_argument(
        "--validate",
        type=Path,
        default=None,
        metavar="JSON",
        help="soie validate's JSON, printed in the README section beside the claims",
    )
    p.add_argument("--json", action="store_true", help="print the rows and summary as JSON")
    p.set_defaults(handler=claims_command)


def _variants(chosen: list[str] | None, known: Any) -> tuple[str, ...]:
    if not chosen:
        return tuple(known)
    if "none" in chosen:
        if len(chosen) > 1:
            raise InputError("--variant none cannot be given with other variants")
        return ()
    return tuple(dict.fromkeys(chosen))


def summary_line(reading: str, counts: Any) -> str:
    """One line per reading: robust held / failed / unresolved / by design / not testable."""
    from soie.claims import INDEPENDENT

    name = "reading-independent" if reading == INDEPENDENT else reading
    extra = f", {counts['not_modelled']} not modelled" if counts.get("not_modelled") else ""
    shaky = counts.get("held_not_robust", 0)
    return (
        f"{name}: {counts['held']} held (robust), {counts['failed']} failed, "
        f"{counts['unresolved']} unresolved, {counts['by_design']} by design, "
        f"{counts['not_testable']} not testable{extra}"
        + (f"; {shaky} held but not robust" if shaky else "")
    )


def _say(label: str) -> None:
    sys.stderr.write(f"  {label}\n")


def claims_command(args: argparse.Namespace) -> int:
    """Handler of ``soie claims``."""
    from soie.claims import summarise
    from soie.figures.claims import matrix_figure
    from soie.report.claims import VARIANTS, run_claims
    from soie.report.readme import read_claims, update_readme

    if args.from_table is None and args.out is None:
        raise InputError("give --out DIR (to run) or --from CSV (to read a claims table)")
    command: str | None = None
    if args.from_table is not None:
        table = read_claims(args.from_table)
        rows = [{str(k): v for k, v in r.items()} for r in table.to_dict(orient="records")]
        summary = summarise(rows)
        payload: dict[str, Any] = {"claims": rows, "summary": summary}
    else:
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise InputError(f"--out {out} exists and is not a folder: give a folder path")
        result = run_claims(
            reading_names=args.reading,
            quick=args.quick,
            seed=args.seed,
            variants=_variants(args.variant, VARIANTS),
            progress=None if args.json else _say,
            workers=args.workers,
        )
        result.save(out, figure=matrix_figure(result.table))
        table, summary, payload = result.table, result.summary, result.to_json()
        quick = " --quick" if args.quick else ""
        command = f"soie claims --out DIR{quick}" + (f" --seed {args.seed}" if args.seed else "")
    if args.claims_page is not None and args.readme is None:
        raise InputError("--claims-page goes with --readme FILE")
    if args.readme is not None:
        source = str(args.from_table) if args.from_table is not None else "claims.csv"
        update_readme(
            args.readme,
            table,
            validate=args.validate,
            page=args.claims_page,
            source=source,
            command=command,
        )
    if args.json:
        print_json(payload)
        return 0
    lines = [summary_line(r, s) for r, s in summary.items()]
    if args.out is not None and args.from_table is None:
        lines.append(f"wrote {Path(args.out) / 'claims.csv'} and claims_matrix.png")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0
