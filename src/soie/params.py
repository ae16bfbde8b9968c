"""Frozen, validated parameter objects with the paper's defaults in one place.

Units are in the field names. The SOIE cost is evaluated on a state in degrees and deg/s
(SPEC §1); plant quantities are given per radian, as the paper's Table I gives them, and
converted once in :mod:`soie.model`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

from soie._errors import InputError
from soie._validate import check_fields, positive, ranged

__all__ = [
    "HI5_MAX_TORQUE_NM",
    "HI5_TORQUE_SENSOR_RANGE_NM",
    "HUMAN_ROBOT_CONDITIONS",
    "MAX_CONTROL_PERIOD_S",
    "RANGES",
    "AgentParams",
    "CostParams",
    "NoiseParams",
    "SOIEParams",
    "paper_defaults",
]


#: The Hi5 handle's limits (Methods): motor saturation, Nm; torque sensor range, Nm; and the
#: longest acceptable control period, s (twice the 1 kHz period). The one place for these
#: numbers: the safety limits, the simulated handle and the rig file default to them.
HI5_MAX_TORQUE_NM = 15.38
HI5_TORQUE_SENSOR_RANGE_NM = 11.29
MAX_CONTROL_PERIOD_S = 0.002

#: The physical ranges every parameter object enforces, (low, high) in the field's units.
#: An angle (a bias, or a sensing std) is within half a turn; the plant and the connection
#: stay within what a wrist, a handle or a robot joint can be. Far outside, the moment
#: equations overflow, and a "lambda = 0" from them would be a fake optimum.
RANGES: dict[str, tuple[float, float]] = {
    "bias_deg": (-180.0, 180.0),
    "std_deg": (0.0, 180.0),
    "motor_std_Nm": (0.0, 1e3),
    "inertia_kgm2": (1e-5, 1e3),
    "stiffness_Nm_per_rad": (0.0, 1e5),
    "damping_Nms_per_rad": (0.0, 1e4),
    "rho_s": (0.0, 10.0),
    "weight": (0.0, 1e12),
    "horizon_s": (0.0, 3600.0),
    "lambda_Nm_per_deg": (0.0, 100.0),
}

_ANGLE = ranged(*RANGES["bias_deg"], "deg")
_STD = ranged(*RANGES["std_deg"], "deg")
_STIFF = ranged(*RANGES["stiffness_Nm_per_rad"], "Nm/rad")
_DAMP = ranged(*RANGES["damping_Nms_per_rad"], "Nm s/rad")
_WEIGHT = ranged(*RANGES["weight"])
_LAMBDA = ranged(*RANGES["lambda_Nm_per_deg"], "Nm/deg")


def _HORIZON(name: str, value: float) -> float:
    return ranged(*RANGES["horizon_s"], "s")(name, positive(name, value))


@dataclass(frozen=True)
class AgentParams:
    """The plant of one agent (one joint) and its connection to the partner.

    Attributes
    ----------
    inertia_kgm2 : float
        Inertia I of the handle with the wrist, kg m^2 (= Nm s^2/rad). Table I: 0.008.
    stiffness_Nm_per_rad : float
        Linearised intrinsic stiffness K, Nm/rad. 0 for a robot; a relaxed human wrist
        may use 1.28 (commented row of Table I).
    damping_Nms_per_rad : float
        Linearised intrinsic viscosity D, Nm s/rad. 0 for a robot; a wrist 0.064.
    coupling_stiffness_Nm_per_rad : float
        Connection stiffness, the first entry of H, Nm/rad. Table I: 17.32.
    coupling_damping_Nms_per_rad : float
        Connection viscosity, the second entry of H, Nm s/rad. Table I: 0.
    rho_s : float
        Ratio of control viscosity to control stiffness, s: L = lambda [1 Nm/deg,
        rho Nm s/deg]. Methods: 0.01.
    """

    inertia_kgm2: float = 0.008
    stiffness_Nm_per_rad: float = 0.0
    damping_Nms_per_rad: float = 0.0
    coupling_stiffness_Nm_per_rad: float = 17.32
    coupling_damping_Nms_per_rad: float = 0.0
    rho_s: float = 0.01

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "inertia_kgm2": ranged(*RANGES["inertia_kgm2"], "kg m^2"),
                "stiffness_Nm_per_rad": _STIFF,
                "damping_Nms_per_rad": _DAMP,
                "coupling_stiffness_Nm_per_rad": _STIFF,
                "coupling_damping_Nms_per_rad": _DAMP,
                "rho_s": ranged(*RANGES["rho_s"], "s"),
            },
        )


@dataclass(frozen=True)
class NoiseParams:
    """One noise condition: the agent's own sensing noise, the haptic noise, motor noise.

    Biases and standard deviations are of the position component, in degrees (the
    velocity components are 0). Each is one Gaussian sample per step of ``dt_s``,
    held over the step (SPEC §2).

    Attributes
    ----------
    own_bias_deg, own_std_deg : float
        delta_nu and sigma_nu of the own position sensing noise nu, deg.
    partner_bias_deg, partner_std_deg : float
        delta_mu and sigma_mu of the haptic noise mu (the partner's error), deg.
    motor_std_Nm : float
        sigma_zeta of the zero-mean motor noise zeta, Nm.
    """

    own_bias_deg: float = 0.0
    own_std_deg: float = 0.05
    partner_bias_deg: float = 0.0
    partner_std_deg: float = 0.05
    motor_std_Nm: float = 0.0

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "own_bias_deg": _ANGLE,
                "partner_bias_deg": _ANGLE,
                "own_std_deg": _STD,
                "partner_std_deg": _STD,
                "motor_std_Nm": ranged(*RANGES["motor_std_Nm"], "Nm"),
            },
        )


@dataclass(frozen=True)
class CostParams:
    """The SOIE cost and its time grid (Methods' sum, SPEC §2).

    Attributes
    ----------
    q_position : float
        Q[0, 0], weight of the squared position error, 1/deg^2. Table I: 1.
    q_velocity : float
        Q[1, 1], weight of the squared velocity error, s^2/deg^2. Table I: 0.01.
    q_terminal_position, q_terminal_velocity : float
        Diagonal of the terminal weight Q_T (same units). Default 0.
    effort_weight : float
        R, the weight of lambda^2 per step. Table I: 4.02.
    horizon_s : float
        T, s. Default 20.
    dt_s : float
        Step of the cost sum and of the noise samples, s. Methods: 0.01 (N = 2000).
    lambda_min, lambda_max : float
        Bounds of the impedance parameter lambda (dimensionless). Methods: [0, 1].
    """

    q_position: float = 1.0
    q_velocity: float = 0.01
    q_terminal_position: float = 0.0
    q_terminal_velocity: float = 0.0
    effort_weight: float = 4.02
    horizon_s: float = 20.0
    dt_s: float = 0.01
    lambda_min: float = 0.0
    lambda_max: float = 1.0

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "q_position": _WEIGHT,
                "q_velocity": _WEIGHT,
                "q_terminal_position": _WEIGHT,
                "q_terminal_velocity": _WEIGHT,
                "effort_weight": _WEIGHT,
                "horizon_s": _HORIZON,
                "dt_s": positive,
                "lambda_min": _LAMBDA,
                "lambda_max": _LAMBDA,
            },
        )
        if self.lambda_min >= self.lambda_max:
            raise InputError(
                f"lambda_min ({self.lambda_min:g}) must be below lambda_max ({self.lambda_max:g})"
            )
        ratio = self.horizon_s / self.dt_s
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise InputError(
                f"dt ({self.dt_s:g} s) must divide the horizon ({self.horizon_s:g} s) into a "
                "whole number of steps: choose e.g. dt = 0.01 for T = 20"
            )

    @property
    def n_steps(self) -> int:
        """Number of steps N = T / dt."""
        return round(self.horizon_s / self.dt_s)


@dataclass(frozen=True)
class SOIEParams:
    """Everything the one-agent SOIE optimisation needs.

    Build it with :func:`paper_defaults` and change fields with :meth:`with_`.

    Attributes
    ----------
    agent : AgentParams
        The plant of the agent and its connection to the partner.
    noise : NoiseParams
        The noise condition (sensing, haptic and motor noise).
    cost : CostParams
        The cost weights, the horizon, the time step and the bounds of lambda.
    """

    agent: AgentParams = field(default_factory=AgentParams)
    noise: NoiseParams = field(default_factory=NoiseParams)
    cost: CostParams = field(default_factory=CostParams)

    def __post_init__(self) -> None:
        for name, kind in (("agent", AgentParams), ("noise", NoiseParams), ("cost", CostParams)):
            if not isinstance(getattr(self, name), kind):
                raise InputError(f"SOIEParams.{name} must be a {kind.__name__}")

    def with_(self, **changes: float) -> SOIEParams:
        """Return a copy with fields of the parts changed by name.

        Parameters
        ----------
        **changes : float
            New values by field name of :class:`AgentParams`, :class:`NoiseParams` or
            :class:`CostParams` (e.g. ``own_bias_deg=7.01``), in the units of the field.

        Returns
        -------
        SOIEParams
            A validated copy; an unknown name raises :class:`~soie.InputError`.

        Examples
        --------
        >>> p = paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56)
        >>> p.noise.own_bias_deg
        7.01
        """
        parts: dict[str, dict[str, float]] = {"agent": {}, "noise": {}, "cost": {}}
        names = {part: {f.name for f in fields(getattr(self, part))} for part in parts}
        for key, value in changes.items():
            for part, known in names.items():
                if key in known:
                    parts[part][key] = value
                    break
            else:
                raise InputError(
                    f"unknown parameter {key!r}: see AgentParams, NoiseParams, CostParams"
                )
        return SOIEParams(
            agent=replace(self.agent, **parts["agent"]),
            noise=replace(self.noise, **parts["noise"]),
            cost=replace(self.cost, **parts["cost"]),
        )


def paper_defaults() -> SOIEParams:
    """The defaults of Table I and the Methods (SPEC §2).

    I = 0.008 kg m^2, H = [17.32 Nm/rad, 0], K = D = 0, rho = 0.01 s, sigma_nu = sigma_mu =
    0.05 deg, biases 0, Q = diag(1, 0.01), Q_T = 0, R = 4.02, T = 20 s, dt = 0.01 s.
    """
    return SOIEParams()


#: The human-robot noise conditions as (robot own bias, human partner bias) in degrees
#: (SPEC §2): sharp robot 0, noisy robot 7.01; sharp human 2.56, noisy human 3.67.
HUMAN_ROBOT_CONDITIONS: dict[str, tuple[float, float]] = {
    "SN": (0.0, 3.67),
    "SS": (0.0, 2.56),
    "NS": (7.01, 2.56),
    "NN": (7.01, 3.67),
}
