"""``soie explain``: fit the paper's unstated settings to its printed stiffnesses, then predict."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from soie._errors import InputError
from soie.cli._flags import nonneg_int, print_json

__all__ = ["explain_command", "register"]


def register(sub: Any) -> None:
    """Add ``explain`` to an argparse subparsers object."""
    from soie.readings import TEN_MS_READINGS as READINGS

    p = sub.add_parser(
        "explain",
        help="fit the unstated settings to the four printed human-robot stiffnesses",
        description=(
            "Fits the settings the paper leaves open (R, Q, rho, the coupling, the robot's "
            "inertia, the motor noise, the horizon, the haptic means) to the four printed "
            "human-robot stiffnesses under each reading, reports residuals, identifiability, "
            "profiles and whether an exact fit exists, shows what the model fixes whatever "
            "the settings, and judges the paper's other claims under the fitted settings "
            "beside the Table I run. The fitted set is labelled 'fitted-paper' and is never "
            "a default. Writes explain.json, explain.md, fitted_paper.json and "
            "explain_<reading>.png (profiles and ratio sweeps) to DIR."
        ),
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--reading",
        nargs="+",
        choices=list(READINGS),
        default=None,
        metavar="NAME",
        help=f"model readings (default: all of {', '.join(READINGS)})",
    )
    p.add_argument(
        "--free",
        default=None,
        metavar="NAMES",
        help="comma-separated free settings (default: the best-identified, chosen per reading)",
    )
    p.add_argument(
        "--fixed",
        default=None,
        metavar="NAME=VALUE,...",
        help="settings held at other values than Table I's (e.g. haptic_sharp_deg=6.62)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="fewer starts, a small swarm, short profiles, no four-setting fit",
    )
    p.add_argument(
        "--settings",
        type=Path,
        default=None,
        metavar="JSON",
        help="a fitted_paper.json: judge its held-out claims without refitting",
    )
    p.add_argument("--seed", type=nonneg_int, default=0, metavar="N", help="seed (default 0)")
    p.add_argument(
        "--no-figure", action="store_true", help="skip explain_<reading>.png (matplotlib)"
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(handler=explain_command)


def _parse_fixed(text: str | None) -> dict[str, float]:
    """``NAME=VALUE,...`` as a dict of settings; bad input raises InputError."""
    import math

    from soie.experiments.explain_model import SETTINGS

    out: dict[str, float] = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or name not in SETTINGS:
            raise InputError(
                f"--fixed wants NAME=VALUE with NAME one of {', '.join(SETTINGS)}, got {item!r}"
            )
        try:
            v = float(value)
        except ValueError:
            raise InputError(f"--fixed {name}: {value!r} is not a number") from None
        s = SETTINGS[name]
        if not math.isfinite(v) or not s.low <= v <= s.high:
            raise InputError(f"--fixed {name} = {value} is outside its box [{s.low:g}, {s.high:g}]")
        out[name] = v
    return out


def _say(label: str) -> None:
    sys.stderr.write(f"  {label}\n")


def explain_command(args: argparse.Namespace) -> int:
    """Handler of ``soie explain``."""
    from soie._io import write_figure
    from soie.experiments.explain_model import check_free
    from soie.figures.explain import explain_figure
    from soie.report.explain import run_explain

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder: give a folder path")
    if args.settings is not None:
        return _from_settings(args, out)
    free = None if args.free is None else check_free(args.free)
    fixed = _parse_fixed(args.fixed)
    both = sorted(set(fixed) & set(free or ()))
    if both:
        raise InputError(f"{', '.join(both)} cannot be both free and fixed")
    result = run_explain(
        reading_names=args.reading,
        free=free,
        fixed=fixed,
        quick=args.quick,
        seed=args.seed,
        progress=None if args.json else _say,
    )
    result.save(out)
    payload = result.to_json()
    for name, detail in payload["details"].items() if not args.no_figure else ():
        write_figure(explain_figure(detail, name), out / f"explain_{name}.png")
    if args.json:
        print_json(payload)
        return 0
    lines = []
    for name, d in payload["details"].items():
        f = d["fit"]
        fitted = ", ".join(f"{k} = {v:.4g}" for k, v in f["fitted"].items())
        res = ", ".join(f"{c} {v:+.3g}" for c, v in f["residuals"]["Nm_per_rad"].items())
        lines.append(f"{name}: {fitted}; residuals {res} Nm/rad; exact fit {f['exact_fit']}")
        lines.append(f"  {d['fitted_paper']['held_out_score']}")
    lines.append(f"wrote {out / 'explain.json'} and explain.md ({payload['label']})")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def _from_settings(args: argparse.Namespace, out: Path) -> int:
    """``--settings``: a saved fitted-paper set's residuals and held-out claims."""
    from soie._io import atomic_write_json
    from soie.report.explain import evaluate_fitted, read_fitted

    if args.free is not None or args.fixed is not None:
        raise InputError("--settings gives the free and fixed settings itself: drop --free/--fixed")
    sets = read_fitted(args.settings)
    if args.reading:
        missing = [r for r in args.reading if r not in sets]
        if missing:
            raise InputError(f"{args.settings} has no set for {', '.join(missing)}")
        sets = {r: sets[r] for r in args.reading}
    payload = evaluate_fitted(sets, quick=args.quick, seed=args.seed)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "explain_settings.json", payload)
    if args.json:
        print_json(payload)
        return 0
    lines = []
    for r in payload["readings"]:
        sc = payload["held_out"][r]["score"]
        lines.append(
            f"{r}: max |residual| {payload['residuals'][r]['max_abs_Nm_per_rad']:.3g} Nm/rad; "
            f"held out {sc['fitted']['held']}/{sc['fitted']['judged']} "
            f"(Table I {sc['table_i']['held']}/{sc['table_i']['judged']})"
        )
    lines.append(f"wrote {out / 'explain_settings.json'} ({payload['label']})")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0
