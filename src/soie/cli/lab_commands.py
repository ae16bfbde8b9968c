"""``soie rig init | check`` and ``soie emg calibrate``: a lab's device and its recordings."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from soie.cli._flags import print_json

__all__ = ["register"]


def _channels(text: str) -> tuple[str | int, str | int]:
    """argparse type: FLEXOR,EXTENSOR channels."""
    from soie._errors import InputError
    from soie.data.streams import parse_emg_channels

    try:
        return parse_emg_channels(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def register(subparsers: Any) -> None:
    """Add ``rig`` (``init``, ``check``) and ``emg`` (``calibrate``)."""
    # Nested subcommands get the parser class of their parent (argparse's default): soie's,
    # whose usage errors are one line; soie.cli is not imported here (no import cycle).
    p = subparsers.add_parser(
        "rig",
        help="write or check a rig file (your device: plant, limits, control, noise, EMG)",
        description=(
            "A rig file describes your device in TOML, units in the key names. Commands that "
            "take the model's values accept --rig FILE (flags override it), e.g. "
            "`soie optimize --rig rig.toml --json`."
        ),
    )
    sub = p.add_subparsers(dest="rig_command", metavar="ACTION")
    sub.required = True
    i = sub.add_parser("init", help="write a commented template with the paper's Hi5 values")
    i.add_argument("--out", required=True, type=Path, metavar="FILE", help="e.g. rig.toml")
    i.add_argument("--force", action="store_true", help="replace an existing file")
    i.set_defaults(handler=_rig_init)
    c = sub.add_parser("check", help="read a rig file and print its values")
    c.add_argument("rig", type=Path, metavar="FILE", help="the rig file")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(handler=_rig_check)

    e = subparsers.add_parser(
        "emg",
        help="EMG calibration from a recording (LabRecorder XDF, CSV, Parquet)",
        description="Surface EMG of the wrist flexor and extensor, from recorded files.",
    )
    esub = e.add_subparsers(dest="emg_command", metavar="ACTION")
    esub.required = True
    k = esub.add_parser(
        "calibrate",
        help="fit tau = a u + b per muscle from a recorded calibration",
        description=(
            "Fit each muscle's tau = a u + b (flexor on the flexion holds, extensor on the "
            "extension holds) from a recording of the isometric calibration holds. An XDF "
            "file gives the holds by its hold_start/hold_end markers; a table has one row per "
            "sample with columns time_s, flexor_mV, extensor_mV and optionally direction, "
            "level_Nm (else the paper's protocol from the first row). Writes "
            "calibration.json, calibration.csv, holds.csv and calibration.png to --out."
        ),
    )
    src = k.add_mutually_exclusive_group(required=True)
    src.add_argument("--xdf", type=Path, metavar="FILE", help="a LabRecorder .xdf file")
    src.add_argument("--csv", type=Path, metavar="FILE", help="a table, one row per sample")
    src.add_argument("--parquet", type=Path, metavar="FILE", help="the same table in Parquet")
    k.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    k.add_argument(
        "--emg-stream",
        default=None,
        metavar="NAME",
        help="XDF: the EMG stream's name (default: the file's only stream of type EMG)",
    )
    k.add_argument(
        "--marker-stream",
        default=None,
        metavar="NAME",
        help="XDF: the marker stream's name (default soie-markers)",
    )
    k.add_argument(
        "--emg-channels",
        type=_channels,
        default=None,
        metavar="FLEXOR,EXTENSOR",
        help="XDF: channel labels (FCR,ECRL) or 0-based indices (default 0,1)",
    )
    k.add_argument(
        "--gap",
        type=float,
        default=0.05,
        metavar="S",
        help="samples further apart than this are a gap, s (default %(default)s)",
    )
    k.add_argument("--json", action="store_true", help="print calibration.json as one line")
    k.set_defaults(handler=_emg_calibrate)


def _rig_init(args: argparse.Namespace) -> int:
    from soie.rig import write_rig_template

    path = write_rig_template(args.out, force=args.force)
    print(f"wrote {path}: edit it, then e.g. soie optimize --rig {path} --json")
    return 0


def _rig_check(args: argparse.Namespace) -> int:
    from soie.rig import load_rig

    rig = load_rig(args.rig)
    if args.json:
        print_json(rig.to_dict())
    else:
        for key, value in rig.to_dict().items():
            print(f"{key:32s} {value}")
    return 0


def _emg_calibrate(args: argparse.Namespace) -> int:
    import math

    from soie._errors import InputError
    from soie.data.calibration import fit_holds, save_calibration
    from soie.data.streams import DEFAULT_EMG_CHANNELS, MARKER_STREAM_NAME
    from soie.data.xdf import read_emg_table, read_xdf

    if not (math.isfinite(args.gap) and args.gap > 0):
        raise InputError(f"--gap must be a time > 0 s, got {args.gap!r}")
    if args.xdf is not None:
        rec = read_xdf(
            args.xdf,
            emg_stream=args.emg_stream,
            marker_stream=args.marker_stream or MARKER_STREAM_NAME,
            channels=args.emg_channels or DEFAULT_EMG_CHANNELS,
            gap_s=args.gap,
        )
    else:
        given = [f for f in ("--emg-stream", "--marker-stream", "--emg-channels") if _set(args, f)]
        if given:
            raise InputError(f"{given[0]} is for --xdf; a table names its columns instead")
        if args.csv is not None:
            rec = read_emg_table(args.csv, kind="csv")
        else:
            rec = read_emg_table(args.parquet, kind="parquet")
    fit = fit_holds(rec, gap_s=args.gap)
    summary = save_calibration(rec, fit, args.out)
    if args.json:
        print_json(summary)
    else:
        for name, m in summary["muscles"].items():
            bound = " (a bound is active)" if m["at_bound"] else ""
            r2 = "n/a" if m["r2"] is None else f"{m['r2']:.3f}"
            print(
                f"{name:9s} tau = {m['a_Nm_per_mV']:.4g} Nm/mV * u + {m['b_Nm']:.4g} Nm"
                f"  (R^2 {r2}, {m['n_holds']} holds){bound}"
            )
        for note in summary["notes"]:
            print(f"note: {note}")
        print(f"wrote {args.out}/calibration.{{json,csv,png}} and holds.csv")
    return 0


def _set(args: argparse.Namespace, flag: str) -> bool:
    return getattr(args, flag.lstrip("-").replace("-", "_")) is not None
