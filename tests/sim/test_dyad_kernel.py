"""The compiled 1 kHz loop of simulate_dyad: the Python loop's bits, and each trial its own."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from soie.control import SafetyLimits
from soie.sim import dyad_kernel
from soie.sim.dyad import DyadParams, DyadResult, observe_steps, simulate_dyad
from soie.sim.hi5 import Hi5Params
from soie.sim.target import ROBOT_ROBOT_TARGET

pytestmark = pytest.mark.skipif(not dyad_kernel.AVAILABLE, reason="numba is not installed")

N, STEPS = 12, 3000
RNG = np.random.default_rng(7)
T0 = RNG.uniform(0.0, 10.0, N)
K = RNG.uniform(5.0, 60.0, (N, 2))
NU = RNG.normal(0.0, 0.02, (STEPS, N, 2))
MOTOR = RNG.normal(0.0, 0.5, (STEPS, N, 2))
TORQUE = RNG.normal(0.0, 0.05, (STEPS, N, 2))

#: Each case drives one branch of the loop: saturation (a 2 Nm limit), watchdog trips and
#: recoveries (an angle limit the target's swing crosses), a motor weaker than the limit,
#: encoder quantisation, torque-sensor and motor noise.
CASES = {
    "plain": {"params": DyadParams()},
    "noisy, saturating, tripping": {
        "params": DyadParams(
            motor_std_Nm=0.5,
            limits=SafetyLimits(max_torque_Nm=2.0, max_angle_rad=0.3, recovery_cycles=20),
        ),
        "motor_noise_Nm": MOTOR,
        "torque_noise_Nm": TORQUE,
    },
    "weak motor, encoder": {
        "params": DyadParams(
            hi5=Hi5Params(encoder_resolution_rad=1e-4, motor_max_torque_Nm=1.0),
            feedforward=False,
        )
    },
}


def _run(
    python: bool, idx: slice | list[int], case: dict, monkeypatch: pytest.MonkeyPatch
) -> DyadResult:
    monkeypatch.setenv("SOIE_DYAD_PYTHON", "1" if python else "0")
    kw = {k: (v[:, idx] if isinstance(v, np.ndarray) else v) for k, v in case.items()}
    return simulate_dyad(
        ROBOT_ROBOT_TARGET.at(T0[idx]), K[idx], 0.01 * K[idx], NU[:, idx], duration_s=3.0, **kw
    )


def _assert_same(a: DyadResult, b: DyadResult, rows: slice | list[int] = slice(None)) -> None:
    for f in dataclasses.fields(DyadResult):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name != "time_s":
            y = (
                y[..., rows, :]
                if y.ndim == 3
                else y[rows]
                if f.name
                in (
                    "stiffness_Nm_per_rad",
                    "damping_Nms_per_rad",
                    "saturated_steps",
                    "watchdog_trips",
                )
                else y[:, rows]
            )
        np.testing.assert_array_equal(x, y, err_msg=f.name)


@pytest.mark.parametrize("name", list(CASES))
def test_compiled_loop_gives_the_python_loops_bits(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    case = CASES[name]
    ref = _run(True, slice(None), case, monkeypatch)
    got = _run(False, slice(None), case, monkeypatch)
    _assert_same(ref, got)
    if name == "noisy, saturating, tripping":
        # the branches were taken
        assert ref.saturated_steps.sum() > 0 and ref.watchdog_trips.sum() > 0


@pytest.mark.parametrize("name", list(CASES))
def test_a_trials_bits_do_not_depend_on_the_batch(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    case = CASES[name]
    full = _run(False, slice(None), case, monkeypatch)
    for i in (0, 5, 11):
        alone = _run(False, [i], case, monkeypatch)
        _assert_same(alone, full, [i])


def test_a_step_hook_runs_the_python_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    case = CASES["plain"]
    seen: list[float] = []
    monkeypatch.setenv("SOIE_DYAD_PYTHON", "0")
    with observe_steps(lambda t, q, tau, tripped: seen.append(t)):
        hooked = simulate_dyad(ROBOT_ROBOT_TARGET.at(T0), K, 0.01 * K, NU, duration_s=3.0, **case)
    assert len(seen) == STEPS
    _assert_same(hooked, _run(False, slice(None), case, monkeypatch))
