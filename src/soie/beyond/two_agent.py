"""Two-agent SOIE: both agents modelled, the haptic noise of each is the other's error.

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
``R lambda_i^2`` per step. The two-agent SOIE is the Nash equilibrium of the two best
responses, found by relaxed (Jacobi) best-response iteration.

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

import math
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.cost import _transition
from soie.methods import CostEstimate
from soie.model import DEG_PER_RAD, LinearAgent, NoiseModel
from soie.moments import Moments, discrete_step, propagate, steady_state
from soie.optimize import optimize_conditions
from soie.params import AgentParams, CostParams, SOIEParams

__all__ = [
    "BIAS_SIDES",
    "Dyad",
    "DyadMember",
    "FixedPoint",
    "FixedPointMap",
    "best_response",
    "fixed_point",
    "fixed_point_map",
    "joint_system",
    "two_agent_costs",
    "two_agent_moments",
]

#: The readings of the partner's bias sign (see the module docstring).
BIAS_SIDES = ("opposite", "same")

BiasSides = Literal["opposite", "same"]


def _finite(name: str, value: float, *, nonneg: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {value!r}")
    if nonneg and v < 0:
        raise InputError(f"{name} must be >= 0, got {v:g}: a standard deviation is never negative")
    return v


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
        object.__setattr__(self, "sensing_bias_deg", _finite("sensing bias", self.sensing_bias_deg))
        object.__setattr__(
            self, "sensing_std_deg", _finite("sensing std", self.sensing_std_deg, nonneg=True)
        )
        object.__setattr__(
            self, "motor_std_Nm", _finite("motor std", self.motor_std_Nm, nonneg=True)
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
        object.__setattr__(
            self, "haptic_std_deg", _finite("haptic std", self.haptic_std_deg, nonneg=True)
        )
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


def _initial(
    m0: ArrayLike | None, P0: ArrayLike | None, d: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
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
    the three of :func:`soie.cost._power_and_sum`, which forms the full matrices).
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
    m_init, P_init = _initial(m0, P0, d)
    y0 = np.concatenate([(P_init + np.outer(m_init, m_init)).ravel(), m_init, [1.0]])
    run, term = _power_sum_applied(_transition(Phi, g, W), cost.n_steps, y0)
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
    m_init, P_init = _initial(m0, P0, 4)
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


@dataclass(frozen=True, eq=False)
class _BestResponseCost:
    """A :class:`~soie.methods.CostMethod` that scores one member's lambda, the other's fixed.

    ``optimize_conditions`` calls ``cost(agent, noise, cost, lam)`` with ``lam`` of shape
    (*batch, 1) broadcasting against the C conditions as (C, 1); the one-joint agent and
    noise it passes are placeholders and are ignored. The search runs on u in [0, 1],
    mapped to each condition's window ``lambda = lo + span u``.
    """

    dyad: Dyad
    who: int
    other: NDArray[np.float64]  # (C, 1)
    own_bias: NDArray[np.float64]  # (C, 1)
    partner_bias: NDArray[np.float64]  # (C, 1)
    m0: NDArray[np.float64] | None
    P0: NDArray[np.float64] | None
    lo: NDArray[np.float64]  # (C, 1)
    span: NDArray[np.float64]  # (C, 1)
    name: str = "exact"

    def cost(self, agent: Any, noise: Any, cost: Any, lam: ArrayLike) -> CostEstimate:
        mine = self.lo + self.span * np.asarray(lam, dtype=float)[..., 0]
        pair = (mine, self.other) if self.who == 0 else (self.other, mine)
        values = two_agent_costs(
            self.dyad,
            *pair,
            own_bias_deg=self.own_bias,
            partner_bias_deg=self.partner_bias,
            m0=self.m0,
            P0=self.P0,
        )
        v = values[self.who]
        return CostEstimate(value=v, se=np.zeros_like(v))


def _best_responses(
    dyad: Dyad,
    who: int,
    other: NDArray[np.float64],
    own_bias: NDArray[np.float64],
    partner_bias: NDArray[np.float64],
    m0: NDArray[np.float64] | None,
    P0: NDArray[np.float64] | None,
    grid_points: int,
    window: NDArray[np.float64] | None = None,
    zoom: tuple[int, int] = (21, 4),
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Best responses of member ``who`` for C conditions at once.

    ``window`` (C, 2) restricts each search to [lo, hi] (inside the member's bounds);
    ``zoom`` is (zoom_points, zoom_levels) of the refine.

    Returns
    -------
    lambda, cost : ndarray, shape (C,)
    on_edge : ndarray of bool, shape (C,)
        The minimiser sits on a window edge that is not one of the member's bounds (the
        window missed the minimum).
    """
    C = other.shape[0]
    member = dyad.own if who == 0 else dyad.partner
    lo_b, hi_b = member.cost.lambda_min, member.cost.lambda_max
    if window is None:
        lo = np.full(C, lo_b)
        hi = np.full(C, hi_b)
    else:
        lo = np.clip(window[:, 0], lo_b, hi_b)
        hi = np.clip(window[:, 1], lo_b, hi_b)
    span = hi - lo
    method = _BestResponseCost(
        dyad=dyad,
        who=who,
        other=other.reshape(C, 1),
        own_bias=own_bias.reshape(C, 1),
        partner_bias=partner_bias.reshape(C, 1),
        m0=m0,
        P0=P0,
        lo=lo.reshape(C, 1),
        span=span.reshape(C, 1),
    )
    placeholder_agent = LinearAgent.from_params(member.agent)
    placeholder_noise = NoiseModel.create(own_bias_deg=np.zeros((C, 1)))
    unit = replace(member.cost, lambda_min=0.0, lambda_max=1.0)
    r = optimize_conditions(
        placeholder_agent,
        placeholder_noise,
        unit,
        method=method,
        grid_points=grid_points,
        zoom_points=zoom[0],
        zoom_levels=zoom[1],
    )
    u = np.asarray(r.lam, dtype=float)
    lam = lo + span * u
    eps = 1e-9
    on_edge = ((u <= eps) & (lo > lo_b + eps)) | ((u >= 1 - eps) & (hi < hi_b - eps))
    return lam, np.asarray(r.cost, dtype=float), on_edge


def _best_responses_near(
    dyad: Dyad,
    who: int,
    other: NDArray[np.float64],
    own_bias: NDArray[np.float64],
    partner_bias: NDArray[np.float64],
    m0: NDArray[np.float64] | None,
    P0: NDArray[np.float64] | None,
    grid_points: int,
    near: NDArray[np.float64] | None,
    half_width: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Best responses searched in ``near +- half_width`` first, the full range where missed."""
    if near is None:
        lam, c, _ = _best_responses(dyad, who, other, own_bias, partner_bias, m0, P0, grid_points)
        return lam, c
    # 21 points over the window (spacing half_width / 10) and three zooms of 11 resolve
    # lambda to half_width * 8e-5 before the parabola, as fine as the full search.
    window = np.stack([near - half_width, near + half_width], axis=-1)
    lam, c, edge = _best_responses(
        dyad, who, other, own_bias, partner_bias, m0, P0, 21, window, (11, 3)
    )
    if np.any(edge):
        i = np.flatnonzero(edge)
        lam[i], c[i], _ = _best_responses(
            dyad, who, other[i], own_bias[i], partner_bias[i], m0, P0, grid_points
        )
    return lam, c


def best_response(
    dyad: Dyad,
    other_lambda: float,
    *,
    who: Literal["own", "partner"] = "own",
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
    grid_points: int = 101,
) -> tuple[float, float]:
    """One member's optimal lambda given the other's, and its cost.

    The search is the one of :func:`soie.optimize.optimal_impedance` (a grid of
    ``grid_points`` over the member's bounds, zoom, parabolic polish) on the member's own
    two-agent Jbar.

    Parameters
    ----------
    dyad : Dyad
        The two agents.
    other_lambda : float
        The other member's lambda, held fixed, dimensionless.
    who : {"own", "partner"}
        Whose best response.
    m0, P0 : array_like, optional
        Joint initial mean (4,) and covariance (4, 4), deg; zero by default.
    grid_points : int
        Grid of the search.

    Returns
    -------
    lambda, cost : float
    """
    index = 0 if who == "own" else 1
    if who not in ("own", "partner"):
        raise InputError(f"who must be 'own' or 'partner', got {who!r}")
    m_init, P_init = _initial(m0, P0, 4)
    lam, c, _ = _best_responses(
        dyad,
        index,
        np.array([_finite("other lambda", other_lambda)]),
        np.array([dyad.own.sensing_bias_deg]),
        np.array([dyad.partner.sensing_bias_deg]),
        m_init,
        P_init,
        grid_points,
    )
    return float(lam[0]), float(c[0])


@dataclass(frozen=True, eq=False)
class _Iteration:
    lam: NDArray[np.float64]  # (C, 2)
    cost: NDArray[np.float64]  # (C, 2)
    iterations: NDArray[np.int64]  # (C,)
    residual: NDArray[np.float64]  # (C,)
    status: NDArray[np.str_]  # (C,)
    history: list[NDArray[np.float64]]  # per condition, (k + 1, 2)


def _detect_cycle(hist: NDArray[np.float64], tol: float, max_period: int = 8) -> int:
    """The smallest period p >= 2 with which the last iterates repeat, or 0.

    A cycle returns to where it was after p steps while its single steps are large: the
    return distance must be below a tenth of the smallest step inside the last period
    (a slow monotone drift, whose p-step distance is about p single steps, is no cycle).
    """
    k = hist.shape[0]
    for p in range(2, max_period + 1):
        if k < 2 * p + 1:
            break
        tail = hist[-(2 * p + 1) :]
        back = np.max(np.abs(tail[p:] - tail[:-p]))
        steps = np.max(np.abs(np.diff(tail[-(p + 1) :], axis=0)), axis=-1)
        if np.min(steps) > tol and back < 0.1 * np.min(steps):
            return p
    return 0


def _iterate(
    dyad: Dyad,
    own_bias: NDArray[np.float64],
    partner_bias: NDArray[np.float64],
    start: NDArray[np.float64],
    *,
    relaxation: float,
    tol: float,
    max_iter: int,
    grid_points: int,
    m0: NDArray[np.float64] | None,
    P0: NDArray[np.float64] | None,
    fixed_partner: bool,
    window: float = 0.05,
) -> _Iteration:
    """Relaxed Jacobi best-response iteration for C conditions in lock step.

    From the second round on, each best response is searched within ``+- window`` of the
    previous one (the full range where the minimiser lands on that window's edge), and a
    round that meets the tolerance is confirmed by a full-range search before it counts.
    """
    C = own_bias.shape[0]
    lam = start.astype(float).copy()
    iterations = np.zeros(C, dtype=np.int64)
    residual = np.full(C, np.inf)
    status = np.array(["max_iterations"] * C, dtype="<U16")
    history = [[lam[c].copy()] for c in range(C)]
    last_br = np.full((C, 2), np.nan)
    active = np.arange(C)
    local = window > 0

    def responses(
        idx: NDArray[np.int64], x: NDArray[np.float64], near: NDArray[np.float64] | None
    ) -> NDArray[np.float64]:
        ob, pb = own_bias[idx], partner_bias[idx]
        br_own, _ = _best_responses_near(
            dyad,
            0,
            x[:, 1],
            ob,
            pb,
            m0,
            P0,
            grid_points,
            None if near is None else near[:, 0],
            window,
        )
        if fixed_partner:
            br_partner = x[:, 1]
        else:
            br_partner, _ = _best_responses_near(
                dyad,
                1,
                x[:, 0],
                ob,
                pb,
                m0,
                P0,
                grid_points,
                None if near is None else near[:, 1],
                window,
            )
        return np.stack([br_own, br_partner], axis=-1)

    for it in range(1, max_iter + 1):
        if active.size == 0:
            break
        x = lam[active]
        windowed = local and it > 1
        br = responses(active, x, last_br[active] if windowed else None)
        res = np.max(np.abs(br - x), axis=-1)
        done = res < tol
        if windowed and np.any(done):
            # Confirm with full-range searches: a windowed search could sit in a local
            # minimum that a full search would leave.
            sel = np.flatnonzero(done)
            full = responses(active[sel], x[sel], None)
            br[sel] = full
            res[sel] = np.max(np.abs(full - x[sel]), axis=-1)
            done = res < tol
        new = (1.0 - relaxation) * x + relaxation * br
        # A converged condition keeps the best responses themselves (residual < tol).
        new[done] = br[done]
        lam[active] = new
        last_br[active] = br
        residual[active] = res
        iterations[active] = it
        for j, c in enumerate(active):
            history[c].append(new[j].copy())
        status[active[done]] = "converged"
        active = active[~done]
    for c in active:
        if _detect_cycle(np.array(history[c]), tol):
            status[c] = "cycle"
    # Costs at the reported point (after the last relaxed step).
    final = two_agent_costs(
        dyad,
        lam[:, 0],
        lam[:, 1],
        own_bias_deg=own_bias,
        partner_bias_deg=partner_bias,
        m0=m0,
        P0=P0,
    )
    return _Iteration(
        lam=lam,
        cost=np.stack(final, axis=-1),
        iterations=iterations,
        residual=residual,
        status=status,
        history=[np.array(h) for h in history],
    )


@dataclass(frozen=True, eq=False)
class FixedPoint:
    """The two-agent SOIE equilibrium of one dyad.

    Attributes
    ----------
    lambda_self, lambda_partner : float
        Impedance parameters lambda at the end of the iteration, dimensionless.
    cost_self, cost_partner : float
        Each agent's Jbar there, dimensionless.
    iterations : int
        Best-response rounds done.
    converged : bool
        The fixed-point residual ``max |BR(lambda) - lambda|`` fell below ``tol``.
    status : str
        "converged", "cycle" (the iterates repeat with a period >= 2) or "max_iterations".
    residual : float
        The last fixed-point residual, in units of lambda (dimensionless).
    relaxation : float
        omega of ``lambda <- (1 - omega) lambda + omega BR(lambda)``, dimensionless, in
        (0, 1] (1: plain iteration).
    history : ndarray, shape (iterations + 1, 2)
        The iterates, starting point first.
    lambda_one_agent : float
        The own agent's one-agent optimum lambda, dimensionless (the partner's uncoupled
        error as haptic bias).
    lambda_partner_one_agent : float
        The partner's one-agent optimum lambda, dimensionless, in its own frame.
    steady_error_self_deg, steady_error_partner_deg : float
        Stationary mean errors of the two agents at the fixed point (common frame), deg.
    dyad : Dyad
        The problem.
    partner_fixed : bool
        The partner's lambda was held at its start (one best response of the own agent).
    """

    lambda_self: float
    lambda_partner: float
    cost_self: float
    cost_partner: float
    iterations: int
    converged: bool
    status: str
    residual: float
    relaxation: float
    history: NDArray[np.float64]
    lambda_one_agent: float
    lambda_partner_one_agent: float
    steady_error_self_deg: float
    steady_error_partner_deg: float
    dyad: Dyad
    partner_fixed: bool = False

    @property
    def stiffness_self_Nm_per_rad(self) -> float:
        """lambda_self 180/pi, Nm/rad."""
        return self.lambda_self * DEG_PER_RAD

    @property
    def stiffness_partner_Nm_per_rad(self) -> float:
        """lambda_partner 180/pi, Nm/rad."""
        return self.lambda_partner * DEG_PER_RAD

    def to_dict(self) -> dict[str, Any]:
        """The JSON keys of ``soie two-agent --json``."""
        d = self.dyad
        return {
            "lambda_self": self.lambda_self,
            "lambda_partner": self.lambda_partner,
            "stiffness_self_Nm_per_rad": self.stiffness_self_Nm_per_rad,
            "stiffness_partner_Nm_per_rad": self.stiffness_partner_Nm_per_rad,
            "cost_self": self.cost_self,
            "cost_partner": self.cost_partner,
            "iterations": self.iterations,
            "converged": self.converged,
            "status": self.status,
            "residual": self.residual,
            "relaxation": self.relaxation,
            "partner_fixed": self.partner_fixed,
            "lambda_one_agent": self.lambda_one_agent,
            "stiffness_one_agent_Nm_per_rad": self.lambda_one_agent * DEG_PER_RAD,
            "lambda_partner_one_agent": self.lambda_partner_one_agent,
            "stiffness_partner_one_agent_Nm_per_rad": self.lambda_partner_one_agent * DEG_PER_RAD,
            "steady_error_self_deg": self.steady_error_self_deg,
            "steady_error_partner_deg": self.steady_error_partner_deg,
            "own_bias_deg": d.own.sensing_bias_deg,
            "partner_sensing_bias_deg": d.partner.sensing_bias_deg,
            "haptic_std_deg": d.haptic_std_deg,
            "bias_sides": d.bias_sides,
            "history": self.history,
        }


def _one_agent_start(
    dyad: Dyad, own_bias: NDArray[np.float64], partner_bias: NDArray[np.float64], grid_points: int
) -> NDArray[np.float64]:
    """Both members' one-agent optima, (C, 2), batched over conditions."""
    out = []
    for who in ("own", "partner"):
        p = dyad.one_agent_params(who)
        me, other = (own_bias, partner_bias) if who == "own" else (partner_bias, own_bias)
        noise = NoiseModel.create(
            own_bias_deg=me.reshape(-1, 1),
            own_std_deg=p.noise.own_std_deg,
            partner_bias_deg=dyad.sign * other.reshape(-1, 1),
            partner_std_deg=p.noise.partner_std_deg,
            motor_std_Nm=p.noise.motor_std_Nm,
        )
        r = optimize_conditions(
            LinearAgent.from_params(p.agent), noise, p.cost, grid_points=grid_points
        )
        out.append(np.asarray(r.lam, dtype=float))
    return np.stack(out, axis=-1)


def _check_iteration_args(relaxation: float, tol: float, max_iter: int, grid_points: int) -> None:
    if not (0.0 < relaxation <= 1.0):
        raise InputError(f"relaxation must be in (0, 1], got {relaxation:g}")
    if not (tol > 0.0 and math.isfinite(tol)):
        raise InputError(f"tol must be > 0, got {tol:g}")
    if max_iter < 1:
        raise InputError(f"max_iter must be >= 1, got {max_iter}")
    if grid_points < 3:
        raise InputError(f"grid_points must be >= 3, got {grid_points}")


def fixed_point(
    dyad: Dyad,
    *,
    start: tuple[float, float] | None = None,
    fix_partner: float | None = None,
    relaxation: float = 1.0,
    tol: float = 1e-6,
    max_iter: int = 100,
    grid_points: int = 101,
    m0: ArrayLike | None = None,
    P0: ArrayLike | None = None,
) -> FixedPoint:
    """The two-agent SOIE: iterate both best responses to a fixed point.

    ``lambda <- (1 - omega) lambda + omega [BR_own(lambda~), BR_partner(lambda)]`` (both
    best responses from the same iterate, a Jacobi sweep, which keeps symmetric dyads
    symmetric), until ``max |BR(lambda) - lambda| < tol``.

    Parameters
    ----------
    dyad : Dyad
        The two agents.
    start : (float, float), optional
        Starting lambdas; default both members' one-agent optima.
    fix_partner : float, optional
        Hold the partner's lambda at this value (dimensionless): the result is the own
        agent's best response to it (one round; ``converged`` is True after it).
    relaxation : float
        omega in (0, 1]; below 1 it damps oscillating iterations.
    tol : float
        Fixed-point tolerance on lambda.
    max_iter : int
        Rounds before giving up (status "max_iterations" or "cycle").
    grid_points : int
        Grid of each best-response search.
    m0, P0 : array_like, optional
        Joint initial mean (4,) and covariance (4, 4), deg; zero by default.

    Returns
    -------
    FixedPoint
    """
    _check_iteration_args(relaxation, tol, max_iter, grid_points)
    m_init, P_init = _initial(m0, P0, 4)
    ob = np.array([dyad.own.sensing_bias_deg])
    pb = np.array([dyad.partner.sensing_bias_deg])
    one = _one_agent_start(dyad, ob, pb, grid_points)
    if fix_partner is not None:
        x0 = np.array([[one[0, 0], _finite("fixed partner lambda", fix_partner)]])
    elif start is not None:
        x0 = np.array([[_finite("start", start[0]), _finite("start", start[1])]])
    else:
        x0 = one.copy()
    r = _iterate(
        dyad,
        ob,
        pb,
        x0,
        relaxation=1.0 if fix_partner is not None else relaxation,
        tol=tol if fix_partner is None else math.inf,
        max_iter=1 if fix_partner is not None else max_iter,
        grid_points=grid_points,
        m0=m_init,
        P0=P_init,
        fixed_partner=fix_partner is not None,
    )
    agent, noise = joint_system(dyad)
    ss = steady_state(agent, noise, r.lam[0], dt_s=dyad.own.cost.dt_s)
    return FixedPoint(
        lambda_self=float(r.lam[0, 0]),
        lambda_partner=float(r.lam[0, 1]),
        cost_self=float(r.cost[0, 0]),
        cost_partner=float(r.cost[0, 1]),
        iterations=int(r.iterations[0]),
        converged=bool(r.status[0] == "converged"),
        status=str(r.status[0]),
        residual=float(r.residual[0]) if fix_partner is None else 0.0,
        relaxation=relaxation,
        history=r.history[0],
        lambda_one_agent=float(one[0, 0]),
        lambda_partner_one_agent=float(one[0, 1]),
        steady_error_self_deg=float(ss.mean[0]),
        steady_error_partner_deg=float(ss.mean[1]),
        dyad=dyad,
        partner_fixed=fix_partner is not None,
    )


@dataclass(frozen=True, eq=False)
class FixedPointMap:
    """Two-agent fixed points over a grid of own x partner sensing biases.

    Attributes
    ----------
    own_bias_deg : ndarray, shape (A,)
    partner_bias_deg : ndarray, shape (P,)
        Partner sensing biases (two-agent reading), deg.
    lambda_self, lambda_partner : ndarray, shape (A, P)
    lambda_one_agent : ndarray, shape (A, P)
        The own agent's one-agent optimum for the same numbers read as (delta_nu, delta_mu).
    iterations : ndarray of int, shape (A, P)
    status : ndarray of str, shape (A, P)
    dyad : Dyad
        The dyad whose biases the grid overrides.
    """

    own_bias_deg: NDArray[np.float64]
    partner_bias_deg: NDArray[np.float64]
    lambda_self: NDArray[np.float64]
    lambda_partner: NDArray[np.float64]
    lambda_one_agent: NDArray[np.float64]
    iterations: NDArray[np.int64]
    status: NDArray[np.str_]
    dyad: Dyad

    @property
    def converged(self) -> NDArray[np.bool_]:
        """Where the iteration converged, shape (A, P)."""
        return np.asarray(self.status == "converged")

    def to_dict(self) -> dict[str, Any]:
        """JSON form: axes, lambdas and stiffnesses (rows own bias, columns partner bias)."""
        return {
            "own_bias_deg": self.own_bias_deg,
            "partner_bias_deg": self.partner_bias_deg,
            "lambda_self": self.lambda_self,
            "lambda_partner": self.lambda_partner,
            "lambda_one_agent": self.lambda_one_agent,
            "stiffness_self_Nm_per_rad": self.lambda_self * DEG_PER_RAD,
            "stiffness_one_agent_Nm_per_rad": self.lambda_one_agent * DEG_PER_RAD,
            "iterations": self.iterations,
            "status": self.status.tolist(),
            "bias_sides": self.dyad.bias_sides,
            "haptic_std_deg": self.dyad.haptic_std_deg,
        }


def fixed_point_map(
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    dyad: Dyad,
    *,
    relaxation: float = 1.0,
    tol: float = 1e-6,
    max_iter: int = 100,
    grid_points: int = 101,
) -> FixedPointMap:
    """Fixed points for every own x partner sensing bias, iterated in lock step.

    Parameters
    ----------
    own_bias_deg : array_like, shape (A,)
        Own sensing biases, deg.
    partner_bias_deg : array_like, shape (P,)
        Partner sensing biases, deg.
    dyad : Dyad
        Everything else (its own biases are overridden).
    relaxation, tol, max_iter, grid_points
        As in :func:`fixed_point`.
    """
    _check_iteration_args(relaxation, tol, max_iter, grid_points)
    a = np.atleast_1d(np.asarray(own_bias_deg, dtype=float))
    p = np.atleast_1d(np.asarray(partner_bias_deg, dtype=float))
    if a.ndim != 1 or p.ndim != 1 or a.size == 0 or p.size == 0:
        raise InputError("the fixed-point map needs 1-D, non-empty own and partner bias grids")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(p))):
        raise InputError("the bias grids must be finite")
    A, P = np.meshgrid(a, p, indexing="ij")
    ob, pb = A.ravel(), P.ravel()
    one = _one_agent_start(dyad, ob, pb, grid_points)
    r = _iterate(
        dyad,
        ob,
        pb,
        one,
        relaxation=relaxation,
        tol=tol,
        max_iter=max_iter,
        grid_points=grid_points,
        m0=None,
        P0=None,
        fixed_partner=False,
    )
    shape = (a.size, p.size)
    return FixedPointMap(
        own_bias_deg=a,
        partner_bias_deg=p,
        lambda_self=r.lam[:, 0].reshape(shape),
        lambda_partner=r.lam[:, 1].reshape(shape),
        lambda_one_agent=one[:, 0].reshape(shape),
        iterations=r.iterations.reshape(shape),
        status=r.status.reshape(shape),
        dyad=dyad,
    )
