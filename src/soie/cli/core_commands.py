"""``soie optimize``, ``soie map`` and ``soie bench``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from soie.cli._flags import (
    add_model_flags,
    add_period_flag,
    add_reading_flag,
    params_from_args,
    print_json,
    reading_from_args,
    sampled_from_args,
)

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the core subcommands to an argparse subparsers object."""
    p = sub.add_parser("optimize", help="optimal impedance lambda* for one noise condition")
    add_model_flags(p)
    add_reading_flag(p)
    add_period_flag(p)
    p.set_defaults(handler=_optimize)

    p = sub.add_parser("map", help="impedance map over own x partner biases (Fig. 2A)")
    p.add_argument(
        "--own-bias",
        required=True,
        metavar="START:STOP:COUNT",
        help="own bias grid, deg (e.g. 0:7:8)",
    )
    p.add_argument(
        "--partner-bias",
        required=True,
        metavar="START:STOP:COUNT",
        help="partner bias grid, deg (e.g. 0:7:8)",
    )
    add_model_flags(p, biases=False)
    add_reading_flag(p)
    add_period_flag(p)
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="write impedance_map.{csv,parquet,json,png} here",
    )
    p.set_defaults(handler=_map)

    p = sub.add_parser("bench", help="speed and memory benchmarks")
    p.add_argument(
        "--suite",
        default="core",
        metavar="core|sim|beyond|lab",
        help="which suite (default %(default)s)",
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=None,
        metavar="N",
        help="repetitions for the medians (default: per benchmark)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON line")
    p.set_defaults(handler=_bench)


def _method(args: argparse.Namespace) -> Any:
    """The cost method the method flags name (exact, or Monte Carlo with its paths and seed)."""
    from soie.methods import method_from_name

    return method_from_name(
        args.method,
        paths=args.paths,
        seed=args.seed,
        workers=args.workers,
        scheduler=args.scheduler,
    )


def _optimize(args: argparse.Namespace) -> int:
    from soie.optimize import optimal_impedance

    params = params_from_args(args)
    method = _method(args)
    reading = reading_from_args(args)
    sampled = sampled_from_args(args, params) if reading == "sampled" else None
    r = optimal_impedance(params, reading=reading, method=method, sampled=sampled)
    out = r.to_dict()
    out.update(
        own_bias_deg=params.noise.own_bias_deg, partner_bias_deg=params.noise.partner_bias_deg
    )
    if args.method == "montecarlo":
        out.update(paths=args.paths, seed=args.seed)
    if args.json:
        print_json(out)
    else:
        bound = " (on a bound)" if r.at_bound else ""
        print(f"lambda* = {r.lambda_:.6f}{bound}")
        print(
            f"stiffness = {r.stiffness_Nm_per_rad:.4f} Nm/rad, "
            f"damping = {r.damping_Nms_per_rad:.5f} Nms/rad"
        )
        se = f" ± {r.cost_se:.3g}" if r.cost_se else ""
        print(f"cost = {r.cost:.6g}{se}  [{r.method}, {r.reading} reading]")
        if r.partner_lambda is not None:
            print(f"partner lambda = {r.partner_lambda:.6f} (fixed point: {r.status})")
    return 0


def _map(args: argparse.Namespace) -> int:
    from soie.impedance_map import impedance_map, parse_range

    own = parse_range(args.own_bias, "--own-bias")
    partner = parse_range(args.partner_bias, "--partner-bias")
    params = params_from_args(args)
    method = _method(args)
    reading = reading_from_args(args)
    m = impedance_map(
        own,
        partner,
        params,
        reading=reading,
        sampled=sampled_from_args(args, params) if reading == "sampled" else None,
        method=method,
        workers=args.workers,
        scheduler=args.scheduler,
    )
    if args.out is not None:
        m.save(args.out)
    if args.json:
        print_json(m.to_dict())
    else:
        import numpy as np

        with np.printoptions(precision=2, suppress=True, linewidth=160):
            print(
                f"stiffness (Nm/rad, {m.reading} reading): rows own bias",
                own.tolist(),
                "columns partner bias",
                partner.tolist(),
            )
            print(m.stiffness_Nm_per_rad)
        eff = m.effect_sizes()
        print(
            f"own-noise effect {eff['own_effect_Nm_per_rad']:+.2f} Nm/rad, "
            f"partner-noise effect {eff['partner_effect_Nm_per_rad']:+.2f} Nm/rad"
        )
        if args.out is not None:
            print(f"wrote {args.out}/impedance_map.{{csv,parquet,json,png}}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from soie.bench import run_suite

    result = run_suite(args.suite, repeat=args.repeat)
    if args.json:
        print_json(result)
    else:
        for k, v in result.items():
            print(f"{k:32s} {v}")
    return 0
