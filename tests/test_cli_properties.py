"""Property tests: any input either works or is refused with one clear line and exit 2.

Hypothesis draws arbitrary floats (NaN, infinities, negatives, huge and tiny values) for
the parameter objects, and arbitrary flag values for ``soie optimize`` and
``soie session``. The contract (README): a bad value ends with one line on stderr and exit
status 2, never a traceback and never a warning; a good one gives a valid result. The
commands run in a subprocess, as a user runs them, so that a RuntimeWarning reaching
stderr (an overflow giving a fake optimum) fails the test. Example counts are modest (60
for the objects, 25 for the commands) and the optimisation horizon short
(--horizon 0.1 --dt 0.01) to keep this fast.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import subprocess
import sys
from dataclasses import fields
from typing import Any

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from soie._errors import InputError
from soie.params import RANGES, AgentParams, CostParams, NoiseParams

SETTINGS = settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
#: A subprocess costs about half a second (the imports), so the commands get fewer examples.
COMMAND_SETTINGS = settings(SETTINGS, max_examples=25)

#: Any float, with the awkward ones made likely.
ANY_FLOAT = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, -1.0, 1e-300, 1e300, math.nan, math.inf, -math.inf]),
    st.floats(min_value=-10.0, max_value=10.0),
    # The edges of the physical ranges, where overflow would start if the bounds were loose.
    st.sampled_from(sorted({b for r in RANGES.values() for b in r} | {1e150, -1e150, 181.0})),
)


def _one_line(msg: str) -> bool:
    return bool(msg) and len(msg.splitlines()) == 1


def _check_object(cls: type, values: dict[str, float]) -> None:
    try:
        obj = cls(**values)
    except InputError as exc:
        assert _one_line(str(exc)), str(exc)
        return
    for f in fields(obj):
        v = getattr(obj, f.name)
        assert isinstance(v, float) and math.isfinite(v), (f.name, v)


def _field_values(cls: type) -> st.SearchStrategy[dict[str, float]]:
    names = [f.name for f in fields(cls)]
    return st.fixed_dictionaries({}, optional=dict.fromkeys(names, ANY_FLOAT))


@SETTINGS
@given(_field_values(NoiseParams))
def test_noise_params_construct_valid_or_refuse(values: dict[str, float]) -> None:
    _check_object(NoiseParams, values)
    with contextlib.suppress(InputError):
        n = NoiseParams(**values)
        assert n.own_std_deg >= 0 and n.partner_std_deg >= 0 and n.motor_std_Nm >= 0


@SETTINGS
@given(_field_values(AgentParams))
def test_agent_params_construct_valid_or_refuse(values: dict[str, float]) -> None:
    _check_object(AgentParams, values)
    with contextlib.suppress(InputError):
        a = AgentParams(**values)
        assert a.inertia_kgm2 > 0 and a.rho_s >= 0
        assert a.stiffness_Nm_per_rad >= 0 and a.damping_Nms_per_rad >= 0


@SETTINGS
@given(_field_values(CostParams))
def test_cost_params_construct_valid_or_refuse(values: dict[str, float]) -> None:
    _check_object(CostParams, values)
    with contextlib.suppress(InputError):
        c = CostParams(**values)
        assert c.horizon_s > 0 and c.dt_s > 0 and c.lambda_min < c.lambda_max
        assert c.n_steps >= 1


def _run(argv: list[str]) -> tuple[int, str, str]:
    """``soie ARGV`` in a fresh interpreter; its exit status, stdout and stderr."""
    env = dict(os.environ, PYTHONWARNINGS="default")  # every warning shown, as a user sees it
    proc = subprocess.run(
        [sys.executable, "-m", "soie", *argv],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    return proc.returncode, proc.stdout, proc.stderr


def _text(x: float) -> str:
    return repr(x) if not math.isnan(x) else "nan"


#: Flag text: mostly numbers (a plausible range weighted up), sometimes not a number.
FLAG_VALUE = st.one_of(
    ANY_FLOAT.map(_text),
    st.floats(min_value=0.0, max_value=50.0).map(_text),
    st.floats(min_value=0.0, max_value=50.0).map(_text),
    st.sampled_from(["", "abc", "1e", "--", "0x10", "1,5", " 2"]),
)
OPTIMIZE_FLAGS = [
    "--own-bias",
    "--partner-bias",
    "--own-std",
    "--partner-std",
    "--motor-std",
    "--inertia",
    "--coupling-stiffness",
    "--coupling-damping",
    "--stiffness",
    "--damping",
    "--rho",
    "--effort-weight",
]


def _assert_contract(rc: int, out: str, err: str) -> dict[str, Any] | None:
    assert rc in (0, 2), (rc, err)
    if rc == 2:
        assert len(err.splitlines()) == 1 and err.startswith("soie: error:"), err
        return None
    assert err == ""
    lines = out.splitlines()
    assert len(lines) == 1
    return json.loads(lines[0])


@COMMAND_SETTINGS
@given(
    chosen=st.dictionaries(st.sampled_from(OPTIMIZE_FLAGS), FLAG_VALUE, max_size=5),
    horizon=st.sampled_from(["0.1", "0.1", "0.1", "0.05", "0.13", "-0.1", "nan"]),
    dt=st.sampled_from(["0.01", "0.01", "0.01", "0.03", "0", "inf"]),
)
def test_optimize_works_or_exits_2_with_one_line(
    chosen: dict[str, str], horizon: str, dt: str
) -> None:
    argv = ["optimize", "--horizon", horizon, "--dt", dt, "--json"]
    for flag, value in chosen.items():
        argv += [f"{flag}={value}"]  # '=' so that values like '--' or '-1' stay values
    rc, out, err = _run(argv)
    d = _assert_contract(rc, out, err)
    if d is not None:
        assert 0.0 <= d["lambda"] <= 1.0
        assert d["stiffness_Nm_per_rad"] == pytest.approx(d["lambda"] * 180.0 / math.pi)


@COMMAND_SETTINGS
@given(
    speed=FLAG_VALUE,
    trials=st.one_of(st.integers(-3, 100).map(str), st.sampled_from(["x", "", "1.5"])),
    participant=st.one_of(
        st.sampled_from(["P01", "P12", "P13", "P0", "x", "", "../P01", "P-1"]),
        # A command line cannot carry a NUL byte (the OS refuses it before soie runs).
        st.text(alphabet=st.characters(blacklist_characters="\x00"), max_size=8),
    ),
    cohort=st.one_of(st.integers(-2, 30).map(str), st.just("q")),
)
def test_session_flags_are_validated_before_anything_runs(
    tmp_path_factory: pytest.TempPathFactory,
    speed: str,
    trials: str,
    participant: str,
    cohort: str,
) -> None:
    with contextlib.suppress(ValueError):
        # A valid slow pacing waits its speed-scaled rest (8 s / speed) before it opens the
        # device: that wait is the behaviour asked for, not a validation path.
        assume(not (0 < float(speed) < 0.5))
    store = tmp_path_factory.mktemp("props")
    argv = [
        "session",
        "run",
        f"--participant={participant}",
        f"--store={store}",
        f"--speed={speed}",
        f"--trials={trials}",
        f"--cohort={cohort}",
        "--device=udp://127.0.0.1:9",  # nothing answers: a valid command fails at connect
        "--json",
    ]
    rc, out, err = _run(argv)
    # Never 0: either a flag is refused, or the device does not answer (also exit 2).
    assert rc == 2 and _assert_contract(rc, out, err) is None


@pytest.mark.parametrize(
    ("flag", "value"),
    [
        ("--partner-bias", "1e200"),
        ("--own-bias", "1e308"),
        ("--own-std", "1e200"),
        ("--motor-std", "1e200"),
        ("--inertia", "1e-300"),
        ("--coupling-stiffness", "1e300"),
    ],
)
def test_values_past_the_physical_range_are_refused_not_optimised(flag: str, value: str) -> None:
    # Before the ranges, these exited 0 with lambda = 0 and cost null after a screen of
    # overflow warnings: a fake optimum.
    rc, out, err = _run(["optimize", f"{flag}={value}", "--json"])
    assert rc == 2 and out == ""
    assert len(err.splitlines()) == 1 and "must be in [" in err, err


def test_the_range_edges_are_accepted_without_warnings() -> None:
    edges = [
        "--own-bias=180",
        "--partner-bias=-180",
        "--own-std=180",
        "--partner-std=180",
        "--motor-std=1000",
        "--inertia=1e-05",
        "--coupling-stiffness=100000",
        "--stiffness=100000",
        "--damping=10000",
        "--rho=10",
    ]
    rc, out, err = _run(["optimize", *edges, "--json"])
    assert (rc, err) == (0, "")
    d = json.loads(out)
    assert math.isfinite(d["cost"]) and 0.0 <= d["lambda"] <= 1.0
