"""Flags shared by the commands that take a model (optimize, map, two-agent, schedule …)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from soie._errors import InputError
from soie._io import jsonable
from soie.params import AgentParams, CostParams, NoiseParams, SOIEParams

__all__ = [
    "add_executor_flags",
    "add_model_flags",
    "add_reading_flag",
    "nonneg_int",
    "params_from_args",
    "positive_int",
    "print_json",
]

_D_AGENT = AgentParams()
_D_NOISE = NoiseParams()
_D_COST = CostParams()


def nonneg_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return v


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    v = nonneg_int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return v


def add_model_flags(p: argparse.ArgumentParser, *, biases: bool = True) -> None:
    """The model flags of ``soie optimize`` (biases optional: ``soie map`` takes ranges)."""
    g = p.add_argument_group("noise condition (position components; velocity components are 0)")
    if biases:
        g.add_argument(
            "--own-bias",
            type=float,
            default=_D_NOISE.own_bias_deg,
            metavar="DEG",
            help="own sensing bias delta_nu, deg (default %(default)s)",
        )
        g.add_argument(
            "--partner-bias",
            type=float,
            default=_D_NOISE.partner_bias_deg,
            metavar="DEG",
            help="haptic (partner) bias delta_mu, deg (default %(default)s)",
        )
    g.add_argument(
        "--own-std",
        type=float,
        default=_D_NOISE.own_std_deg,
        metavar="DEG",
        help="own sensing std sigma_nu per sample, deg (default %(default)s)",
    )
    g.add_argument(
        "--partner-std",
        type=float,
        default=_D_NOISE.partner_std_deg,
        metavar="DEG",
        help="haptic std sigma_mu per sample, deg (default %(default)s)",
    )
    g.add_argument(
        "--motor-std",
        type=float,
        default=_D_NOISE.motor_std_Nm,
        metavar="NM",
        help="motor noise std sigma_zeta, Nm (default %(default)s)",
    )
    a = p.add_argument_group("plant and connection (Table I)")
    a.add_argument(
        "--inertia",
        type=float,
        default=_D_AGENT.inertia_kgm2,
        metavar="KGM2",
        help="inertia I, kg m^2 (default %(default)s)",
    )
    a.add_argument(
        "--coupling-stiffness",
        type=float,
        default=_D_AGENT.coupling_stiffness_Nm_per_rad,
        metavar="NM_PER_RAD",
        help="connection stiffness H_k (default %(default)s)",
    )
    a.add_argument(
        "--coupling-damping",
        type=float,
        default=_D_AGENT.coupling_damping_Nms_per_rad,
        metavar="NMS_PER_RAD",
        help="connection viscosity H_d (default %(default)s)",
    )
    a.add_argument(
        "--stiffness",
        type=float,
        default=_D_AGENT.stiffness_Nm_per_rad,
        metavar="NM_PER_RAD",
        help="intrinsic stiffness K of the agent (default %(default)s)",
    )
    a.add_argument(
        "--damping",
        type=float,
        default=_D_AGENT.damping_Nms_per_rad,
        metavar="NMS_PER_RAD",
        help="intrinsic viscosity D of the agent (default %(default)s)",
    )
    a.add_argument(
        "--rho",
        type=float,
        default=_D_AGENT.rho_s,
        metavar="S",
        help="control viscosity/stiffness ratio, s (default %(default)s)",
    )
    c = p.add_argument_group("cost")
    c.add_argument(
        "--effort-weight",
        type=float,
        default=_D_COST.effort_weight,
        metavar="R",
        help="effort weight R (default %(default)s)",
    )
    c.add_argument(
        "--horizon",
        type=float,
        default=_D_COST.horizon_s,
        metavar="S",
        help="horizon T, s (default %(default)s)",
    )
    c.add_argument(
        "--dt",
        type=float,
        default=_D_COST.dt_s,
        metavar="S",
        help="step of the cost sum and noise samples, s (default %(default)s)",
    )
    m = p.add_argument_group("method")
    m.add_argument(
        "--method",
        default="exact",
        metavar="exact|montecarlo",
        help="exact moments or the paper's Monte Carlo (default %(default)s)",
    )
    m.add_argument(
        "--paths",
        type=int,
        default=500,
        metavar="M",
        help="Monte Carlo sample paths (default %(default)s)",
    )
    m.add_argument(
        "--seed",
        type=nonneg_int,
        default=0,
        metavar="N",
        help="Monte Carlo seed (default %(default)s)",
    )
    add_executor_flags(m)
    p.add_argument("--json", action="store_true", help="print one JSON object")


def add_executor_flags(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--workers N`` and ``--scheduler ADDRESS``: where independent tasks run."""
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="N",
        help="local processes for independent tasks (default 1)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="a running dask.distributed scheduler, e.g. tcp://127.0.0.1:8786",
    )


def params_from_args(args: argparse.Namespace) -> SOIEParams:
    """Build (and so validate) the parameters from the parsed model flags."""
    noise: dict[str, Any] = dict(
        own_std_deg=args.own_std, partner_std_deg=args.partner_std, motor_std_Nm=args.motor_std
    )
    if hasattr(args, "own_bias") and isinstance(args.own_bias, float):
        noise["own_bias_deg"] = args.own_bias
        noise["partner_bias_deg"] = args.partner_bias
    return SOIEParams(
        agent=AgentParams(
            inertia_kgm2=args.inertia,
            stiffness_Nm_per_rad=args.stiffness,
            damping_Nms_per_rad=args.damping,
            coupling_stiffness_Nm_per_rad=args.coupling_stiffness,
            coupling_damping_Nms_per_rad=args.coupling_damping,
            rho_s=args.rho,
        ),
        noise=NoiseParams(**noise),
        cost=CostParams(effort_weight=args.effort_weight, horizon_s=args.horizon, dt_s=args.dt),
    )


def print_json(obj: Any) -> None:
    """One JSON object on one line of stdout (NaN and inf as null)."""
    try:
        text = json.dumps(jsonable(obj), allow_nan=False)
    except ValueError as exc:  # pragma: no cover - jsonable removes non-finite floats
        raise InputError(f"result is not representable as JSON: {exc}") from None
    sys.stdout.write(text + "\n")


def add_reading_flag(p: argparse.ArgumentParser, *, default: str = "paper") -> None:
    """``--reading NAME``: which model picks lambda (:mod:`soie.readings`)."""
    from soie.readings import READINGS

    p.add_argument(
        "--reading",
        default=default,
        choices=READINGS,
        metavar="|".join(READINGS),
        help="which model picks lambda: paper (eq_mean as written), plant (the plant's "
        "signs) or dyad (two-agent fixed point) (default %(default)s); see docs/readings.md",
    )
