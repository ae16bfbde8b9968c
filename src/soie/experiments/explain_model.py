"""The robot's four human-robot stiffnesses as a function of the settings the paper leaves open.

The paper prints the SOIE stiffness of the robot in the four human-robot conditions (Fig. 4A:
SN 40.93, SS 29.12, NS 8.74, NN 11.20 Nm/rad). soie computes them as
:func:`soie.experiments.human_robot.robot_gains` does: lambda* of the robot's one-joint SOIE
model (or the two-agent fixed point, ``dyad``) in each condition, times 180/pi. This module
makes that computation a function of the settings that the paper does not print, or prints
in more than one way (:data:`SETTINGS`), each with the value of Table I and a box of
physically reasonable values, so that :mod:`soie.experiments.explain` can fit them.

Every box is positive, so that the fit and its identifiability work in ln(setting)
coordinates, the way ``soie fit-human`` reports them (:mod:`soie.fit.identifiability`). The
motor noise, whose row of Table I is commented out (0 in the text), starts at
:data:`MOTOR_FLOOR_NM` = 1e-3 Nm instead of 0: it changes no stiffness by more than 1e-4
Nm/rad (tested), well below the paper's 0.005 Nm/rad print precision.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie import paper
from soie._errors import InputError
from soie.equilibrium import fixed_points
from soie.experiments.human_partner import HumanPartner
from soie.model import DEG_PER_RAD, LinearAgent, NoiseModel
from soie.params import HUMAN_ROBOT_CONDITIONS, SOIEParams, paper_defaults
from soie.readings import check_reading, one_agent_noise
from soie.search import optimize_conditions

__all__ = [
    "CONDITIONS",
    "MOTOR_FLOOR_NM",
    "NOISY_ROBOT_BIAS_DEG",
    "PRINT_TOLERANCE",
    "SETTINGS",
    "TARGETS",
    "Setting",
    "apply_settings",
    "check_free",
    "model_params",
    "settings_vector",
    "stiffness",
    "stiffness_batch",
]

#: The human-robot conditions, in the order of the paper (Fig. 4A).
CONDITIONS: tuple[str, ...] = ("SN", "SS", "NS", "NN")
#: The printed SOIE stiffness per condition, Nm/rad (:data:`soie.paper.VALUES`), shape (4,).
TARGETS: NDArray[np.float64] = np.array(
    [paper.value(f"human_robot.soie_stiffness_Nm_per_rad.{c}") for c in CONDITIONS]
)
#: Half a unit of the last printed digit, Nm/rad: the precision of the printed targets, and
#: the tolerance within which a fit counts as exact (the claims' own ``Within``).
PRINT_TOLERANCE = 0.005
#: The noisy robot's own sensing bias, deg (Table I, stated): not a free setting.
NOISY_ROBOT_BIAS_DEG: float = HUMAN_ROBOT_CONDITIONS["NS"][0]
#: The smallest motor-noise std of the box, Nm (module notes).
MOTOR_FLOOR_NM = 1e-3


@dataclass(frozen=True)
class Setting:
    """One setting the paper leaves open: its field, Table I's value and its box.

    Attributes
    ----------
    name : str
        The name ``--free`` takes.
    field : str
        The :class:`~soie.params.SOIEParams` field it sets (via ``with_``), or ``""`` for
        the haptic means, which set the conditions' partner biases.
    table_i : float
        The value soie uses today (Table I / Methods; the motor floor for the motor noise).
    low, high : float
        The box of the fit, in the setting's unit; ``0 < low < high``.
    unit : str
        The unit.
    why : str
        What the paper says, or leaves open, about it.
    """

    name: str
    field: str
    table_i: float
    low: float
    high: float
    unit: str
    why: str


#: The settings, by name, in the order of the issue.
SETTINGS: Mapping[str, Setting] = {
    s.name: s
    for s in (
        Setting(
            "effort_weight",
            "effort_weight",
            4.02,
            0.1,
            100.0,
            "",
            "R: Table I prints 4.02 (the humans' fit); the robot's R is not stated apart",
        ),
        Setting(
            "q_position",
            "q_position",
            1.0,
            0.1,
            10.0,
            "1/deg^2",
            "Q[0,0]: Table I 1; the argmin is unchanged when Q and R scale together",
        ),
        Setting(
            "q_velocity",
            "q_velocity",
            0.01,
            1e-4,
            1.0,
            "s^2/deg^2",
            "Q[1,1]: Table I 0.01",
        ),
        Setting("rho_s", "rho_s", 0.01, 1e-3, 0.1, "s", "rho of L = lambda [1, rho]: Methods 0.01"),
        Setting(
            "coupling_Nm_per_rad",
            "coupling_stiffness_Nm_per_rad",
            17.32,
            17.2,
            17.32,
            "Nm/rad",
            "H[0]: Table I 17.32, the Hi5's virtual spring 17.2 (Methods)",
        ),
        Setting(
            "inertia_kgm2",
            "inertia_kgm2",
            0.008,
            0.004,
            0.016,
            "kg m^2",
            "I: Table I's 0.008 is a handle with a wrist; a robot alone is not printed",
        ),
        Setting(
            "motor_std_Nm",
            "motor_std_Nm",
            MOTOR_FLOOR_NM,
            MOTOR_FLOOR_NM,
            0.5,
            "Nm",
            "sigma_zeta: its Table I row is commented out (0); soie's robot-robot 0.2395",
        ),
        Setting("horizon_s", "horizon_s", 20.0, 5.0, 60.0, "s", "T: not printed; soie 20 s"),
        Setting(
            "haptic_sharp_deg",
            "",
            HUMAN_ROBOT_CONDITIONS["SS"][1],
            0.5,
            10.0,
            "deg",
            "the sharp human's bias the robot assumes: Table I 2.56, commented 6.62",
        ),
        Setting(
            "haptic_noisy_deg",
            "",
            HUMAN_ROBOT_CONDITIONS["SN"][1],
            0.5,
            10.0,
            "deg",
            "the noisy human's bias the robot assumes: Table I 3.67, commented 8.63",
        ),
    )
}


def check_free(names: Sequence[str] | str) -> tuple[str, ...]:
    """Free setting names, checked: known, distinct, one to four.

    Parameters
    ----------
    names : str or sequence of str
        Names of :data:`SETTINGS`; a string is split at commas.

    Returns
    -------
    tuple of str
        The names, in the order given.
    """
    items = [n.strip() for n in names.split(",")] if isinstance(names, str) else list(names)
    items = [n for n in items if n]
    unknown = [n for n in items if n not in SETTINGS]
    if unknown:
        raise InputError(
            f"unknown setting(s) {', '.join(unknown)}: choose from {', '.join(SETTINGS)}"
        )
    if not items or len(items) > len(CONDITIONS) or len(set(items)) != len(items):
        raise InputError(
            f"give 1 to {len(CONDITIONS)} distinct free settings (four targets), got {items!r}"
        )
    return tuple(items)


def settings_vector(values: Mapping[str, float] | None = None) -> dict[str, float]:
    """Every setting's value: Table I's, with ``values`` over it.

    Parameters
    ----------
    values : mapping of str to float, optional
        Values by setting name, in the settings' units.

    Returns
    -------
    dict of str to float
        One value per name of :data:`SETTINGS`.
    """
    out = {n: s.table_i for n, s in SETTINGS.items()}
    for k, v in (values or {}).items():
        if k not in SETTINGS:
            raise InputError(f"unknown setting {k!r}: choose from {', '.join(SETTINGS)}")
        out[k] = float(v)
    return out


def apply_settings(base: SOIEParams, values: Mapping[str, float]) -> SOIEParams:
    """``base`` with the given settings applied (the others as ``base`` has them).

    Parameters
    ----------
    base : SOIEParams
        The parameters to change.
    values : mapping of str to float
        Settings by name, each in its setting's unit (``Setting.unit``); the haptic
        means are condition biases and are not applied here.

    Returns
    -------
    SOIEParams
        The horizon rounded to a whole number of steps of ``base.cost.dt_s``.
    """
    changes: dict[str, float] = {}
    for k, v in values.items():
        if k not in SETTINGS:
            raise InputError(f"unknown setting {k!r}: choose from {', '.join(SETTINGS)}")
        if SETTINGS[k].field:
            changes[SETTINGS[k].field] = float(v)
    if "horizon_s" in changes:
        dt = base.cost.dt_s
        changes["horizon_s"] = round(changes["horizon_s"] / dt) * dt
    return base.with_(**changes) if changes else base


def model_params(
    values: Mapping[str, float] | None = None, base: SOIEParams | None = None
) -> SOIEParams:
    """The robot's SOIE parameters with every setting applied (the haptic means excluded).

    Parameters
    ----------
    values : mapping of str to float, optional
        Settings by name, each in its setting's unit (Table I for the others,
        :func:`settings_vector`).
    base : SOIEParams, optional
        The parameters the settings change; :func:`soie.params.paper_defaults` by default
        (the human-robot robot's model).

    Returns
    -------
    SOIEParams
        The horizon rounded to a whole number of steps of ``dt``.
    """
    return apply_settings(paper_defaults() if base is None else base, settings_vector(values))


def _biases(v: Mapping[str, float]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Own and partner biases of the four conditions, deg, shape (4,) each."""
    sharp, noisy = v["haptic_sharp_deg"], v["haptic_noisy_deg"]
    own = np.array([0.0, 0.0, NOISY_ROBOT_BIAS_DEG, NOISY_ROBOT_BIAS_DEG])
    partner = np.array([noisy, sharp, sharp, noisy])
    return own, partner


def stiffness(
    values: Mapping[str, float] | None = None, reading: str = "paper"
) -> NDArray[np.float64]:
    """The robot's SOIE stiffness in SN, SS, NS, NN under the settings, Nm/rad.

    Parameters
    ----------
    values : mapping of str to float, optional
        Settings by name, each in its setting's unit (``Setting.unit``); Table I for
        the others.
    reading : {"paper", "plant", "dyad"}
        The model reading (:mod:`soie.readings`).

    Returns
    -------
    ndarray, shape (4,)
        lambda* 180/pi per condition, as :func:`~soie.experiments.human_robot.robot_gains`
        computes it (one batched search of the four conditions).
    """
    name = check_reading(reading)
    v = settings_vector(values)
    params = model_params(v)
    own, partner = _biases(v)
    if name == "dyad":
        # The robot's partner is the modelled human, as robot_gains has it under dyad.
        fp = fixed_points(HumanPartner().dyad(params), own, partner, grid_points=101)
        return np.asarray(fp.lam[:, 0], dtype=float) * DEG_PER_RAD
    n = params.noise
    noise = NoiseModel.create(
        own_bias_deg=own[:, None],
        own_std_deg=np.full((4, 1), n.own_std_deg),
        partner_bias_deg=partner[:, None],
        partner_std_deg=np.full((4, 1), n.partner_std_deg),
        motor_std_Nm=np.full((4, 1), n.motor_std_Nm),
    )
    r = optimize_conditions(
        LinearAgent.from_params(params.agent), one_agent_noise(noise, name), params.cost
    )
    return np.asarray(r.lam, dtype=float) * DEG_PER_RAD


def stiffness_batch(
    thetas: ArrayLike,
    free: Sequence[str],
    reading: str = "paper",
    fixed: Mapping[str, float] | None = None,
) -> NDArray[np.float64]:
    """:func:`stiffness` for a batch of values of the free settings.

    Parameters
    ----------
    thetas : array_like, shape (P, k)
        Values of the ``k`` free settings, in their units.
    free : sequence of str, length k
        The free settings' names.
    reading : str
        The model reading.
    fixed : mapping of str to float, optional
        Values of other settings, each in its setting's unit (Table I for the rest).

    Returns
    -------
    ndarray, shape (P, 4)
        Stiffness per row and condition, Nm/rad; a row soie's parameters reject (outside the
        checked ranges) is NaN.
    """
    t = np.atleast_2d(np.asarray(thetas, dtype=float))
    names = tuple(free)
    if t.shape[1] != len(names):
        raise InputError(f"thetas has {t.shape[1]} columns for {len(names)} free settings")
    out = np.full((t.shape[0], len(CONDITIONS)), math.nan)
    base = dict(fixed or {})
    for i, row in enumerate(t):
        try:
            out[i] = stiffness({**base, **dict(zip(names, row, strict=True))}, reading)
        except InputError:
            continue
    return out
