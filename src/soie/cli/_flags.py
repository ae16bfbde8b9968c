"""Flags shared by the commands that take a model (optimize, map, two-agent, schedule …)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from soie._errors import InputError
from soie._io import jsonable
from soie.params import AgentParams, CostParams, NoiseParams, SOIEParams
from soie.rig import load_rig

__all__ = [
    "add_executor_flags",
    "add_jobs_flag",
    "add_model_flags",
    "add_period_flag",
    "add_reading_flag",
    "nonneg_int",
    "params_from_args",
    "positive_int",
    "print_json",
    "ranged_float",
    "reading_from_args",
    "sampled_from_args",
]

_D_AGENT = AgentParams()
_D_NOISE = NoiseParams()
_D_COST = CostParams()

#: Model flag (argparse dest) -> the SOIEParams field it sets. Every one defaults to None, so
#: that a flag given on the command line is told from one left out (which takes the value
#: of --rig FILE, or the paper's default).
_MODEL_FLAGS = {
    "own_std": "own_std_deg",
    "partner_std": "partner_std_deg",
    "motor_std": "motor_std_Nm",
    "inertia": "inertia_kgm2",
    "stiffness": "stiffness_Nm_per_rad",
    "damping": "damping_Nms_per_rad",
    "coupling_stiffness": "coupling_stiffness_Nm_per_rad",
    "coupling_damping": "coupling_damping_Nms_per_rad",
    "rho": "rho_s",
    "effort_weight": "effort_weight",
    "horizon": "horizon_s",
    "dt": "dt_s",
}
_BIAS_FLAGS = {"own_bias": "own_bias_deg", "partner_bias": "partner_bias_deg"}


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


def port_number(text: str) -> int:
    """argparse type: a TCP/UDP port, 0..65535 (0: any free one)."""
    v = nonneg_int(text)
    if v > 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port: give 0..65535")
    return v


class ranged_float:
    """argparse type: a finite float in a physical range, refused before any arithmetic.

    argparse turns the ``ArgumentTypeError`` into one line that names the flag
    (``soie: error: argument --initial-error: ...``) and exit status 2.

    Parameters
    ----------
    low, high : float
        The range, in the flag's units.
    unit : str
        The unit, for the message.
    low_open, high_open : bool
        Whether ``low`` (``high``) itself is refused.
    """

    def __init__(
        self,
        low: float,
        high: float,
        unit: str = "",
        *,
        low_open: bool = False,
        high_open: bool = False,
    ) -> None:
        self.low, self.high, self.unit = float(low), float(high), unit
        self.low_open, self.high_open = low_open, high_open
        self.__name__ = "float"  # argparse's name for the type in its messages

    @property
    def text(self) -> str:
        """The range as a person writes it, e.g. ``[-180, 180] deg`` or ``(0, 1]``."""
        lo = "(" if self.low_open else "["
        hi = ")" if self.high_open else "]"
        unit = f" {self.unit}" if self.unit else ""
        return f"{lo}{self.low:g}, {self.high:g}{hi}{unit}"

    def __call__(self, text: str) -> float:
        """Parse ``text``; ``ArgumentTypeError`` when it is not a number in the range."""
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        below = v <= self.low if self.low_open else v < self.low
        above = v >= self.high if self.high_open else v > self.high
        if not math.isfinite(v) or below or above:
            raise argparse.ArgumentTypeError(
                f"{text} is outside {self.text}: give a finite value in that range"
            )
        return v

    def __repr__(self) -> str:
        return f"ranged_float({self.text})"


def add_model_flags(p: argparse.ArgumentParser, *, biases: bool = True) -> None:
    """The model flags of ``soie optimize`` (biases optional: ``soie map`` takes ranges)."""
    p.add_argument(
        "--rig",
        type=Path,
        default=None,
        metavar="FILE",
        help="a rig file (soie rig init): its plant, coupling and noise condition; "
        "the flags given here override it",
    )
    g = p.add_argument_group("noise condition (position components; velocity components are 0)")
    if biases:
        g.add_argument(
            "--own-bias",
            type=float,
            default=None,
            metavar="DEG",
            help=f"own sensing bias delta_nu, deg (default {_D_NOISE.own_bias_deg})",
        )
        g.add_argument(
            "--partner-bias",
            type=float,
            default=None,
            metavar="DEG",
            help=f"haptic (partner) bias delta_mu, deg (default {_D_NOISE.partner_bias_deg})",
        )
    g.add_argument(
        "--own-std",
        type=float,
        default=None,
        metavar="DEG",
        help=f"own sensing std sigma_nu per sample, deg (default {_D_NOISE.own_std_deg})",
    )
    g.add_argument(
        "--partner-std",
        type=float,
        default=None,
        metavar="DEG",
        help=f"haptic std sigma_mu per sample, deg (default {_D_NOISE.partner_std_deg})",
    )
    g.add_argument(
        "--motor-std",
        type=float,
        default=None,
        metavar="NM",
        help=f"motor noise std sigma_zeta, Nm (default {_D_NOISE.motor_std_Nm})",
    )
    a = p.add_argument_group("plant and connection (Table I)")
    a.add_argument(
        "--inertia",
        type=float,
        default=None,
        metavar="KGM2",
        help=f"inertia I, kg m^2 (default {_D_AGENT.inertia_kgm2})",
    )
    a.add_argument(
        "--coupling-stiffness",
        type=float,
        default=None,
        metavar="NM_PER_RAD",
        help=f"connection stiffness H_k (default {_D_AGENT.coupling_stiffness_Nm_per_rad})",
    )
    a.add_argument(
        "--coupling-damping",
        type=float,
        default=None,
        metavar="NMS_PER_RAD",
        help=f"connection viscosity H_d (default {_D_AGENT.coupling_damping_Nms_per_rad})",
    )
    a.add_argument(
        "--stiffness",
        type=float,
        default=None,
        metavar="NM_PER_RAD",
        help=f"intrinsic stiffness K of the agent (default {_D_AGENT.stiffness_Nm_per_rad})",
    )
    a.add_argument(
        "--damping",
        type=float,
        default=None,
        metavar="NMS_PER_RAD",
        help=f"intrinsic viscosity D of the agent (default {_D_AGENT.damping_Nms_per_rad})",
    )
    a.add_argument(
        "--rho",
        type=float,
        default=None,
        metavar="S",
        help=f"control viscosity/stiffness ratio, s (default {_D_AGENT.rho_s})",
    )
    c = p.add_argument_group("cost")
    c.add_argument(
        "--effort-weight",
        type=float,
        default=None,
        metavar="R",
        help=f"effort weight R (default {_D_COST.effort_weight})",
    )
    c.add_argument(
        "--horizon",
        type=float,
        default=None,
        metavar="S",
        help=f"horizon T, s (default {_D_COST.horizon_s})",
    )
    c.add_argument(
        "--dt",
        type=float,
        default=None,
        metavar="S",
        help=f"step of the cost sum and noise samples, s (default {_D_COST.dt_s})",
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


def add_jobs_flag(p: argparse.ArgumentParser) -> None:
    """``--workers N`` for a job of independent experiments (reproduce, claims): local
    processes, by default the CPUs this process may use (:func:`soie.parallel.default_workers`).
    The results are the same bits for every N."""
    from soie.parallel import default_workers

    p.add_argument(
        "--workers",
        type=positive_int,
        default=default_workers(),
        metavar="N",
        help="local processes, this one included, for the independent experiments; the "
        "same results for any N (default: the CPUs available, here %(default)s)",
    )


def params_from_args(args: argparse.Namespace) -> SOIEParams:
    """Build (and so validate) the parameters from the parsed model flags.

    The base is ``--rig FILE`` (:meth:`soie.rig.Rig.soie_params`) when given, else the paper's
    defaults; each model flag given on the command line overrides it.
    """
    rig = getattr(args, "rig", None)
    base = load_rig(rig).soie_params() if rig is not None else SOIEParams()
    changes: dict[str, Any] = {
        name: getattr(args, dest)
        for dest, name in _MODEL_FLAGS.items()
        if getattr(args, dest, None) is not None
    }
    for dest, name in _BIAS_FLAGS.items():
        value = getattr(args, dest, None)
        if isinstance(value, float):  # soie map takes ranges (strings) here instead
            changes[name] = value
    return base.with_(**changes)


def print_json(obj: Any) -> None:
    """One JSON object on one line of stdout (NaN and inf as null)."""
    try:
        text = json.dumps(jsonable(obj), allow_nan=False)
    except ValueError as exc:  # pragma: no cover - jsonable removes non-finite floats
        raise InputError(f"result is not representable as JSON: {exc}") from None
    sys.stdout.write(text + "\n")


class _GivenReading(argparse.Action):
    """Stores ``--reading`` and notes that it was given (so a rig's ``reading`` yields)."""

    def __call__(self, parser: Any, namespace: Any, values: Any, option: Any = None) -> None:
        setattr(namespace, self.dest, values)
        namespace.reading_given = True


def add_reading_flag(p: argparse.ArgumentParser, *, default: str = "paper") -> None:
    """``--reading NAME``: which model picks lambda (:mod:`soie.readings`)."""
    from soie.readings import READINGS

    p.add_argument(
        "--reading",
        default=default,
        choices=READINGS,
        action=_GivenReading,
        metavar="|".join(READINGS),
        help="which model picks lambda: paper (eq_mean as written), plant (the plant's "
        "signs), dyad (two-agent fixed point) or sampled (the two-agent model sampled at "
        "the device's control period: the impedance for a device) (default %(default)s, or "
        "the rig's [control] reading); see docs/readings.md",
    )


def reading_from_args(args: argparse.Namespace) -> str:
    """``--reading`` when given, else the ``--rig`` file's ``[control] reading``, else the
    flag's default."""
    if getattr(args, "reading_given", False) or getattr(args, "rig", None) is None:
        return str(args.reading)
    from soie.readings import READINGS

    r = load_rig(args.rig).reading
    if r and r not in READINGS:
        raise InputError(f"{args.rig}: [control] reading {r!r}: use one of {', '.join(READINGS)}")
    return r or str(args.reading)


def add_period_flag(p: argparse.ArgumentParser) -> None:
    """``--period-ms MS``: the sampled reading's control period."""
    p.add_argument(
        "--period-ms",
        type=float,
        default=None,
        metavar="MS",
        help="sampled reading: the device's control period, ms (default 1, or the rig's "
        "control_period_s); it must divide the record's period (10 ms)",
    )


def sampled_from_args(args: argparse.Namespace, params: SOIEParams) -> Any:
    """The sampled reading's robot-robot model from the flags and ``--rig``.

    Parameters
    ----------
    args : argparse.Namespace
        ``--period-ms`` and ``--rig`` (its control and record periods and spring).
    params : SOIEParams
        The model flags' parameters (:func:`params_from_args`).

    Returns
    -------
    soie.sampled.SampledModel
        At ``--period-ms`` (else the rig's control period, else 1 ms).
    """
    from soie.sampled import ROBOT_ROBOT_SPRING_NM_PER_RAD, SampledModel

    rig = load_rig(args.rig) if getattr(args, "rig", None) is not None else None
    ms = getattr(args, "period_ms", None)
    if ms is not None and not (math.isfinite(ms) and ms > 0):
        raise InputError(f"--period-ms must be a positive number of ms, got {ms!r}")
    period = ms / 1e3 if ms is not None else (rig.control_period_s if rig else 0.001)
    return SampledModel.robot_robot(
        params,
        period_s=period,
        record_period_s=rig.record_period_s if rig else 0.01,
        spring_Nm_per_rad=rig.spring_Nm_per_rad if rig else ROBOT_ROBOT_SPRING_NM_PER_RAD,
    )
