"""The models that ``soie validate`` holds against the 1 kHz plant, as exact sampled moments.

Every model here gives, for a batch of (condition, lambda pair, robot), the exact mean
over the plant's 100 Hz samples of the error's mean, variance and second moment, and so
the SOIE cost Jbar on those samples. Errors are in the **plant's frame**,
``e = q - q*`` (deg, deg/s; a robot that senses the target ``bias`` degrees high errs at
``+bias`` alone), whatever frame a model integrates in:

- ``paper``, ``plant``: the one-agent model of each reading (:mod:`soie.readings`) on the
  SOIE 10 ms grid, noise held 10 ms, continuous feedback within the step
  (:func:`soie.moments.discrete_step`), the reading's connection (Table I's 17.32 Nm/rad)
  and haptic noise (0.05 deg). ``paper`` integrates the error ``q* - q`` (its own bias
  enters as ``-L' delta_nu``), ``plant`` the error ``q - q*``.
- ``dyad``: the two-agent model of the ``dyad`` reading (:func:`soie.readings.dyad_of`),
  both lambdas given, on the same 10 ms grid; frame ``q* - q``.
- ``dyad_1khz``: the two-agent model of :mod:`soie.joint` sampled as the plant is: the
  plant's spring (17.2 Nm/rad), no haptic channel noise (the plant has none), sensing and
  motor noise drawn per 1 ms control period and held over it, the feedback torque held
  over the period too (the controller's sampled-data law), and the sums over the 100 Hz
  samples at 10, 20, ..., 10 000 ms (:func:`dyad_1khz`).

The sums over samples are those of the core (:func:`soie.power_sums.sampled_sums`, re-exported
here): for a stable step ``x+ = Phi x + w`` the mean and covariance after s steps from zero are
``(I - Phi^s) m_inf`` and ``P_inf - Phi^s P_inf Phi^s'``, and their sums over s = 1..N
need one Stein solve (Kronecker form) for ``sum_s Phi^s Y Phi^s'``. A step whose solve is
ill-conditioned or singular (both lambdas 0: the pair is a free mass) is summed by doubling.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie.joint import Dyad, DyadMember, joint_system
from soie.model import LinearAgent, NoiseModel
from soie.moments import discrete_step
from soie.params import AgentParams, CostParams, SOIEParams
from soie.power_sums import sampled_sums
from soie.readings import check_reading, dyad_of, one_agent_noise
from soie.responses import best_responses
from soie.sampled import SampledModel, SampledMoments, sampled_costs, sampled_moments

__all__ = [
    "CHECK",
    "MODELS",
    "SampledMoments",
    "best_response_1khz",
    "compose_steps",
    "dyad_1khz",
    "equilibrium_1khz",
    "model_1khz",
    "reading_moments",
    "sampled_sums",
]

FloatArray = NDArray[np.float64]

#: The models compared with the plant, in the order of the tables: the readings.
MODELS: tuple[str, ...] = ("paper", "plant", "dyad", "sampled")

#: The consistency check of the simulation: the sampled reading's model written
#: independently (closed-form Stein sums), against which the plant is held within 3 SE.
CHECK = "dyad_1khz"


def compose_steps(
    Phi: FloatArray, g: FloatArray, W: FloatArray, steps: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The exact map of ``steps`` consecutive steps ``x+ = Phi x + w``, E[w] = g, Cov[w] = W.

    Parameters
    ----------
    Phi : ndarray, shape (*batch, d, d)
    g : ndarray, shape (*batch, d)
    W : ndarray, shape (*batch, d, d)
        One step: transition, mean and covariance of the held noise's contribution.
    steps : int
        Steps composed (>= 1).

    Returns
    -------
    Phi_s, g_s, W_s : ndarray
        ``Phi^s``, ``sum_j Phi^j g``, ``sum_j Phi^j W Phi^j'`` (j < s), same shapes.
    """
    # Doubling: the block of 2k steps is the block of k twice, (P, g, W) -> (P P, g + P g,
    # W + P W P'); the blocks of the bits of ``steps`` are joined the same way.
    n = int(steps)
    if n < 1:
        raise InputError(f"compose at least one step, got {steps!r}")
    acc: tuple[FloatArray, FloatArray, FloatArray] | None = None
    blk = (Phi, g.copy(), W.copy())
    while n:
        if n & 1:
            acc = blk if acc is None else _join(acc, blk)
        n >>= 1
        if n:
            blk = _join(blk, blk)
    assert acc is not None
    return acc


def _join(
    a: tuple[FloatArray, FloatArray, FloatArray], b: tuple[FloatArray, FloatArray, FloatArray]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The steps of block a followed by those of block b."""
    Pa, ga, Wa = a
    Pb, gb, Wb = b
    return (
        Pb @ Pa,
        np.einsum("...ij,...j->...i", Pb, ga) + gb,
        Pb @ Wa @ np.swapaxes(Pb, -1, -2) + Wb,
    )


def _one_robot(
    mean: FloatArray, var: FloatArray, second: FloatArray, index: int, n: int, sign: float, N: int
) -> SampledMoments:
    """Robot ``index`` of an n-joint state [positions, velocities], in the plant frame."""
    cols = [index, n + index]
    return SampledMoments(
        mean=sign * mean[..., cols], variance=var[..., cols], second=second[..., cols], n_samples=N
    )


def _noise_step(
    agent: LinearAgent, noise: NoiseModel, lam: FloatArray, dt: float, *, held: bool
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Transition, noise mean and covariance of one step of the closed loop."""
    if held:
        # The torque (feedback and noise) is held over the step: the closed loop of the
        # sampled-data law is e^{(A - BH) dt} - G L'.
        Phi0, G = discrete_step(agent, np.zeros(lam.shape), dt)
        Phi = Phi0 - G @ agent.gain(lam)
    else:
        Phi, G = discrete_step(agent, lam, dt)
    s_mean, s_cov = noise.torque_moments(agent, lam)
    g = np.einsum("...ij,...j->...i", G, s_mean)
    W = G @ s_cov @ np.swapaxes(G, -1, -2)
    return Phi, g, W


def dyad_1khz(
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    lam_own: ArrayLike,
    lam_partner: ArrayLike,
    *,
    std_deg: float = 0.05,
    motor_std_Nm: float = 0.0,
    spring_Nm_per_rad: float = 17.2,
    inertia_kgm2: float = 0.008,
    rho_s: float = 0.01,
    control_period_s: float = 0.001,
    record_every: int = 10,
    n_samples: int = 1000,
    held_feedback: bool = True,
) -> tuple[SampledMoments, SampledMoments]:
    """The two-agent model sampled as the 1 kHz plant is, for a batch; both robots.

    Parameters
    ----------
    own_bias_deg, partner_bias_deg : array_like
        Sensing bias of robot 1 ("own") and robot 2, deg; broadcast with the lambdas.
    lam_own, lam_partner : array_like
        Their impedance parameters lambda (K = lambda 180/pi Nm/rad, D = rho K).
    std_deg : float
        Per-sample sensing std of both, deg (one sample per control period).
    motor_std_Nm : float
        Motor noise std of both, Nm, one sample per control period, held.
    spring_Nm_per_rad, inertia_kgm2, rho_s : float
        The plant's spring, handle inertia and the controllers' D/K ratio.
    control_period_s : float
        Hold of the noise and of the feedback torque, s (1 ms).
    record_every : int
        Control periods per recorded sample (10: 100 Hz).
    n_samples : int
        Samples summed (1000: a 10 s trial).
    held_feedback : bool
        Hold the feedback torque over the period as the controller does (default); False
        uses soie.moments' continuous feedback within the period (for comparison).

    Returns
    -------
    own, partner : SampledMoments
        Robot 1 and robot 2, plant frame (deg).
    """
    agent_p = AgentParams(
        inertia_kgm2=inertia_kgm2,
        coupling_stiffness_Nm_per_rad=spring_Nm_per_rad,
        coupling_damping_Nms_per_rad=0.0,
        rho_s=rho_s,
    )
    member = DyadMember(agent=agent_p, sensing_std_deg=std_deg, motor_std_Nm=motor_std_Nm)
    dyad = Dyad(own=member, partner=member, haptic_std_deg=0.0, bias_sides="same")
    b1, b2, l1, l2 = np.broadcast_arrays(
        *(
            np.asarray(v, dtype=float)
            for v in (own_bias_deg, partner_bias_deg, lam_own, lam_partner)
        )
    )
    agent, noise = joint_system(dyad, b1, b2)
    lam = np.stack([l1, l2], axis=-1)
    Phi, g, W = _noise_step(agent, noise, lam, control_period_s, held=held_feedback)
    Phi, g, W = compose_steps(Phi, g, W, record_every)
    mean, var, second = sampled_sums(Phi, g, W, n_samples)
    # joint_system integrates q* - q for both agents (same-sign sides).
    return (
        _one_robot(mean, var, second, 0, 2, -1.0, n_samples),
        _one_robot(mean, var, second, 1, 2, -1.0, n_samples),
    )


def reading_moments(
    reading: str,
    params: SOIEParams,
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    lam_own: ArrayLike,
    lam_partner: ArrayLike,
    *,
    n_samples: int = 1000,
) -> SampledMoments:
    """A reading's own model of robot "own", on the SOIE grid (``params.cost.dt_s``).

    Parameters
    ----------
    reading : {"paper", "plant", "dyad", "sampled"}
        The reading (:mod:`soie.readings`); ``sampled`` is its robot-robot model
        (:meth:`soie.sampled.SampledModel.robot_robot`, 1 ms, no hand), not on the SOIE grid.
    params : SOIEParams
        Its parameters (agent, noise stds, motor noise; the biases are overridden).
    own_bias_deg, partner_bias_deg : array_like
        Own sensing bias and the partner's (haptic bias for the one-agent readings), deg.
    lam_own, lam_partner : array_like
        The robots' impedance parameters lambda, dimensionless; broadcast together with the
        biases. The one-agent readings ignore ``lam_partner``.
    n_samples : int
        Steps of ``params.cost.dt_s`` summed (1000: 10 s at 10 ms).

    Returns
    -------
    SampledMoments
        Robot "own", plant frame (deg).
    """
    r = check_reading(reading)
    nz = params.noise
    dt = params.cost.dt_s
    b1, b2, l1, l2 = np.broadcast_arrays(
        *(
            np.asarray(v, dtype=float)
            for v in (own_bias_deg, partner_bias_deg, lam_own, lam_partner)
        )
    )
    if r == "sampled":
        model = SampledModel.robot_robot(params, duration_s=n_samples * 0.01)
        return sampled_moments(model, b1, b2, l1, l2)[0]
    if r == "dyad":
        agent, noise = joint_system(dyad_of(params), b1, b2)
        Phi, g, W = _noise_step(agent, noise, np.stack([l1, l2], -1), dt, held=False)
        mean, var, second = sampled_sums(Phi, g, W, n_samples)
        return _one_robot(mean, var, second, 0, 2, -1.0, n_samples)
    agent1 = LinearAgent.from_params(params.agent)
    noise1 = NoiseModel.create(
        own_bias_deg=b1[..., None],
        own_std_deg=nz.own_std_deg,
        partner_bias_deg=b2[..., None],
        partner_std_deg=nz.partner_std_deg,
        motor_std_Nm=nz.motor_std_Nm,
    )
    Phi, g, W = _noise_step(agent1, one_agent_noise(noise1, r), l1[..., None], dt, held=False)
    mean, var, second = sampled_sums(Phi, g, W, n_samples)
    # paper integrates q* - q (own bias as -L' delta_nu); plant integrates q - q*.
    return _one_robot(mean, var, second, 0, 1, -1.0 if r == "paper" else 1.0, n_samples)


def model_1khz(
    cost: CostParams | None = None,
    *,
    std_deg: float = 0.05,
    motor_std_Nm: float = 0.0,
    spring_Nm_per_rad: float = 17.2,
    inertia_kgm2: float = 0.008,
    rho_s: float = 0.01,
    control_period_s: float = 0.001,
    record_every: int = 10,
    n_samples: int = 1000,
    held_feedback: bool = True,
) -> SampledModel:
    """The sampled reading's model (:mod:`soie.sampled`) with the settings of :func:`dyad_1khz`.

    Parameters
    ----------
    cost : CostParams, optional
        Both robots' Q, R and bounds of lambda (``CostParams()``).
    std_deg, motor_std_Nm, spring_Nm_per_rad, inertia_kgm2, rho_s, control_period_s, \
record_every, n_samples, held_feedback
        As in :func:`dyad_1khz`.

    Returns
    -------
    SampledModel
    """
    c = CostParams() if cost is None else cost
    agent_p = AgentParams(
        inertia_kgm2=inertia_kgm2,
        coupling_stiffness_Nm_per_rad=spring_Nm_per_rad,
        coupling_damping_Nms_per_rad=0.0,
        rho_s=rho_s,
    )
    member = DyadMember(agent=agent_p, sensing_std_deg=std_deg, motor_std_Nm=motor_std_Nm, cost=c)
    dyad = Dyad(own=member, partner=member, haptic_std_deg=0.0, bias_sides="same")
    return SampledModel(
        dyad=dyad,
        period_s=control_period_s,
        record_every=record_every,
        n_samples=n_samples,
        held_feedback=held_feedback,
    )


def best_response_1khz(
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    partner_lam: ArrayLike,
    *,
    cost: CostParams | None = None,
    grid_points: int = 101,
    **options: Any,
) -> tuple[FloatArray, FloatArray]:
    """Robot 1's lambda minimising its plant cost (exact, the sampled model), partner held.

    The cost is the sampled reading's (:func:`soie.sampled.sampled_costs` of
    :func:`model_1khz`, equal to :func:`dyad_1khz`'s to rtol 1e-12); the search is
    :func:`soie.responses.best_responses` (grid over the cost's bounds, four zoom levels,
    parabolic polish), batched over C conditions.

    Parameters
    ----------
    own_bias_deg, partner_bias_deg, partner_lam : array_like, shape (C,)
        Robot 1's and robot 2's sensing biases (deg) and robot 2's lambda.
    cost : CostParams, optional
        Q, R and the bounds of lambda (``CostParams()``).
    grid_points : int
        Points of the first grid.
    **options
        Keyword arguments of :func:`dyad_1khz` (motor_std_Nm, std_deg, ...).

    Returns
    -------
    lam, cost : ndarray, shape (C,)
        The best lambda and robot 1's Jbar on the 100 Hz samples there.
    """
    b1, b2, lp = (
        np.atleast_1d(np.asarray(v, dtype=float))
        for v in (own_bias_deg, partner_bias_deg, partner_lam)
    )
    if not (b1.shape == b2.shape == lp.shape) or b1.ndim != 1:
        raise InputError("biases and partner lambdas must be 1-D arrays of one length")
    model = model_1khz(cost, **options)

    def costs(l1: Any, l2: Any, o: Any, p: Any) -> tuple[FloatArray, FloatArray]:
        return sampled_costs(model, l1, l2, o, p)

    lam, value, _ = best_responses(model.dyad, 0, lp, b1, b2, None, None, grid_points, costs=costs)
    return np.asarray(lam, dtype=float), np.asarray(value, dtype=float)


def equilibrium_1khz(
    biases_deg: ArrayLike,
    *,
    start: ArrayLike | None = None,
    cost: CostParams | None = None,
    tol: float = 1e-6,
    max_iter: int = 60,
    **options: Any,
) -> tuple[FloatArray, int]:
    """The fixed point of the two robots' exact plant best responses on a bias grid.

    Entry (i, j) is robot 1's lambda when robot 1 has bias ``biases[i]`` and robot 2
    ``biases[j]``; robot 2's lambda in that condition is entry (j, i). Jacobi iteration
    ``L <- BR(L')`` from ``start`` until no entry moves by more than ``tol``.

    Parameters
    ----------
    biases_deg : array_like, shape (B,)
        The biases, deg.
    start : array_like, shape (B, B), optional
        Initial map (0.5 everywhere by default).
    cost : CostParams, optional
        Q, R and the bounds of lambda.
    tol : float
        Convergence tolerance on lambda.
    max_iter : int
        Iterations at most.
    **options
        Keyword arguments of :func:`dyad_1khz`.

    Returns
    -------
    lam : ndarray, shape (B, B)
        The map of fixed-point lambdas.
    iterations : int
        Iterations used (``max_iter`` when it did not converge).
    """
    b = np.asarray(biases_deg, dtype=float)
    B = b.size
    L = np.full((B, B), 0.5) if start is None else np.array(start, dtype=float)
    b1 = np.repeat(b, B)
    b2 = np.tile(b, B)
    for it in range(1, int(max_iter) + 1):
        new, _ = best_response_1khz(b1, b2, L.T.ravel(), cost=cost, **options)
        new = new.reshape(B, B)
        step = float(np.max(np.abs(new - L)))
        L = new
        if step <= tol:
            return L, it
    return L, int(max_iter)
