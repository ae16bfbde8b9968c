"""Readings: named choices of the model that computes lambda* (SPEC §2b).

The paper's eq_mean, ``dm/dt = Abar m - B L' delta_nu + B H delta_mu``, enters both biases as
positive numbers, so that the own bias and the partner's haptic bias push the error in
opposite directions. The simulated Hi5 dyad does not work that way: each robot tracks
``eta + nu`` (e:vis) and the spring pulls it toward its partner (e:torque), so its error obeys
``dz/dt = Abar z + B L' nu + B H z~`` with ``z~`` the partner's error. Which model picks the
impedance is therefore a choice, made by name wherever a lambda is computed
(:func:`soie.optimize.optimal_impedance`, :func:`soie.impedance_map.impedance_map`, the
command line's ``--reading``):

``paper``
    eq_mean as written (the paper's text, Methods): the held torque noise has mean
    ``-L' delta_nu + H delta_mu``. With K = D = 0 the steady mean error is
    ``(h delta_mu - l delta_nu) / (h + l)``. The default, and the reproduction tables' model.
``plant``
    The one-agent model with the plant's signs: mean ``+L' delta_nu + H delta_mu`` (today's
    model with the own bias negated). delta_mu is the partner's sensing bias with its sign,
    taken as an exogenous disturbance; with K = D = 0 the steady mean error is
    ``(h delta_mu + l delta_nu) / (h + l)``. On the diagonal (equal biases, equal lambdas)
    the partner's error equals its bias at every lambda, and the reading is exact there.
``dyad``
    Both agents modelled (:mod:`soie.joint`, ``bias_sides="same"``): the partner's error is
    computed, not assumed. ``params.noise.partner_bias_deg`` / ``partner_std_deg`` are the
    partner's own sensing noise; the haptic channel keeps Table I's sigma_mu
    (:data:`DYAD_HAPTIC_STD_DEG`); both agents get ``params.noise.motor_std_Nm`` and the own
    agent's plant and cost. Each robot's lambda is the fixed point of the two best
    responses (:mod:`soie.equilibrium`); a map entry (own b1, partner b2) is the own robot's
    lambda at the fixed point of the pair (b1, b2).
``sampled``
    The two-agent model sampled as the device is (:mod:`soie.sampled`): the noise and the
    feedback torque held over each control period (1 ms by default, or the rig's), the
    plant's spring and partner (the other robot, with the relaxed hand when the run has
    it; the human partner model in the human-robot experiment), motor noise defaulting to
    :data:`DEFAULT_MOTOR_STD_NM` (never 0), the cost summed at the record's 100 Hz samples
    over the trial's horizon. The reading for running SOIE on a device.

No reading carries a constant fitted to the paper's numbers.

The disturbance
---------------
Without a disturbance that feedback must reject, "optimal for the plant" means nothing: with
perfect feedforward, zero initial error and no motor noise, lambda = 0 on both robots gives
zero cost (docs/readings.md). Table I's commented-out rows (in the paper's source, not its
text) give one: the trajectory-noise covariance ``Sigma_zeta = diag(0.035, 0.00035) rad^2``,
and the relaxed wrist's stiffness and viscosity 1.28 Nm/rad, 0.064 Nm s/rad. Sigma_zeta is
not a torque. We read it as the covariance of a trajectory (position, velocity) disturbance
of the relaxed hand, which the hand's viscoelasticity turns into a torque on the handle::

    sigma_zeta = sqrt(k_w^2 Sigma_zeta[0, 0] + b_w^2 Sigma_zeta[1, 1])
               = sqrt(1.28^2 0.035 + 0.064^2 0.00035) = 0.2395 Nm

(:data:`DEFAULT_MOTOR_STD_NM`; its velocity entry adds 1e-6 Nm). It is the motor-noise
std sigma_zeta of ``params.noise.motor_std_Nm``: one zero-mean Gaussian sample per step,
held over the step (per 10 ms step of the SOIE models, per 1 ms control period in the
simulated plant, :mod:`soie.sim.dyad`), on each robot. The plant and the models are given
the same number; a model on the 10 ms grid therefore sees about 10 times the plant's noise
variance. It is one reading of a commented row, kept as a named parameter
(``--motor-std``), not a measured value.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from soie._errors import InputError
from soie.joint import Dyad
from soie.model import NoiseModel
from soie.params import SOIEParams

__all__ = [
    "DEFAULT_MOTOR_STD_NM",
    "DYAD_HAPTIC_STD_DEG",
    "READINGS",
    "SIGMA_ZETA_RAD2",
    "TEN_MS_READINGS",
    "TWO_AGENT_READINGS",
    "WRIST_DAMPING_NMS_PER_RAD",
    "WRIST_STIFFNESS_NM_PER_RAD",
    "Reading",
    "check_reading",
    "describe",
    "dyad_of",
    "one_agent_noise",
]

#: The readings, by name; the first is the default.
READINGS: tuple[str, ...] = ("paper", "plant", "dyad", "sampled")

#: The readings of the paper's 10 ms model grid (the sampled reading is the device's):
#: ``soie explain`` fits the paper's settings under these.
TEN_MS_READINGS: tuple[str, ...] = ("paper", "plant", "dyad")

#: The readings that model both agents (a fixed point of two best responses).
TWO_AGENT_READINGS: tuple[str, ...] = ("dyad", "sampled")

Reading = Literal["paper", "plant", "dyad", "sampled"]

#: Table I, commented-out row (the paper's source, not its text): the trajectory-noise
#: covariance diag(position, velocity), rad^2 as printed (the velocity entry is rad^2/s^2).
SIGMA_ZETA_RAD2: tuple[float, float] = (0.035, 0.00035)
#: Table I, commented-out rows: a relaxed wrist's stiffness k, Nm/rad, and viscosity b, Nm s/rad.
WRIST_STIFFNESS_NM_PER_RAD = 1.28
WRIST_DAMPING_NMS_PER_RAD = 0.064

#: Motor-noise std sigma_zeta, Nm, that the robot-robot plant and every model share by
#: default: Sigma_zeta read as the relaxed hand's trajectory disturbance, turned into a
#: torque by the wrist's viscoelasticity (module docstring): 0.2395 Nm.
DEFAULT_MOTOR_STD_NM: float = math.sqrt(
    (WRIST_STIFFNESS_NM_PER_RAD**2) * SIGMA_ZETA_RAD2[0]
    + (WRIST_DAMPING_NMS_PER_RAD**2) * SIGMA_ZETA_RAD2[1]
)

#: Std of the haptic channel noise on the spring in the ``dyad`` reading, deg per sample:
#: Table I's sigma_mu, the default of :class:`soie.joint.Dyad`.
DYAD_HAPTIC_STD_DEG: float = 0.05

_DESCRIPTIONS: dict[str, str] = {
    "paper": (
        "eq_mean as the paper writes it (text, Methods): torque-noise mean "
        "-L' delta_nu + H delta_mu, both biases positive, so the own and the partner's bias "
        "push the error in opposite directions."
    ),
    "plant": (
        "The one-agent model with the simulated plant's signs (derived from e:vis and "
        "e:torque, SPEC §2b): mean +L' delta_nu + H delta_mu, the partner's sensing bias "
        "with its sign taken as an exogenous haptic disturbance."
    ),
    "dyad": (
        "Both robots modelled (soie.joint, same-sign sides; the text's 'the human control "
        "can be modelled similarly', SPEC §3): the partner's error is computed and each "
        "lambda is the fixed point of the two best responses."
    ),
    "sampled": (
        "The two-agent model sampled as the device is (soie.sampled): noise and feedback "
        "torque held over each control period (1 ms), the plant's spring and partner, motor "
        "noise sigma_zeta, the cost at the record's 100 Hz samples over the trial; the "
        "reading for running SOIE on a device."
    ),
}


def check_reading(name: object) -> str:
    """The reading ``name``, checked.

    Parameters
    ----------
    name : str
        One of :data:`READINGS`.

    Returns
    -------
    str
        ``name``; anything else raises :class:`~soie.InputError` naming the choices.
    """
    if not isinstance(name, str) or name not in READINGS:
        raise InputError(f"unknown reading {name!r}: choose one of {', '.join(READINGS)}")
    return name


def describe(name: str) -> str:
    """One sentence on a reading: what it computes and where it comes from.

    Parameters
    ----------
    name : str
        One of :data:`READINGS`.

    Returns
    -------
    str
        The sentence (text of the paper, or derived from the plant / the paper's source).
    """
    return _DESCRIPTIONS[check_reading(name)]


def one_agent_noise(noise: NoiseModel, reading: str) -> NoiseModel:
    """The noise that the one-agent model of a reading integrates.

    ``paper`` returns ``noise`` itself (the same object: its bits are today's). ``plant``
    negates the own bias, so that the held torque noise has mean ``+L' delta_nu + H
    delta_mu``. ``dyad`` is not a one-agent reading.

    Parameters
    ----------
    noise : NoiseModel
        Noise of a batch of conditions, deg and Nm (any shapes).
    reading : {"paper", "plant"}
        The reading.

    Returns
    -------
    NoiseModel
        The noise to give :func:`soie.search.optimize_conditions` (same shapes).
    """
    r = check_reading(reading)
    if r == "paper":
        return noise
    if r == "plant":
        return NoiseModel(
            own_bias_deg=np.negative(noise.own_bias_deg),
            own_std_deg=noise.own_std_deg,
            partner_bias_deg=noise.partner_bias_deg,
            partner_std_deg=noise.partner_std_deg,
            motor_std_Nm=noise.motor_std_Nm,
        )
    raise InputError(f"the {r} reading models both agents: it has no one-agent noise")


def dyad_of(params: SOIEParams) -> Dyad:
    """The two-agent problem of the ``dyad`` reading for one-agent parameters.

    Parameters
    ----------
    params : SOIEParams
        ``noise.own_*``: the own robot's sensing noise; ``noise.partner_bias_deg`` and
        ``partner_std_deg``: the partner's own sensing noise, deg; ``noise.motor_std_Nm``:
        both robots' motor noise, Nm; the partner has the own agent's plant and cost.

    Returns
    -------
    Dyad
        ``bias_sides="same"``, haptic channel std :data:`DYAD_HAPTIC_STD_DEG`.
    """
    return Dyad.from_params(params, haptic_std_deg=DYAD_HAPTIC_STD_DEG, bias_sides="same")
