"""``soie two-agent``, ``soie schedule`` and ``soie adapt`` (beyond the paper)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from soie._errors import InputError
from soie.cli._flags import (
    add_model_flags,
    add_reading_flag,
    params_from_args,
    positive_int,
    print_json,
    ranged_float,
)
from soie.params import RANGES

__all__ = ["register"]

#: The ranges of the command-specific float flags (those of the model flags are the
#: parameter objects' :data:`soie.params.RANGES`): applied by argparse before any arithmetic.
_ANGLE = ranged_float(*RANGES["bias_deg"], "deg")
_STD = ranged_float(*RANGES["std_deg"], "deg")
_MOTOR = ranged_float(*RANGES["motor_std_Nm"], "Nm")
_INERTIA = ranged_float(*RANGES["inertia_kgm2"], "kg m^2")
_WEIGHT = ranged_float(*RANGES["weight"])
_LAMBDA = ranged_float(*RANGES["lambda_Nm_per_deg"], "Nm/deg")
_STIFF = ranged_float(*RANGES["stiffness_Nm_per_rad"], "Nm/rad")
_SECONDS = ranged_float(*RANGES["horizon_s"], "s", low_open=True)
#: A fraction of lambda's range [0, 1] per s; 1000/s is a full swing in one 1 ms cycle.
_RATE = ranged_float(0.0, 1e3, "1/s", low_open=True)
_UNIT_OPEN = ranged_float(0.0, 1.0, low_open=True)

_TWO_AGENT_PARTNER_BIAS = (
    "two-agent reading: the partner's OWN SENSING bias (its visual noise), deg, not a haptic "
    "bias: the haptic noise is the partner's closed-loop error (default %(default)s)"
)
_TWO_AGENT_PARTNER_STD = "the partner's own sensing std per sample, deg (default %(default)s)"


def _set_help(p: argparse.ArgumentParser, option: str, text: str) -> None:
    for action in p._actions:
        if option in action.option_strings:
            action.help = text


def register(sub: Any) -> None:
    """Add the beyond-the-paper subcommands to an argparse subparsers object."""
    p = sub.add_parser(
        "two-agent",
        help="two-agent SOIE: both agents' best responses iterated to a fixed point",
        description=(
            "Both agents modelled: the joint 4-D closed loop, each agent's best response to "
            "the other's impedance, iterated (Jacobi, optional relaxation) to a fixed point. "
            "--partner-bias is the partner's own sensing bias."
        ),
    )
    add_model_flags(p)
    _set_help(p, "--partner-bias", _TWO_AGENT_PARTNER_BIAS)
    _set_help(p, "--partner-std", _TWO_AGENT_PARTNER_STD)
    g = p.add_argument_group("two agents")
    g.add_argument(
        "--haptic-std",
        type=_STD,
        default=0.05,
        metavar="DEG",
        help="haptic channel noise std on the spring, deg (default %(default)s)",
    )
    g.add_argument(
        "--bias-sides",
        default="opposite",
        choices=("opposite", "same"),
        help="partner's sensed target on the opposite side (eq_mean's reading) "
        "or the same side as the own (default %(default)s)",
    )
    g.add_argument(
        "--partner-motor-std",
        type=_MOTOR,
        default=None,
        metavar="NM",
        help="partner's motor noise std, Nm (default: --motor-std)",
    )
    g.add_argument(
        "--partner-inertia",
        type=_INERTIA,
        default=None,
        metavar="KGM2",
        help="partner's inertia, kg m^2 (default: --inertia)",
    )
    g.add_argument(
        "--partner-effort-weight",
        type=_WEIGHT,
        default=None,
        metavar="R",
        help="partner's effort weight (default: --effort-weight)",
    )
    g.add_argument(
        "--fix-partner",
        type=_LAMBDA,
        default=None,
        metavar="LAMBDA",
        help="hold the partner's lambda at this value (one best response)",
    )
    g.add_argument(
        "--relaxation",
        type=_UNIT_OPEN,
        default=1.0,
        metavar="OMEGA",
        help="lambda <- (1 - omega) lambda + omega BR(lambda), 0 < omega <= 1 "
        "(default %(default)s: plain iteration)",
    )
    g.add_argument(
        "--max-iter",
        type=positive_int,
        default=100,
        metavar="N",
        help="best-response rounds before giving up (default %(default)s)",
    )
    g.add_argument(
        "--tol",
        type=_UNIT_OPEN,
        default=1e-6,
        metavar="TOL",
        help="fixed-point tolerance on lambda (default %(default)s)",
    )
    g.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="write two_agent.json and the fixed-point map two_agent_map.png here",
    )
    g.add_argument(
        "--map-own-bias",
        default="0:7:8",
        metavar="START:STOP:COUNT",
        help="own bias grid of the map figure, deg (default %(default)s)",
    )
    g.add_argument(
        "--map-partner-bias",
        default="0:7:8",
        metavar="START:STOP:COUNT",
        help="partner sensing bias grid of the map figure, deg (default %(default)s)",
    )
    p.set_defaults(handler=_two_agent)

    p = sub.add_parser(
        "schedule",
        help="time-varying impedance lambda(t) against the constant optimum",
        description=(
            "lambda(t) piecewise linear on knots, optimised over the exact moment equations "
            "with an adjoint gradient (L-BFGS-B, bounds [0, 1]), from the constant optimum. "
            "When the optimiser does not end below the constant optimum, the constant is "
            "returned as a fallback; the output says which (JSON: improved, cost_optimised)."
        ),
    )
    add_model_flags(p)
    g = p.add_argument_group("schedule")
    g.add_argument(
        "--initial-error",
        type=_ANGLE,
        default=0.0,
        metavar="DEG",
        help="initial mean position error m0, deg (default %(default)s)",
    )
    g.add_argument(
        "--knots",
        type=positive_int,
        default=30,
        metavar="K",
        help="number of knots (default %(default)s)",
    )
    g.add_argument(
        "--spacing",
        default="cosine",
        choices=("cosine", "uniform"),
        help="knot placement (default %(default)s: denser at both ends)",
    )
    g.add_argument(
        "--maxiter",
        type=positive_int,
        default=500,
        metavar="N",
        help="L-BFGS-B iteration limit (default %(default)s)",
    )
    g.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="write schedule.json and schedule.png here",
    )
    p.set_defaults(handler=_schedule)

    p = sub.add_parser(
        "adapt",
        help="online noise estimation and impedance adaptation in the dyad simulation",
        description=(
            "The robot estimates its own and its partner's sensing bias during the trial and "
            "moves lambda through the impedance map (rate limit, hysteresis); compared with "
            "the offline SOIE optimum of the true condition on the same noise."
        ),
    )
    add_model_flags(p)
    _set_help(
        p, "--own-bias", "true own sensing bias of the adaptive robot, deg (default %(default)s)"
    )
    _set_help(
        p, "--partner-bias", "true sensing bias of the partner robot, deg (default %(default)s)"
    )
    _set_help(p, "--seed", "seed of the target phase and of all noise (default %(default)s)")
    add_reading_flag(p)
    g = p.add_argument_group("adaptation")
    g.add_argument(
        "--seconds",
        type=_SECONDS,
        default=None,
        metavar="S",
        help="trial length, s (default 20, the human-robot trial)",
    )
    g.add_argument(
        "--change-at",
        type=_SECONDS,
        default=None,
        metavar="S",
        help="the condition changes at this time, s",
    )
    g.add_argument(
        "--own-bias-after",
        type=_ANGLE,
        default=None,
        metavar="DEG",
        help="own bias after the change, deg",
    )
    g.add_argument(
        "--partner-bias-after",
        type=_ANGLE,
        default=None,
        metavar="DEG",
        help="partner bias after the change, deg",
    )
    g.add_argument(
        "--reference",
        default="start",
        choices=("start", "target"),
        help="absolute reference of the own bias: the trial starts at the centre "
        "(start), or the target generator is known (target); default %(default)s",
    )
    g.add_argument(
        "--partner-stiffness",
        type=_STIFF,
        default=None,
        metavar="NM_PER_RAD",
        help="partner's constant stiffness (default: its own offline SOIE optimum)",
    )
    g.add_argument(
        "--unknown-partner-stiffness",
        action="store_true",
        help="the estimator does not know it (stiff-partner limit)",
    )
    g.add_argument(
        "--rate-limit",
        type=_RATE,
        default=1.0,
        metavar="PER_S",
        help="largest |d lambda/dt|, 1/s (default %(default)s)",
    )
    g.add_argument(
        "--hysteresis",
        type=ranged_float(0.0, 1.0, high_open=True),
        default=0.02,
        metavar="FRACTION",
        help="relative band in which map lookups are ignored (default %(default)s)",
    )
    g.add_argument(
        "--time-constant",
        # At least one 1 kHz control period (soie.control.adaptive.MIN_TIME_CONSTANT_S).
        type=ranged_float(1e-3, RANGES["horizon_s"][1], "s"),
        default=0.25,
        metavar="S",
        help="time constant of each of the estimator's 3 low-pass stages, s (default %(default)s)",
    )
    g.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="write adapt.json and adapt.png here"
    )
    p.set_defaults(handler=_adapt)


def _exact_only(args: argparse.Namespace, command: str) -> None:
    if args.method != "exact":
        raise InputError(f"{command} uses the exact moments only: drop --method {args.method}")


def _two_agent(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from soie._io import atomic_write_json, write_figure
    from soie.equilibrium import fixed_point, fixed_point_map
    from soie.figures.beyond import fixed_point_map_figure
    from soie.impedance_map import parse_range
    from soie.joint import Dyad

    _exact_only(args, "two-agent")
    params = params_from_args(args)
    partner_agent = (
        None
        if args.partner_inertia is None
        else replace(params.agent, inertia_kgm2=args.partner_inertia)
    )
    dyad = Dyad.from_params(
        params,
        partner_agent=partner_agent,
        partner_motor_std_Nm=args.partner_motor_std,
        partner_effort_weight=args.partner_effort_weight,
        haptic_std_deg=args.haptic_std,
        bias_sides=args.bias_sides,
    )
    if args.fix_partner is not None and not (0.0 <= args.fix_partner <= params.cost.lambda_max):
        raise InputError(f"--fix-partner must be in [0, {params.cost.lambda_max:g}]")
    fp = fixed_point(
        dyad,
        fix_partner=args.fix_partner,
        relaxation=args.relaxation,
        tol=args.tol,
        max_iter=args.max_iter,
    )
    out = fp.to_dict()
    if args.out is not None:
        own = parse_range(args.map_own_bias, "--map-own-bias")
        partner = parse_range(args.map_partner_bias, "--map-partner-bias")
        fm = fixed_point_map(
            own, partner, dyad, relaxation=args.relaxation, tol=args.tol, max_iter=args.max_iter
        )
        atomic_write_json(
            Path(args.out) / "two_agent.json", {"fixed_point": out, "map": fm.to_dict()}
        )
        write_figure(fixed_point_map_figure(fm), Path(args.out) / "two_agent_map.png")
    if args.json:
        print_json(out)
    else:
        print(
            f"two-agent fixed point: {fp.status} after {fp.iterations} rounds "
            f"(residual {fp.residual:.2g}, relaxation {fp.relaxation:g})"
        )
        print(
            f"own:     lambda = {fp.lambda_self:.6f}, "
            f"stiffness = {fp.stiffness_self_Nm_per_rad:.3f} Nm/rad, cost = {fp.cost_self:.6g}"
        )
        print(
            f"partner: lambda = {fp.lambda_partner:.6f}, "
            f"stiffness = {fp.stiffness_partner_Nm_per_rad:.3f} Nm/rad, "
            f"cost = {fp.cost_partner:.6g}"
        )
        print(
            f"one-agent reading: own stiffness {out['stiffness_one_agent_Nm_per_rad']:.3f} Nm/rad"
        )
        if args.out is not None:
            print(f"wrote {args.out}/two_agent.json and two_agent_map.png")
    return 0


def _schedule(args: argparse.Namespace) -> int:
    from soie._io import atomic_write_json, write_figure
    from soie.beyond.schedule import optimal_schedule
    from soie.figures.beyond import schedule_figure

    _exact_only(args, "schedule")
    params = params_from_args(args)
    s = optimal_schedule(
        params,
        n_knots=args.knots,
        spacing=args.spacing,
        initial_error_deg=args.initial_error,
        maxiter=args.maxiter,
    )
    out = s.to_dict()
    out.update(
        own_bias_deg=params.noise.own_bias_deg, partner_bias_deg=params.noise.partner_bias_deg
    )
    if args.out is not None:
        atomic_write_json(Path(args.out) / "schedule.json", out)
        write_figure(schedule_figure(s), Path(args.out) / "schedule.png")
    if args.json:
        print_json(out)
    else:
        pct = 100 * s.reduction / s.cost_constant if s.cost_constant else 0.0
        print(f"constant optimum: lambda = {s.lambda_constant:.6f}, Jbar = {s.cost_constant:.6g}")
        print(
            f"optimiser (L-BFGS-B, {s.lambda_.size} knots, {s.spacing}): "
            f"Jbar = {s.cost_optimised:.6g}, {s.iterations} iterations, {s.solve_s:.2f} s, "
            f"{'converged' if s.success else 'not converged'} ({s.message})"
        )
        if s.improved:
            print(
                f"the optimiser improved on the constant schedule: returned Jbar = "
                f"{s.cost_time_varying:.6g} (-{pct:.3g} %)"
            )
        else:
            print(
                "the optimiser did not improve on the constant schedule: the constant optimum "
                f"is returned as a fallback (Jbar = {s.cost_time_varying:.6g})"
            )
        for name, w in s.windows().items():
            print(f"  saved in {name:6s}: error {w['error']:+.4g}, effort {w['effort']:+.4g}")
        if args.out is not None:
            print(f"wrote {args.out}/schedule.json and schedule.png")
    return 0


def _adapt(args: argparse.Namespace) -> int:
    from soie._io import atomic_write_json, write_figure
    from soie.beyond.adapt import adaptation_map, simulate_adaptation
    from soie.control.adaptive import AdaptationSettings
    from soie.figures.beyond import adaptation_figure

    _exact_only(args, "adapt")
    params = params_from_args(args)
    settings = AdaptationSettings(
        time_constant_s=args.time_constant,
        rate_limit_per_s=args.rate_limit,
        hysteresis=args.hysteresis,
        reference=args.reference,
    )
    r = simulate_adaptation(
        params.noise.own_bias_deg,
        params.noise.partner_bias_deg,
        seconds=args.seconds,
        seed=args.seed,
        params=params,
        change_at_s=args.change_at,
        own_bias_after_deg=args.own_bias_after,
        partner_bias_after_deg=args.partner_bias_after,
        settings=settings,
        partner_stiffness_Nm_per_rad=args.partner_stiffness,
        partner_stiffness_known=not args.unknown_partner_stiffness,
        impedance=None if args.reading == "paper" else adaptation_map(params, reading=args.reading),
    )
    out = r.to_dict()
    if args.out is not None:
        atomic_write_json(Path(args.out) / "adapt.json", out)
        write_figure(adaptation_figure(r), Path(args.out) / "adapt.png")
    if args.json:
        print_json(out)
    else:
        print(
            f"lambda final {r.lambda_final:.5f} vs offline {r.lambda_offline_final:.5f} "
            f"({100 * out['relative_error_final']:.2g} % off); settled in {r.settling_s:.3g} s"
        )
        if r.change_s is not None:
            print(
                f"after the change at {r.change_s:g} s: "
                f"settled in {r.settling_after_change_s:.3g} s"
            )
        print(
            f"estimates: own bias {out['own_bias_estimate_deg']:.3f} deg "
            f"(true {out['own_bias_true_deg']:g}), partner bias "
            f"{out['partner_bias_estimate_deg']:.3f} deg (true {out['partner_bias_true_deg']:g})"
        )
        print(
            f"cost: adaptive {r.cost_adaptive:.6g}, offline {r.cost_offline:.6g}, "
            f"transient {out['transient_cost']:.4g}"
        )
        if args.out is not None:
            print(f"wrote {args.out}/adapt.json and adapt.png")
    return 0
