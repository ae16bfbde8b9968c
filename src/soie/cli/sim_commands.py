"""``soie robot-robot`` (the simulated robot-robot experiment) and ``soie rt`` (a 1 kHz loop)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from soie._errors import InputError
from soie.cli._flags import add_reading_flag, nonneg_int, print_json, reading_from_args
from soie.readings import DEFAULT_MOTOR_STD_NM

__all__ = ["register", "robot_robot_command", "rt_command", "rt_settings"]


def register(subparsers: Any) -> None:
    """Add ``robot-robot`` and ``rt`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "robot-robot",
        help="simulate the robot-robot experiment (Fig. 2): 8 x 8 noise conditions x 3 controllers",
        description=(
            "Two simulated Hi5 handles on a 17.2 Nm/rad spring track the multisine target with "
            "SOIE, constant high and constant low impedance (the max / min of the same "
            "reading's map). By default a relaxed hand sits in handle 2 and each motor has "
            "sigma_zeta = 0.2395 Nm of torque noise per 1 ms (docs/readings.md); "
            "--no-hand --motor-std 0 is the setup without a disturbance. Writes "
            "trials.parquet, timeseries.parquet, summary.json and the Fig. 2 A-E panels to DIR."
        ),
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--seed", type=nonneg_int, default=0, metavar="N", help="root seed (default 0)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="biases 0, 3, 7 deg only (27 trials instead of 192), same code path",
    )
    add_reading_flag(p)
    p.add_argument(
        "--no-hand",
        dest="hand",
        action="store_false",
        help="no relaxed hand in handle 2 (default: a hand, 1.28 Nm/rad, 0.064 Nm s/rad)",
    )
    p.add_argument(
        "--motor-std",
        type=float,
        default=DEFAULT_MOTOR_STD_NM,
        metavar="NM",
        help="motor noise sigma_zeta per 1 ms control period, Nm, in the plant and the "
        "map's model (default %(default).4g: Table I's commented Sigma_zeta through the "
        "relaxed wrist; 0 for none)",
    )
    p.add_argument(
        "--sensing-std",
        type=float,
        default=None,
        metavar="DEG",
        help="the robots' position sensing noise std per control sample, deg (default 0.05, "
        "or the rig's own_std_deg)",
    )
    p.add_argument(
        "--rig",
        type=Path,
        default=None,
        metavar="FILE",
        help="a rig file (soie rig init): the handles (inertia, torque limits, sensors, "
        "control period), the spring, the sensing noise std and the SOIE model's plant; "
        "flags override it",
    )
    p.add_argument("--json", action="store_true", help="print summary.json as one JSON line")
    p.set_defaults(handler=robot_robot_command)

    p = subparsers.add_parser(
        "rt",
        help="run the controller in a wall-clock 1 kHz loop against a device",
        description=(
            "Absolute 1 kHz deadlines (sleep, then spin), measured periods fed to the "
            "controller, garbage collector off during the loop. Prints cycles, late_cycles "
            "(> 0.5 ms past the deadline), period_p99_us and compute_p99_us."
        ),
    )
    p.add_argument(
        "--rig",
        type=Path,
        default=None,
        metavar="FILE",
        help="a rig file (soie rig init): udp_address, control period, noise condition and "
        "safety limits (torque limit, sensor ranges); flags override it",
    )
    p.add_argument(
        "--device",
        default=None,
        metavar="NAME",
        help="sim or udp://HOST:PORT (default sim, or the rig's udp_address)",
    )
    p.add_argument(
        "--seconds", type=float, default=5.0, metavar="S", help="duration, s (default 5)"
    )
    p.add_argument(
        "--controller",
        default="soie",
        metavar="soie|high|low",
        help="gain schedule kind (default soie)",
    )
    p.add_argument(
        "--own-bias", type=float, default=None, metavar="DEG", help="own sensing bias, deg"
    )
    p.add_argument(
        "--partner-bias", type=float, default=None, metavar="DEG", help="partner bias, deg"
    )
    p.add_argument("--seed", type=nonneg_int, default=0, metavar="N", help="device noise seed")
    p.add_argument(
        "--realtime",
        action="store_true",
        help="ask for the SCHED_FIFO real-time policy during the loop (Linux, if permitted)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON line")
    p.set_defaults(handler=rt_command)


def robot_robot_command(args: argparse.Namespace) -> int:
    """Handler of ``soie robot-robot``."""
    from soie.cli._rig_settings import robot_robot_rig_settings
    from soie.experiments.robot_robot import run_robot_robot
    from soie.figures.fig2_robot_robot import figures

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} is a file: give a folder")
    reading = reading_from_args(args)
    rig = robot_robot_rig_settings(
        args.rig,
        motor_std_Nm=args.motor_std,
        reading=reading,
        sensing_std_deg=args.sensing_std,
    )
    result = run_robot_robot(
        seed=args.seed,
        quick=args.quick,
        reading=reading,
        hand=args.hand,
        motor_std_Nm=args.motor_std,
        **rig,
    )
    result.save(out, figures=figures(result))
    s = result.summary
    if args.json:
        print_json(s)
        return 0
    hand = "hand in handle 2" if s["hand"] else "no hand"
    lines = [
        f"{s['trials']} trials -> {out}",
        f"{s['reading']} reading, {hand}, motor noise {s['motor_std_Nm']:.4g} Nm; "
        + s["constant_low_high"],
        f"{'measure':<16}{'soie':>10}{'high':>10}{'low':>10}",
    ]
    for name in ("error_rms_deg", "effort_rms_Nm", "pearson_r", "snr_db", "delay_s"):
        v = s[name]
        lines.append(
            f"{name:<16}" + "".join(f"{v.get(k, math.nan):>10.4g}" for k in ("soie", "high", "low"))
        )
    r = s["error_diff_vs_noise_diff_r"]
    lines.append(
        f"error diff vs noise diff: r = {r.get('low', math.nan):.3f} (low), "
        f"{r.get('high', math.nan):.3f} (high)"
    )
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def rt_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The device, biases, control period and safety limits of ``soie rt``: flags over ``--rig``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed ``rt`` arguments (``rig``, ``device``, ``own_bias``, ``partner_bias``).

    Returns
    -------
    dict
        ``device`` (str), ``own_bias_deg``, ``partner_bias_deg`` (deg), ``period_s`` (s),
        ``limits`` (the rig's :meth:`soie.rig.Rig.safety_limits`; None without a rig: the
        Hi5's defaults).
    """
    from soie.rig import load_rig

    rig = load_rig(args.rig) if args.rig is not None else None
    device = args.device or (rig.udp_address if rig is not None and rig.udp_address else "sim")
    own = args.own_bias if args.own_bias is not None else (rig.own_bias_deg if rig else 0.0)
    partner = (
        args.partner_bias
        if args.partner_bias is not None
        else (rig.partner_bias_deg if rig else 0.0)
    )
    return {
        "device": device,
        "own_bias_deg": float(own),
        "partner_bias_deg": float(partner),
        "period_s": rig.control_period_s if rig is not None else 0.001,
        "limits": rig.safety_limits() if rig is not None else None,
    }


def rt_command(args: argparse.Namespace) -> int:
    """Handler of ``soie rt``."""
    from soie.device import open_device_url
    from soie.device.loop import run_rt

    cfg = rt_settings(args)
    args.device, args.own_bias, args.partner_bias = (
        cfg["device"],
        cfg["own_bias_deg"],
        cfg["partner_bias_deg"],
    )

    if not (math.isfinite(args.seconds) and 0 < args.seconds <= 3600):
        raise InputError(f"--seconds must be in (0, 3600], got {args.seconds!r}")
    for flag, v in (("--own-bias", args.own_bias), ("--partner-bias", args.partner_bias)):
        if not math.isfinite(v):
            raise InputError(f"{flag} must be a finite number of degrees")
    # "sim" or udp://HOST:PORT; anything else is an InputError naming both.
    device = open_device_url(args.device, seed=args.seed, own_bias_deg=args.own_bias)
    try:
        r = run_rt(
            device=device,
            seconds=args.seconds,
            controller=args.controller,
            own_bias_deg=args.own_bias,
            partner_bias_deg=args.partner_bias,
            seed=args.seed,
            realtime=args.realtime,
            period_s=cfg["period_s"],
            limits=cfg["limits"],
        )
    finally:
        close = getattr(device, "close", None)
        if close is not None:
            close()
    d = r.to_dict()
    if args.json:
        print_json(d)
        return 0
    rows = [
        ("cycles", f"{d['cycles']}"),
        ("late_cycles", f"{d['late_cycles']} ({100 * d['late_fraction']:.3f} %)"),
        ("missed_deadlines", f"{d['missed_deadlines']}"),
        ("period_p99_us", f"{d['period_p99_us']:.1f}"),
        ("compute_p99_us", f"{d['compute_p99_us']:.1f}"),
        ("watchdog_trips", f"{d['watchdog_trips']}"),
        ("realtime", f"{d['realtime']}"),
    ]
    sys.stdout.write("\n".join(f"{k:<18}{v}" for k, v in rows) + "\n")
    return 0
