"""The ``sampled`` reading: the two-agent model sampled as the device is (SPEC §2b).

The readings ``paper``, ``plant`` and ``dyad`` hold the noise for 10 ms, as the paper's model
does; a device samples it every control period (1 ms on the Hi5), so those models see about
ten times the plant's noise variance (docs/validate.md). The ``sampled`` reading is the
two-agent model of :mod:`soie.joint` discretised at the device's control period:

- each agent's sensing noise and motor noise are drawn once per control period and held over
  it; the feedback torque ``-L' x`` is held over the period too, as the controller's
  sampled-data law holds it (``held_feedback``; the closed loop of one period is
  ``e^{(A - BH) T} - G L'``);
- the cost is summed at the record's samples (every ``record_every`` periods: 100 Hz), over
  the trial's own horizon (``n_samples``), as the plant's measured cost is:
  ``J_i = sum_s (Q_q E[e_q^2] + Q_v E[e_v^2]) + N R_i lambda_i^2`` with the terminal weights
  not used (Table I's are 0);
- the partner is the plant's partner: the other robot (with the relaxed hand in handle 2
  when the run has it, :meth:`SampledModel.robot_robot`) or the human partner model of the
  human-robot experiment (:meth:`soie.experiments.human_partner.HumanPartner.sampled`).

Sums without a loop over samples
--------------------------------
With the state augmented by a constant, ``x = [m; 1]``, one step is ``x+ = A x + w`` with
``A = [[Phi, g], [0, 1]]`` and ``Cov w = Y = blockdiag(W, 0)``. For k steps let
``G_k = sum_{j<k} A^j Y A^j'`` and ``H_k = sum_{j<k} j A^j Y A^j'``; they compose exactly::

    G_{a+b} = G_a + A^a G_b A^a',   H_{a+b} = H_a + A^a (H_b + a G_b) A^a'

so that the k = 2^i blocks and their binary combination give, in O(log N) products of
5 x 5 matrices (:func:`doubling_sums`), the step between two record samples (``A^r`` and
``G_r``, r = ``record_every``), the sum of the covariances over the samples
``sum_{s=1..N} P_s = N G_N - H_N`` and, with ``Y = e e'`` (e the constant's axis), the sum of
the mean's outer products ``sum_{s=1..N} x_s x_s' = G_{N+1} - e e'``. Every term is a sum of
positive semi-definite matrices: there is no solve, no condition number and no fallback
(a free mass, both lambdas 0 and no hand, included).

The fixed points of the two robots' best responses under this model, and the other
equilibria the model has in places, are in :mod:`soie.sampled_equilibrium`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie import sampled_kernel
from soie._errors import InputError
from soie.joint import Dyad, DyadMember, joint_system
from soie.model import LinearAgent
from soie.moments import discrete_step
from soie.params import AgentParams, CostParams, SOIEParams
from soie.readings import DEFAULT_MOTOR_STD_NM

__all__ = [
    "ROBOT_ROBOT_SPRING_NM_PER_RAD",
    "SampledModel",
    "SampledMoments",
    "doubling_sums",
    "sampled_costs",
    "sampled_moments",
]

FloatArray = NDArray[np.float64]

#: The simulated robot-robot plant's virtual spring, Nm/rad
#: (:data:`soie.sim.hi5.SPRING_NM_PER_RAD`).
ROBOT_ROBOT_SPRING_NM_PER_RAD = 17.2

_RECORD_PERIOD_S = 0.01  # the record's 100 Hz


@dataclass(frozen=True, eq=False)
class SampledMoments:
    """Means over N samples of exact moments of one robot's error, plant frame.

    Attributes
    ----------
    mean : ndarray, shape (*batch, 2)
        Mean over the samples of the mean error ``[e_q, e_qdot]``, deg and deg/s.
    variance : ndarray, shape (*batch, 2)
        Mean over the samples of its variance, deg^2 and deg^2/s^2.
    second : ndarray, shape (*batch, 2)
        Mean over the samples of ``E[e^2]`` (variance plus squared mean), same units.
    n_samples : int
        N.
    """

    mean: FloatArray
    variance: FloatArray
    second: FloatArray
    n_samples: int

    def cost(self, lam: ArrayLike, cost: CostParams) -> FloatArray:
        """Jbar on these samples: ``N (Q_q E[e_q^2] + Q_v E[e_v^2] + R lambda^2)``.

        Parameters
        ----------
        lam : array_like, shape (*batch,)
            The robot's own lambda, dimensionless.
        cost : CostParams
            Q and R (its horizon and step are not used: N is ``n_samples``).

        Returns
        -------
        ndarray, shape (*batch,)
            Jbar, dimensionless (deg^2-weighted).
        """
        a = np.asarray(lam, dtype=float)
        per = (
            cost.q_position * self.second[..., 0]
            + cost.q_velocity * self.second[..., 1]
            + cost.effort_weight * a * a
        )
        return np.asarray(self.n_samples * per)


@dataclass(frozen=True)
class SampledModel:
    """The two-agent model sampled at a device's control period.

    Attributes
    ----------
    dyad : Dyad
        Both agents: plants, sensing and motor noise (one sample per period), costs (Q, R,
        the bounds of lambda); "own" is the robot whose lambda is asked for. Its costs'
        horizon and dt are not used (``n_samples`` and the record are).
    period_s : float
        Control period T, s: the hold of the noise and of the torque (0.001).
    record_every : int
        Control periods per record sample (10: 100 Hz at 1 ms).
    n_samples : int
        Record samples summed (1000: a 10 s robot-robot trial; 2000: 20 s human-robot).
    held_feedback : bool
        Hold the feedback torque over the period, as the controller does (default); False
        is the SOIE models' continuous feedback within the step.
    """

    dyad: Dyad = field(default_factory=Dyad)
    period_s: float = 0.001
    record_every: int = 10
    n_samples: int = 1000
    held_feedback: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.period_s, int | float) and 0 < self.period_s < math.inf):
            raise InputError(
                f"the control period must be a positive number of s, got {self.period_s!r}"
            )
        for name in ("record_every", "n_samples"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise InputError(f"{name} must be an integer >= 1, got {v!r}")

    @property
    def horizon_s(self) -> float:
        """The trial's duration, s: ``n_samples * record_every * period_s``."""
        return float(self.n_samples * self.record_every * self.period_s)

    @classmethod
    def robot_robot(
        cls,
        params: SOIEParams,
        *,
        period_s: float = 0.001,
        hand: bool = False,
        duration_s: float = 10.0,
        spring_Nm_per_rad: float = ROBOT_ROBOT_SPRING_NM_PER_RAD,
        motor_std_Nm: float | None = None,
        hand_params: Any = None,
        record_period_s: float = 0.01,
    ) -> SampledModel:
        """Two robots as the simulated robot-robot plant has them (:mod:`soie.sim.dyad`).

        Parameters
        ----------
        params : SOIEParams
            The own robot: ``agent`` (inertia, rho), ``noise.own_*`` its sensing, and
            ``noise.partner_bias_deg`` / ``partner_std_deg`` the other robot's sensing,
            deg; ``cost`` both robots' Q, R and bounds.
        period_s : float
            Control period, s; must divide the record's 10 ms.
        hand : bool
            A relaxed hand in handle 2 (Table I's commented rows: 1.28 Nm/rad,
            0.064 Nm s/rad), as the robot-robot experiment runs by default.
        duration_s : float
            The trial, s (10).
        spring_Nm_per_rad : float
            The plant's virtual spring (17.2), Nm/rad; no haptic channel noise (the plant
            has none).
        motor_std_Nm : float, optional
            Both motors' sigma_zeta per period, Nm; default ``params.noise.motor_std_Nm``
            where it is positive, else :data:`soie.readings.DEFAULT_MOTOR_STD_NM`
            (0 is the degenerate case where lambda = 0 is an equilibrium).
        hand_params : object, optional
            The hand's ``stiffness_Nm_per_rad`` and ``damping_Nms_per_rad`` (a
            :class:`soie.sim.hi5.RelaxedHand`); Table I's commented rows by default.
        record_period_s : float
            The record's sample period, s (0.01: 100 Hz), a multiple of ``period_s``.

        Returns
        -------
        SampledModel
        """
        record, n = _record(period_s, duration_s, record_period_s)
        a = params.agent
        own_plant = AgentParams(
            inertia_kgm2=a.inertia_kgm2,
            coupling_stiffness_Nm_per_rad=spring_Nm_per_rad,
            coupling_damping_Nms_per_rad=0.0,
            rho_s=a.rho_s,
        )
        kh = 1.28 if hand_params is None else float(hand_params.stiffness_Nm_per_rad)
        dh = 0.064 if hand_params is None else float(hand_params.damping_Nms_per_rad)
        hand_plant = (
            replace(own_plant, stiffness_Nm_per_rad=kh, damping_Nms_per_rad=dh)
            if hand
            else own_plant
        )
        motor = _motor(params, motor_std_Nm)
        nz = params.noise
        own = DyadMember(
            agent=own_plant,
            sensing_bias_deg=nz.own_bias_deg,
            sensing_std_deg=nz.own_std_deg,
            motor_std_Nm=motor,
            cost=params.cost,
        )
        partner = DyadMember(
            agent=hand_plant,
            sensing_bias_deg=nz.partner_bias_deg,
            sensing_std_deg=nz.partner_std_deg,
            motor_std_Nm=motor,
            cost=params.cost,
        )
        dyad = Dyad(own=own, partner=partner, haptic_std_deg=0.0, bias_sides="same")
        return cls(dyad=dyad, period_s=float(period_s), record_every=record, n_samples=n)

    def _plant(self) -> tuple[LinearAgent, FloatArray, FloatArray]:
        """The joint agent and its held step with no feedback (computed once)."""
        cached = self.__dict__.get("_cached_plant")
        if cached is None:
            agent, _ = joint_system(self.dyad)
            Phi0, G = discrete_step(agent, np.zeros(2), self.period_s)
            cached = (agent, Phi0, G)
            object.__setattr__(self, "_cached_plant", cached)
        return cached

    def step(
        self, own_bias_deg: ArrayLike, partner_bias_deg: ArrayLike, lam: ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """One control period of the pair in the augmented form ``x+ = A x + w``.

        Parameters
        ----------
        own_bias_deg, partner_bias_deg : array_like
            Sensing biases (the members' conventions, :func:`soie.joint.joint_system`), deg.
        lam : array_like, shape (*batch, 2)
            Both lambdas, dimensionless.

        Returns
        -------
        A : ndarray, shape (*batch, 5, 5)
            ``[[Phi, g], [0, 1]]``: transition (deg, deg/s) and the held noise's mean.
        Y : ndarray, shape (*batch, 5, 5)
            ``blockdiag(W, 0)``: the held noise's covariance.
        """
        agent, Phi0, G = self._plant()
        lam_a = np.asarray(lam, dtype=float)
        d = self.dyad
        if self.held_feedback:
            Phi = Phi0 - G @ agent.gain(lam_a)
        else:
            Phi, G = discrete_step(agent, lam_a, self.period_s)
        # The held torque noise of joint_system's noise model, written out (its own bias
        # through -lambda, the haptic channel through H, the motor noise):
        # mean -lambda_i b_i, cov diag(lambda^2 sigma^2) + H diag(sigma_mu^2, 0) H' + diag(zeta^2).
        ob, pb = np.broadcast_arrays(
            np.asarray(own_bias_deg, dtype=float), np.asarray(partner_bias_deg, dtype=float)
        )
        bias = np.stack([ob, -d.sign * pb], axis=-1)
        s_mean = -lam_a * bias
        std = np.array([d.own.sensing_std_deg, d.partner.sensing_std_deg])
        motor = np.array([d.own.motor_std_Nm, d.partner.motor_std_Nm])
        Hp = agent.H[:, :2]
        fixed = d.haptic_std_deg**2 * np.outer(Hp[:, 0], Hp[:, 0]) + np.diag(motor**2)
        s_cov = fixed + (lam_a * lam_a * std * std)[..., :, None] * np.eye(2)
        g = np.einsum("...ij,...j->...i", G, s_mean)
        W = G @ s_cov @ np.swapaxes(G, -1, -2)
        batch = np.broadcast_shapes(Phi.shape[:-2], g.shape[:-1], W.shape[:-2])
        A = np.zeros((*batch, 5, 5))
        A[..., :4, :4] = Phi
        A[..., :4, 4] = g
        A[..., 4, 4] = 1.0
        Y = np.zeros((*batch, 5, 5))
        Y[..., :4, :4] = W
        return A, Y


def _record(
    period_s: float, duration_s: float, record_s: float = _RECORD_PERIOD_S
) -> tuple[int, int]:
    """Periods per record sample and the record samples of a trial."""
    if not (isinstance(period_s, int | float) and 0 < period_s <= record_s):
        raise InputError(
            f"the control period must be in (0, {record_s * 1e3:g}] ms, got {period_s!r} s"
        )
    r = round(record_s / period_s)
    if abs(r * period_s - record_s) > 1e-9 * record_s:
        raise InputError(
            f"the control period {period_s * 1e3:g} ms must divide the record's "
            f"{record_s * 1e3:g} ms"
        )
    n = round(duration_s / record_s)
    if n < 1 or abs(n * record_s - duration_s) > 1e-9:
        raise InputError(
            f"the trial {duration_s!r} s must be a whole number of {record_s * 1e3:g} ms samples"
        )
    return int(r), int(n)


def _motor(params: SOIEParams, motor_std_Nm: float | None) -> float:
    """The motor noise of a sampled model: given, else the params', else sigma_zeta."""
    if motor_std_Nm is not None:
        return float(motor_std_Nm)
    m = float(params.noise.motor_std_Nm)
    return m if m > 0 else DEFAULT_MOTOR_STD_NM


def _mm(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.asarray(a @ b)


def _sandwich(a: FloatArray, y: FloatArray) -> FloatArray:
    """``a y a'`` for a stack ``a`` (*b, d, d) and ``y`` (*b, k, d, d)."""
    at = np.swapaxes(a, -1, -2)
    return np.asarray(a[..., None, :, :] @ y @ at[..., None, :, :])


def doubling_sums(
    A: FloatArray, Y: FloatArray, N: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``A^N``, ``G_N = sum_{j<N} A^j Y A^j'`` and ``H_N = sum_{j<N} j A^j Y A^j'`` by doubling.

    Parameters
    ----------
    A : ndarray, shape (*batch, d, d)
        The step.
    Y : ndarray, shape (*batch, k, d, d)
        k symmetric matrices summed with the same powers.
    N : int
        Steps (>= 1).

    Returns
    -------
    power : ndarray, shape (*batch, d, d)
    G, H : ndarray, shape (*batch, k, d, d)
        The sums, in the units of Y.
    """
    N = int(N)
    if N < 1:
        raise InputError(f"the doubling needs N >= 1 steps, got {N}")
    # The k = 2^i block: (A^k, G_k, H_k), starting at k = 1: (A, Y, 0).
    pk, gk, hk, k = A, Y, np.zeros_like(Y), 1
    pa: FloatArray | None = None
    ga = np.zeros_like(Y)
    ha = np.zeros_like(Y)
    a = 0
    while True:
        if N & 1:
            if pa is None:
                pa, ga, ha = pk, gk, hk
            else:
                # accumulated block a first, then block k
                ga = ga + _sandwich(pa, gk)
                ha = ha + _sandwich(pa, hk + a * gk)
                pa = _mm(pa, pk)
            a += k
        N >>= 1
        if not N:
            break
        hk = hk + _sandwich(pk, hk + k * gk)
        gk = gk + _sandwich(pk, gk)
        pk = _mm(pk, pk)
        k *= 2
    assert pa is not None
    return pa, ga, ha


def _sums(
    model: SampledModel,
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    lam: FloatArray,
    compiled: bool | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Means over the samples of the mean, variance and second moment, shape (*b, 4)."""
    A1, Y1 = model.step(own_bias_deg, partner_bias_deg, lam)
    use = sampled_kernel.AVAILABLE if compiled is None else compiled
    N = model.n_samples
    if use:
        batch = A1.shape[:-2]
        m, v, s = sampled_kernel.sampled_sums_compiled(
            A1[..., :4, :4].reshape(-1, 4, 4),
            A1[..., :4, 4].reshape(-1, 4),
            Y1[..., :4, :4].reshape(-1, 4, 4),
            model.record_every,
            N,
        )
        return m.reshape(*batch, 4), v.reshape(*batch, 4), s.reshape(*batch, 4)
    if model.record_every > 1:
        A, G, _ = doubling_sums(A1, Y1[..., None, :, :], model.record_every)
        Y = np.zeros_like(A)
        Y[..., :4, :4] = G[..., 0, :4, :4]
    else:
        A, Y = A1, Y1
    E = np.zeros_like(A)
    E[..., 4, 4] = 1.0
    AN, G, H = doubling_sums(A, np.stack([Y, E], axis=-3), N)
    sum_P = N * G[..., 0, :4, :4] - H[..., 0, :4, :4]
    xx = G[..., 1, :, :] + _sandwich(AN, E[..., None, :, :])[..., 0, :, :] - E
    diag = np.diagonal(sum_P, axis1=-2, axis2=-1)
    mm = np.diagonal(xx[..., :4, :4], axis1=-2, axis2=-1)
    return xx[..., :4, 4] / N, diag / N, (diag + mm) / N


def sampled_moments(
    model: SampledModel,
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    lam_own: ArrayLike,
    lam_partner: ArrayLike,
    *,
    compiled: bool | None = None,
) -> tuple[SampledMoments, SampledMoments]:
    """Both robots' error moments over the record samples, plant frame (``e = q - q*``).

    Parameters
    ----------
    model : SampledModel
        The sampled two-agent model.
    own_bias_deg, partner_bias_deg : array_like
        Sensing biases of the own robot and its partner, deg; broadcast with the lambdas.
    lam_own, lam_partner : array_like
        Their lambdas, dimensionless.
    compiled : bool, optional
        Use the compiled sums (:mod:`soie.sampled_kernel`; default where numba is
        installed) or the array doubling (:func:`doubling_sums`).

    Returns
    -------
    own, partner : SampledMoments
        Shapes (*batch, 2): ``[position, velocity]`` in deg and deg/s.
    """
    b1, b2, l1, l2 = np.broadcast_arrays(
        *(
            np.asarray(v, dtype=float)
            for v in (own_bias_deg, partner_bias_deg, lam_own, lam_partner)
        )
    )
    mean, var, second = _sums(model, b1, b2, np.stack([l1, l2], axis=-1), compiled)
    N = model.n_samples
    # joint_system integrates q* - q for both agents (same-sign sides).
    return tuple(  # type: ignore[return-value]
        SampledMoments(
            mean=-mean[..., [i, 2 + i]],
            variance=np.ascontiguousarray(var[..., [i, 2 + i]]),
            second=np.ascontiguousarray(second[..., [i, 2 + i]]),
            n_samples=N,
        )
        for i in (0, 1)
    )


def sampled_costs(
    model: SampledModel,
    lam_own: ArrayLike,
    lam_partner: ArrayLike,
    own_bias_deg: ArrayLike | None = None,
    partner_bias_deg: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Each robot's Jbar on the record samples, for a batch of lambda pairs.

    Parameters
    ----------
    model : SampledModel
        The sampled two-agent model.
    lam_own, lam_partner : array_like
        Both lambdas, dimensionless.
    own_bias_deg, partner_bias_deg : array_like, optional
        Sensing biases overriding the dyad's, deg.

    Returns
    -------
    cost_own, cost_partner : ndarray, shape (*batch,)
        ``sum_s (Q_q E[e_q^2] + Q_v E[e_v^2]) + N R lambda^2`` of each, its own Q and R.
    """
    d = model.dyad
    ob = d.own.sensing_bias_deg if own_bias_deg is None else own_bias_deg
    pb = d.partner.sensing_bias_deg if partner_bias_deg is None else partner_bias_deg
    own, partner = sampled_moments(model, ob, pb, lam_own, lam_partner)
    l1, l2 = np.broadcast_arrays(np.asarray(lam_own, float), np.asarray(lam_partner, float))
    return own.cost(l1, d.own.cost), partner.cost(l2, d.partner.cost)
