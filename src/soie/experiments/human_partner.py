"""The human partner of the robot in the two-agent (``dyad``) model of the human-robot experiment.

The ``dyad`` reading (:mod:`soie.readings`) models the robot's partner, and by default that
partner is a copy of the robot: no wrist, the robot's effort weight, the robot's motor
noise. In the human-robot experiment the partner is a human, and the simulated participant
(:class:`soie.sim.human.WristParams`) has a relaxed wrist. :class:`HumanPartner` models
the human as the participant is modelled, every value from Table I or SPEC:

- the plant: handle with wrist inertia 0.008 kg m^2 (Table I), the relaxed wrist's
  stiffness 1.28 Nm/rad and viscosity 0.064 Nm s/rad (Table I, commented rows; SPEC §2b);
- the effort weight R = 4.02 (Table I, the human's fitted R);
- the motor noise sigma_zeta = 0.2395 Nm: Table I's commented trajectory-noise covariance
  read as the relaxed hand's disturbance (:data:`soie.readings.DEFAULT_MOTOR_STD_NM`,
  SPEC §2b): the one motor noise the project states for a human hand;
- its sensing: the condition's human bias (SN / NN: noisy 3.67 deg, SS / NS: sharp 2.56 deg,
  :data:`soie.params.HUMAN_ROBOT_CONDITIONS`) with Table I's std 0.05 deg; the haptic
  channel keeps Table I's sigma_mu 0.05 deg, and the sides are the plant's (same sign).

:func:`partner_fixed_point` gives the two-agent fixed point of the robot and this human in
one condition, with both lambdas, and flags it **degenerate** when the partner's lambda is
at a bound of the search (it free-rides, or is pinned at the ceiling) or the pair is
undamped (neither agent's impedance nor the wrist damps it). The claims that read a
degenerate fixed point's stiffness are ``unresolved`` (:mod:`soie.report.claims`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from soie.equilibrium import fixed_points
from soie.experiments.human_robot_sim import HumanRobotSettings
from soie.joint import Dyad
from soie.model import DEG_PER_RAD
from soie.params import HUMAN_ROBOT_CONDITIONS, AgentParams, SOIEParams, paper_defaults
from soie.readings import (
    DEFAULT_MOTOR_STD_NM,
    DYAD_HAPTIC_STD_DEG,
    WRIST_DAMPING_NMS_PER_RAD,
    WRIST_STIFFNESS_NM_PER_RAD,
)
from soie.sampled import ROBOT_ROBOT_SPRING_NM_PER_RAD, SampledModel
from soie.sampled_equilibrium import sampled_equilibria

__all__ = [
    "HumanPartner",
    "PartnerFixedPoint",
    "partner_fixed_point",
    "sampled_model",
    "sampled_partner_point",
]


@dataclass(frozen=True)
class HumanPartner:
    """The human as the robot's modelled partner (values: Table I and SPEC §2b).

    :meth:`dyad` is the partner of the ``dyad`` reading, :meth:`sampled` that of the
    ``sampled`` reading (the same human, its noises held per control period).

    Attributes
    ----------
    inertia_kgm2 : float
        Handle with the wrist, kg m^2. Table I: 0.008.
    wrist_stiffness_Nm_per_rad, wrist_damping_Nms_per_rad : float
        The relaxed wrist, Nm/rad and Nm s/rad. Table I (commented rows): 1.28, 0.064.
    effort_weight : float
        R, the weight of the human's lambda^2 per step, dimensionless. Table I: 4.02.
    motor_std_Nm : float
        Motor noise std per 10 ms model step, Nm:
        :data:`soie.readings.DEFAULT_MOTOR_STD_NM` (0.2395 Nm).
    sensing_std_deg : float
        Std of the human's visual sensing noise per sample, deg. Table I: 0.05.
    haptic_std_deg : float
        Std of the haptic channel noise, deg per sample. Table I: sigma_mu 0.05.
    """

    inertia_kgm2: float = 0.008
    wrist_stiffness_Nm_per_rad: float = WRIST_STIFFNESS_NM_PER_RAD
    wrist_damping_Nms_per_rad: float = WRIST_DAMPING_NMS_PER_RAD
    effort_weight: float = 4.02
    motor_std_Nm: float = DEFAULT_MOTOR_STD_NM
    sensing_std_deg: float = 0.05
    haptic_std_deg: float = DYAD_HAPTIC_STD_DEG

    def dyad(self, robot: SOIEParams) -> Dyad:
        """The two-agent problem of the robot (own) and this human (partner).

        Parameters
        ----------
        robot : SOIEParams
            The robot's model; ``noise.partner_bias_deg`` is read as the human's sensing
            bias, deg, and the human's std is ``sensing_std_deg``.

        Returns
        -------
        Dyad
            ``bias_sides="same"`` (the plant's signs).
        """
        a = robot.agent
        wrist = AgentParams(
            inertia_kgm2=self.inertia_kgm2,
            stiffness_Nm_per_rad=self.wrist_stiffness_Nm_per_rad,
            damping_Nms_per_rad=self.wrist_damping_Nms_per_rad,
            coupling_stiffness_Nm_per_rad=a.coupling_stiffness_Nm_per_rad,
            coupling_damping_Nms_per_rad=a.coupling_damping_Nms_per_rad,
            rho_s=a.rho_s,
        )
        params = robot.with_(partner_std_deg=self.sensing_std_deg)
        return Dyad.from_params(
            params,
            partner_agent=wrist,
            partner_motor_std_Nm=self.motor_std_Nm,
            partner_effort_weight=self.effort_weight,
            haptic_std_deg=self.haptic_std_deg,
            bias_sides="same",
        )

    def sampled(
        self,
        robot: SOIEParams,
        *,
        period_s: float = 0.001,
        spring_Nm_per_rad: float = ROBOT_ROBOT_SPRING_NM_PER_RAD,
        duration_s: float = 20.0,
        robot_motor_std_Nm: float | None = None,
    ) -> SampledModel:
        """The ``sampled`` reading's model of the robot (own) and this human (partner).

        Parameters
        ----------
        robot : SOIEParams
            The robot's model: its inertia, rho, sensing std, cost; ``noise.partner_bias_deg``
            is the human's sensing bias, deg.
        period_s : float
            The robot's control period, s (1 ms).
        spring_Nm_per_rad : float
            The plant's virtual spring, Nm/rad (17.2).
        duration_s : float
            The trial, s (20: the human-robot trial).
        robot_motor_std_Nm : float, optional
            The robot motor's sigma_zeta, Nm; the robot's ``noise.motor_std_Nm`` where
            positive, else :data:`soie.readings.DEFAULT_MOTOR_STD_NM` (never 0).

        Returns
        -------
        SampledModel
            The human with its wrist, effort weight and motor noise (this model's values),
            its sensing std and haptic channel noise, both noises held per control period.
        """
        base = SampledModel.robot_robot(
            robot.with_(partner_std_deg=self.sensing_std_deg),
            period_s=period_s,
            duration_s=duration_s,
            spring_Nm_per_rad=spring_Nm_per_rad,
            motor_std_Nm=robot_motor_std_Nm,
        )
        own = base.dyad.own
        wrist = replace(
            own.agent,
            inertia_kgm2=self.inertia_kgm2,
            stiffness_Nm_per_rad=self.wrist_stiffness_Nm_per_rad,
            damping_Nms_per_rad=self.wrist_damping_Nms_per_rad,
        )
        human = replace(
            base.dyad.partner,
            agent=wrist,
            motor_std_Nm=self.motor_std_Nm,
            cost=replace(own.cost, effort_weight=self.effort_weight),
        )
        dyad = replace(base.dyad, partner=human, haptic_std_deg=self.haptic_std_deg)
        return replace(base, dyad=dyad)


@dataclass(frozen=True)
class PartnerFixedPoint:
    """The fixed point of the robot and the human partner in one condition.

    Attributes
    ----------
    condition : str
        SN, SS, NS or NN.
    robot_lambda, partner_lambda : float
        Both lambdas at the fixed point, dimensionless.
    robot_stiffness_Nm_per_rad, partner_stiffness_Nm_per_rad : float
        ``lambda * 180 / pi``, Nm/rad.
    status : str
        The iteration's status ("converged", "cycle", "max_iterations").
    degenerate : bool
        The partner's lambda at a bound of the search, or the pair undamped.
    reason : str
        Why it is degenerate ("" when it is not).
    """

    condition: str
    robot_lambda: float
    partner_lambda: float
    robot_stiffness_Nm_per_rad: float
    partner_stiffness_Nm_per_rad: float
    status: str
    degenerate: bool
    reason: str


def partner_fixed_point(
    condition: str,
    *,
    robot: SOIEParams | None = None,
    partner: HumanPartner | None = None,
    biases_deg: tuple[float, float] | None = None,
) -> PartnerFixedPoint:
    """The robot's and the human's lambdas at their fixed point in one human-robot condition.

    Parameters
    ----------
    condition : str
        A key of :data:`soie.params.HUMAN_ROBOT_CONDITIONS` (robot bias, human bias).
    robot : SOIEParams, optional
        The robot's model (paper defaults: Table I, no motor noise).
    partner : HumanPartner, optional
        The human (defaults: Table I / SPEC).
    biases_deg : (float, float), optional
        (robot bias, human bias), deg, in place of the condition's (to move a fitted bias).

    Returns
    -------
    PartnerFixedPoint
    """
    r = paper_defaults() if robot is None else robot
    h = HumanPartner() if partner is None else partner
    own, mu = HUMAN_ROBOT_CONDITIONS[condition] if biases_deg is None else biases_deg
    params = r.with_(own_bias_deg=own, partner_bias_deg=mu)
    fp = fixed_points(h.dyad(params), [own], [mu])
    lam_r, lam_h = float(fp.lam[0, 0]), float(fp.lam[0, 1])
    lo, hi = r.cost.lambda_min, r.cost.lambda_max
    # One step of the search's final grid counts as "at the bound".
    step = (hi - lo) / 100 * (2 / 20) ** 2
    reason = ""
    if lam_h <= lo + step or lam_h >= hi - step:
        reason = f"the partner's lambda {lam_h:.3g} is at a bound of [{lo:g}, {hi:g}]"
    damping = r.agent.rho_s * (lam_r + lam_h) * DEG_PER_RAD + h.wrist_damping_Nms_per_rad
    if damping <= 0:
        reason = reason or "the pair is undamped"
    return PartnerFixedPoint(
        condition=condition,
        robot_lambda=lam_r,
        partner_lambda=lam_h,
        robot_stiffness_Nm_per_rad=lam_r * DEG_PER_RAD,
        partner_stiffness_Nm_per_rad=lam_h * DEG_PER_RAD,
        status=str(fp.status[0]),
        degenerate=bool(reason) or not bool(np.all(fp.converged)),
        reason=reason or ("" if bool(np.all(fp.converged)) else f"status {fp.status[0]}"),
    )


def sampled_model(
    settings: HumanRobotSettings, partner: HumanPartner | None = None
) -> SampledModel:
    """The ``sampled`` reading's model of a human-robot run: the robot and the human partner.

    Parameters
    ----------
    settings : HumanRobotSettings
        The run: the robot's SOIE model (``soie``), its sensing std (``robot_std_deg``),
        control period (``hi5``), spring and the trial (20 s).
    partner : HumanPartner, optional
        The human (defaults: Table I / SPEC).

    Returns
    -------
    SampledModel
        :meth:`HumanPartner.sampled` of the run's robot.
    """
    h = HumanPartner() if partner is None else partner
    robot = settings.soie.with_(own_std_deg=settings.robot_std_deg)
    return h.sampled(
        robot,
        period_s=settings.hi5.control_period_s,
        spring_Nm_per_rad=settings.spring_Nm_per_rad,
        duration_s=settings.target.duration_s,
    )


def sampled_partner_point(
    condition: str, settings: HumanRobotSettings, partner: HumanPartner | None = None
) -> PartnerFixedPoint:
    """The robot's and the human's lambdas at the sampled reading's fixed point.

    Parameters
    ----------
    condition : str
        A key of :data:`soie.params.HUMAN_ROBOT_CONDITIONS` (robot bias, human bias).
    settings : HumanRobotSettings
        The run (:func:`sampled_model`).
    partner : HumanPartner, optional
        The human.

    Returns
    -------
    PartnerFixedPoint
        Degenerate as in :func:`partner_fixed_point`, or when another fixed point exists
        (:func:`soie.sampled_equilibrium.sampled_equilibria`, its ``reason`` says so).
    """
    model = sampled_model(settings, partner)
    own, mu = HUMAN_ROBOT_CONDITIONS[condition]
    eq = sampled_equilibria(model, [own], [mu])
    lam_r, lam_h = float(eq.lam[0, 0]), float(eq.lam[0, 1])
    c = model.dyad.own.cost
    step = (c.lambda_max - c.lambda_min) / 100 * (2 / 20) ** 2
    reason = ""
    if lam_h <= c.lambda_min + step or lam_h >= c.lambda_max - step:
        reason = (
            f"the partner's lambda {lam_h:.3g} is at a bound of "
            f"[{c.lambda_min:g}, {c.lambda_max:g}]"
        )
    if eq.several[0]:
        o = eq.other[0]
        reason = reason or f"another fixed point ({o[0]:.3g}, {o[1]:.3g}) exists"
    if eq.status[0] != "converged":
        reason = reason or f"status {eq.status[0]}"
    return PartnerFixedPoint(
        condition=condition,
        robot_lambda=lam_r,
        partner_lambda=lam_h,
        robot_stiffness_Nm_per_rad=lam_r * DEG_PER_RAD,
        partner_stiffness_Nm_per_rad=lam_h * DEG_PER_RAD,
        status=str(eq.status[0]),
        degenerate=bool(reason),
        reason=reason,
    )
