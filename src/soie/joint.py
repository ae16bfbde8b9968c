"""The two-agent joint system: both agents modelled, the haptic noise of each is the other's error.

The paper treats the haptic noise mu as exogenous and says that "the human control can be
modelled similarly" (SPEC §3). Here both agents are modelled with the one-agent equations
of :mod:`soie.model`, in one common frame (true tracking errors, degrees):

``dz/dt  = Abar(lambda)  z  - B  L'  nu  + B  H (z~ - z) ... + B zeta``

written out for the pair, the joint state ``x = [xi, xi~, xi_dot, xi~_dot]`` (the joint
ordering of a two-joint :class:`~soie.model.LinearAgent`) obeys

``dx/dt = (A - B H_joint - B diag(lambda, lambda~) [1, rho]) x + B s``,

with ``H_joint = [[k, -k], [-k, k]]`` (and the same for the connection viscosity): the
spring pulls each agent towards the other, so agent 1's haptic input ``H (z~ - z)`` is the
partner's closed-loop error. The held torque noise per step is

``s = [-L' nu + H eps + zeta,  -L~' nu~ - H eps + zeta~]``

where nu, nu~ are the two agents' sensing noises (bias, std; one sample per step of dt,
held), zeta, zeta~ their motor noises, and eps a zero-mean *haptic channel* noise of std
sigma_mu on the spring (equal and opposite on the two agents), which keeps the paper's
Sigma_mu ("the degradation of haptic sensation with the connection compliance"). The
pair is therefore exactly a two-joint :class:`~soie.model.LinearAgent` with a
:class:`~soie.model.NoiseModel`, and the exact one-step map of :mod:`soie.moments`
(one matrix exponential of the 4-D closed loop) gives its moments.

Each agent's cost is its own Jbar (SPEC §2): its own error weighted by Q, plus
``R lambda_i^2`` per step (:func:`two_agent_costs`). The best responses of each agent to the
other and their fixed point, the two-agent SOIE, are in :mod:`soie.equilibrium`.

Sign of the partner's bias (``bias_sides``)
-------------------------------------------
In the one-agent model as eq_mean is written, own bias and haptic bias of the same sign
push the error in opposite directions: alone, an agent errs at ``-delta_nu``, and the
partner is taken to err at ``+delta_mu``. ``bias_sides="opposite"`` (the default) keeps that
reading: a partner of sensing bias delta~ errs, alone, at ``+delta~``, so it is the one-agent
haptic bias of the same number. ``"same"`` puts both sensed targets on the same side (both
err at ``-delta``). The paper does not say which; both are available.

What the paper's noise set implies
----------------------------------
With zero initial error, no motor noise and no haptic channel noise, ``lambda = lambda~ =
0`` is always an equilibrium with zero error and zero effort: in this model the sensing
bias enters only through the feedback gain, so two agents that do not feed back track
perfectly on their feedforward. An exogenous disturbance (haptic channel noise, motor
noise, an initial error) is what makes feedback, and so the game, non-trivial.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._validate import check_fields, ranged
from soie.cost import transition
from soie.model import LinearAgent, NoiseModel
from soie.moments import Moments, discrete_step, propagate
from soie.params import RANGES, AgentParams, CostParams, SOIEParams

__all__ = [
    "BIAS_SIDES",
    "Dyad",
    "DyadMember",
    "initial_moments",
    "joint_system",
    "two_agent_costs",
    "two_agent_moments",
]

#: The readings of the partner's bias sign (see the module docstring).
BIAS_SIDES = ("opposite", "same")

BiasSides = Literal["opposite", "same"]


@dataclass(frozen=True)
class DyadMember:
    """One agent of a dyad: its plant, its own sensing and motor noise, its cost.

    Attributes
    ----------
    agent : AgentParams
        Plant (inertia, intrinsic K and D) and connection; rho is the control
        viscosity/stiffness ratio. The connection and rho must agree between members.
    sensing_bias_deg : float
        Bias of the agent's own target sensing (its visual noise), deg, in the agent's own
        convention (alone, it errs at ``-sensing_bias_deg`` for the own agent; see
        ``Dyad.bias_sides`` for the partner).
    sensing_std_deg : float
        Per-sample std of that sensing, deg (>= 0).
    motor_std_Nm : float
        Motor noise std, Nm (>= 0).
    cost : CostParams
        Its SOIE cost (Q, Q_T, R, bounds of lambda). Horizon and dt must agree between
        members.
    """

    agent: AgentParams = field(default_factory=AgentParams)
    sensing_bias_deg: float = 0.0
    sensing_std_deg: float = 0.05
    motor_std_Nm: float = 0.0
    cost: CostParams = field(default_factory=CostParams)

    def __post_init__(self) -> None:
        if not isinstance(self.agent, AgentParams):
            raise InputError("DyadMember.agent must be an AgentParams")
        if not isinstance(self.cost, CostParams):
            raise InputError("DyadMember.cost must be a CostParams")
        check_fields(
            self,
            {
                "sensing_bias_deg": ranged(*RANGES["bias_deg"], "deg"),
                "sensing_std_deg": ranged(*RANGES["std_deg"], "deg"),
                "motor_std_Nm": ranged(*RANGES["motor_std_Nm"], "Nm"),
            },
            default=None,
        )


@dataclass(frozen=True)
class Dyad:
    """Two agents coupled by the connection spring: "own" (index 0) and "partner" (1).

    Attributes
    ----------
    own, partner : DyadMember
        The two agents.
    haptic_std_deg : float
        Std of the zero-mean haptic channel noise eps on the spring, deg per sample, held
        over each step (the paper's sigma_mu, Table I: 0.05).
    bias_sides : {"opposite", "same"}
        Whether the partner's sensing bias puts its sensed target on the opposite side of
        the own agent's (the reading of eq_mean, default) or on the same side.
    """

    own: DyadMember = field(default_factory=DyadMember)
    partner: DyadMember = field(default_factory=DyadMember)
    haptic_std_deg: float = 0.05
    bias_sides: BiasSides = "opposite"

    def __post_init__(self) -> None:
        for name in ("own", "partner"):
            if not isinstance(getattr(self, name), DyadMember):
                raise InputError(f"Dyad.{name} must be a DyadMember")
        check_fields(self, {"haptic_std_deg": ranged(*RANGES["std_deg"], "deg")}, default=None)
        if self.bias_sides not in BIAS_SIDES:
            raise InputError(
                f"bias_sides must be one of {', '.join(BIAS_SIDES)}, got {self.bias_sides!r}"
            )
        a, b = self.own.agent, self.partner.agent
        if (a.coupling_stiffness_Nm_per_rad, a.coupling_damping_Nms_per_rad) != (
            b.coupling_stiffness_Nm_per_rad,
            b.coupling_damping_Nms_per_rad,
        ):
            raise InputError("the two agents share one spring: give both the same connection H")
        if a.rho_s != b.rho_s:
            raise InputError("both agents must use the same viscosity/stiffness ratio rho")
        c, d = self.own.cost, self.partner.cost
        if c.n_steps != d.n_steps or c.dt_s != d.dt_s:
            raise InputError("both agents' costs must use the same horizon and dt")

    @property
    def sign(self) -> float:
        """+1 for "opposite", -1 for "same": the partner's uncoupled error is sign * delta~."""
        return 1.0 if self.bias_sides == "opposite" else -1.0

    @classmethod
    def from_params(
        cls,
        params: SOIEParams,
        *,
        partner_agent: AgentParams | None = None,
        partner_motor_std_Nm: float | None = None,
        partner_effort_weight: float | None = None,
        haptic_std_deg: float = 0.05,
        bias_sides: BiasSides = "opposite",
    ) -> Dyad:
        """The two-agent reading of one-agent parameters.

        ``params.noise.own_*`` is the own agent's sensing noise; ``params.noise.partner_bias_deg``
        and ``partner_std_deg`` are read as the **partner's own sensing** bias and std (its
        visual noise), not a haptic noise: the haptic noise is now the partner's error.
        The partner's plant, motor noise and cost are the own agent's unless given.

        Parameters
        ----------
        params : SOIEParams
            One-agent parameters.
        partner_agent : AgentParams, optional
            The partner's plant (same connection and rho).
        partner_motor_std_Nm : float, optional
            The partner's motor noise std, Nm; default ``params.noise.motor_std_Nm``.
        partner_effort_weight : float, optional
            The partner's R, the weight of its lambda^2 per step (dimensionless); default
            ``params.cost.effort_weight``.
        haptic_std_deg : float
            Haptic channel noise std, deg.
        bias_sides : {"opposite", "same"}
            See :class:`Dyad`.
        """
        n = params.noise
        own = DyadMember(
            agent=params.agent,
            sensing_bias_deg=n.own_bias_deg,
            sensing_std_deg=n.own_std_deg,
            motor_std_Nm=n.motor_std_Nm,
            cost=params.cost,
        )
        pcost = params.cost
        if partner_effort_weight is not None:
            pcost = replace(pcost, effort_weight=partner_effort_weight)
        partner = DyadMember(
            agent=params.agent if partner_agent is None else partner_agent,
            sensing_bias_deg=n.partner_bias_deg,
            sensing_std_deg=n.partner_std_deg,
            motor_std_Nm=n.motor_std_Nm if partner_motor_std_Nm is None else partner_motor_std_Nm,
            cost=pcost,
        )
        return cls(own=own, partner=partner, haptic_std_deg=haptic_std_deg, bias_sides=bias_sides)

    def one_agent_params(self, who: Literal["own", "partner"] = "own") -> SOIEParams:
        """The one-agent problem of one member, with the other's *uncoupled* error as mu.

        For the own agent: own bias delta_nu, haptic bias ``sign * delta~`` (the partner's
        error alone), haptic std ``haptic_std_deg``. For the partner, in its own frame, the
        mirror image. This is the paper's reading, for comparison.

        Parameters
        ----------
        who : {"own", "partner"}
            Which member.

        Returns
        -------
        SOIEParams
        """
        me, other = (self.own, self.partner) if who == "own" else (self.partner, self.own)
        return SOIEParams(agent=me.agent, cost=me.cost).with_(
            own_bias_deg=me.sensing_bias_deg,
            own_std_deg=me.sensing_std_deg,
            partner_bias_deg=self.sign * other.sensing_bias_deg,
            partner_std_deg=self.haptic_std_deg,
            motor_std_Nm=me.motor_std_Nm,
        )


def joint_system(
    dyad: Dyad,
    own_bias_deg: ArrayLike | None = None,
    partner_bias_deg: ArrayLike | None = None,
) -> tuple[LinearAgent, NoiseModel]:
    """The dyad as a two-joint closed loop and its held noise (joint 0 own, 1 partner).

    Parameters
    ----------
    dyad : Dyad
        The two agents.
    own_bias_deg, partner_bias_deg : array_like, optional
        Batches of sensing biases (in the members' conventions) overriding the dyad's;
        broadcast together to shape (*batch,).

    Returns
    -------
    agent : LinearAgent
        n = 2: inertia diag(I, I~), intrinsic diag(K, K~), diag(D, D~), connection
        ``[[k, -k], [-k, k]]`` (stiffness and viscosity), state ``[xi, xi~, xi_dot, xi~_dot]``
        in degrees.
    noise : NoiseModel
        Arrays of shape (*batch, 2): sensing noise of each agent in the common frame
        (partner bias times ``-dyad.sign``), motor noise of each, and the haptic channel as
        the "partner" noise of joint 0 (std sigma_mu, bias 0), which gives the torque
        ``[k eps, -k eps]``.
    """
    a, b = dyad.own.agent, dyad.partner.agent
    k, c = a.coupling_stiffness_Nm_per_rad, a.coupling_damping_Nms_per_rad
    lap = np.array([[1.0, -1.0], [-1.0, 1.0]])
    agent = LinearAgent.from_matrices(
        inertia_kgm2=np.diag([a.inertia_kgm2, b.inertia_kgm2]),
        stiffness_Nm_per_rad=np.diag([a.stiffness_Nm_per_rad, b.stiffness_Nm_per_rad]),
        damping_Nms_per_rad=np.diag([a.damping_Nms_per_rad, b.damping_Nms_per_rad]),
        coupling_stiffness_Nm_per_rad=k * lap,
        coupling_damping_Nms_per_rad=c * lap,
        rho_s=a.rho_s,
        n=2,
    )
    ob = dyad.own.sensing_bias_deg if own_bias_deg is None else own_bias_deg
    pb = dyad.partner.sensing_bias_deg if partner_bias_deg is None else partner_bias_deg
    ob_a, pb_a = np.broadcast_arrays(np.asarray(ob, dtype=float), np.asarray(pb, dtype=float))
    # In the common frame the own agent alone errs at -delta_nu; the partner at
    # sign * delta~, i.e. its sensing bias in the common frame is -sign * delta~.
    bias = np.stack([ob_a, -dyad.sign * pb_a], axis=-1)
    noise = NoiseModel.create(
        own_bias_deg=bias,
        own_std_deg=np.array([dyad.own.sensing_std_deg, dyad.partner.sensing_std_deg]),
        partner_bias_deg=np.zeros(2),
        partner_std_deg=np.array([dyad.haptic_std_deg, 0.0]),
        motor_std_Nm=np.array([dyad.own.motor_std_Nm, dyad.partner.motor_std_Nm]),
    )
    return agent, noise


def _stack_lambda(lam_own: ArrayLike, lam_partner: ArrayLike) -> NDArray[np.float64]:
    lo, lp = np.broadcast_arrays(
        np.asarray(lam_own, dtype=float), np.asarray(lam_partner, dtype=float)
    )
    lam = np.stack([lo, lp], axis=-1)
    if not np.all(np.isfinite(lam)):
        raise InputError("lambda must be finite")
    return lam


def initial_moments(
    m0: ArrayLike | None = None, P0: ArrayLike | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The dyad's initial mean and covariance, checked; zero where not given.

    Parameters
    ----------
    m0 : array_like, shape (4,), optional
        Joint initial mean, order ``[xi, xi~, xi_dot, xi~_dot]``, deg and deg/s.
    P0 : array_like, shape (4, 4), optional
        Joint initial covariance, same order and units (squared).

    Returns
    -------
    m : ndarray, shape (4,)
    P : ndarray, shape (4, 4)
    """
    d = 4
    m = np.zeros(d) if m0 is None else np.asarray(m0, dtype=float)
    P = np.zeros((d, d)) if P0 is None else np.asarray(P0, dtype=float)
    if m.shape != (d,) or P.shape != (d, d):
        raise InputError(
            f"initial mean and covariance of the dyad must have shapes ({d},) and ({d}, {d}) "
            "(order [xi, xi~, xi_dot, xi~_dot], deg)"
        )
    return m, P


def _member_weights(
    cost: CostParams, index: int, d: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Q and Q_T of one member on the joint state: its own position and velocity only."""
    Q = np.zeros((d, d))
    QT = np.zeros((d, d))
    for comp, (q, qt) in enumerate(
        ((cost.q_position, cost.q_terminal_position), (cost.q_velocity, cost.q_terminal_velocity))
    ):
        j = index + 2 * comp
        Q[j, j] = q
        QT[j, j] = qt
    return Q, QT


def _power_sum_applied(
    T: NDArray[np.float64], N: int, y0: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(T + T^2 + ... + T^N) y0`` and ``T^N y0`` by binary doubling, batched.

    Uses ``S_{a+k} = S_k + T^k S_a`` so that only the squarings ``T^k`` are matrix
    products; the sums are carried as vectors (one matrix product per bit of N instead of
    the three of the doubling in :func:`soie.cost.exact_cost`, which forms the full
    matrices).
    """
    pow_k = T
    sum_k = np.einsum("...ij,j->...i", T, y0)  # S_1 y0
    sum_a = np.zeros_like(sum_k)  # S_0 y0
    pow_a = np.broadcast_to(y0, sum_k.shape).copy()  # T^0 y0
    while N:
        if N & 1:
            sum_a = sum_k + np.einsum("...ij,...j->...i", pow_k, sum_a)
            pow_a = np.einsum("...ij,...j->...i", pow_k, pow_a)
        N >>= 1
        if N:
            sum_k = sum_k + np.einsum("...ij,...j->...i", pow_k, sum_k)
            pow_k = pow_k @ pow_k
    return sum_a, pow_a


def two_agent_costs(
    dyad: Dyad,
    lam_own: ArrayLike,
    lam_partner: ArrayLike,
    *,
    own_bias_deg: ArrayLike | None = None,
    partner_bias_deg: ArrayLike | None = None,
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact Jbar of each agent for a batch of impedance pairs, without a per-step loop.

    The joint second-moment recursion is linear in ``y = (vec M, m, 1)`` for constant
    lambdas (as in :func:`soie.cost.exact_cost`), so both costs come from one power sum
    ``T + ... + T^N`` contracted with each member's weights.

    Parameters
    ----------
    dyad : Dyad
        The two agents.
    lam_own, lam_partner : array_like
        Impedance parameters of each agent, broadcast together (and with the biases).
    own_bias_deg, partner_bias_deg : array_like, optional
        Batches of sensing biases overriding the dyad's (see :func:`joint_system`).
    m0, P0 : array_like, optional
        Joint initial mean (4,) and covariance (4, 4), order ``[xi, xi~, xi_dot, xi~_dot]``,
        deg; zero by default.

    Returns
    -------
    cost_own, cost_partner : ndarray, shape (*batch,)
        Each agent's own Jbar (its error, its own ``R lambda^2`` per step).
    """
    agent, noise = joint_system(dyad, own_bias_deg, partner_bias_deg)
    lam = _stack_lambda(lam_own, lam_partner)
    cost = dyad.own.cost
    d = 4
    Phi, G = discrete_step(agent, lam, cost.dt_s)
    s_mean, s_cov = noise.torque_moments(agent, lam)
    g = np.einsum("...ij,...j->...i", G, s_mean)
    W = G @ s_cov @ np.swapaxes(G, -1, -2)
    batch = np.broadcast_shapes(Phi.shape[:-2], g.shape[:-1], W.shape[:-2])
    Phi = np.broadcast_to(Phi, (*batch, d, d))
    g = np.broadcast_to(g, (*batch, d))
    W = np.broadcast_to(W, (*batch, d, d))
    m_init, P_init = initial_moments(m0, P0)
    y0 = np.concatenate([(P_init + np.outer(m_init, m_init)).ravel(), m_init, [1.0]])
    run, term = _power_sum_applied(transition(Phi, g, W), cost.n_steps, y0)
    lam_b = np.broadcast_to(lam, (*batch, 2))
    out = []
    for index, member in enumerate((dyad.own, dyad.partner)):
        Q, QT = _member_weights(member.cost, index, d)
        pad = np.zeros(d + 1)
        value = (
            run @ np.concatenate([Q.ravel(), pad])
            + term @ np.concatenate([QT.ravel(), pad])
            + member.cost.n_steps * member.cost.effort_weight * lam_b[..., index] ** 2
        )
        out.append(np.asarray(value))
    return out[0], out[1]


def two_agent_moments(
    dyad: Dyad,
    lam_own: float,
    lam_partner: float,
    *,
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
) -> Moments:
    """Mean and covariance of the joint error over the trial (step by step, exact map).

    Parameters
    ----------
    dyad : Dyad
        The two agents.
    lam_own, lam_partner : float
        Their impedance parameters lambda, dimensionless (L = lambda Nm/deg).
    m0, P0 : array_like, optional
        Joint initial mean (4,) and covariance (4, 4), deg; zero by default.

    Returns
    -------
    Moments
        ``mean`` (N + 1, 4), ``cov`` (N + 1, 4, 4), order ``[xi, xi~, xi_dot, xi~_dot]``, deg.
    """
    agent, noise = joint_system(dyad)
    m_init, P_init = initial_moments(m0, P0)
    cost = dyad.own.cost
    return propagate(
        agent,
        noise,
        _stack_lambda(lam_own, lam_partner),
        dt_s=cost.dt_s,
        n_steps=cost.n_steps,
        m0=m_init,
        P0=P_init,
    )
