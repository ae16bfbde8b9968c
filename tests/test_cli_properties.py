"""Property tests: any input either works or is refused with one clear line and exit 2.

Hypothesis draws arbitrary floats (NaN, infinities, negatives, huge and tiny values) for
the parameter objects, and arbitrary flag values for ``soie optimize`` and
``soie session``. The contract (README): a bad value ends with one line on stderr and exit
status 2, never a traceback and never a warning; a good one gives a valid result. Each
command runs in a process of its own, as a user runs it (``python -m soie``, every warning
shown), so that a RuntimeWarning reaching stderr (an overflow giving a fake optimum) fails
the test: the process is forked from one interpreter that imported soie once (``_SERVER``),
which takes the half second of imports out of every example. Example counts are modest (60
for the objects, 25 for the commands) and the optimisation horizon short
(--horizon 0.1 --dt 0.01) to keep this fast.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import select
import subprocess
import sys
import textwrap
from collections.abc import Iterator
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
#: Each command is a process of its own, so the commands get fewer examples.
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


#: A fork server: one interpreter (``python -c``, apart from pytest's) imports the command
#: line once, then runs each command line in a child forked from it, as ``python -m soie``
#: runs it (``runpy``, ``sys.argv``, its exit status), with the child's file descriptors 1
#: and 2 sent to files, so that every byte a command writes to stdout or stderr (a warning
#: included) is what the test reads. Each child starts from the state of a fresh interpreter
#: that has imported the package (its own warning registry, numpy state, caches), so the
#: examples do not see each other; what the imports alone print is reported once, at start,
#: where a fresh interpreter would have printed it before each command.
_SERVER = textwrap.dedent(
    """
    import json, os, signal, sys, tempfile, time
    LIMIT_S = float(sys.argv[1])

    def capture_imports():
        # What the commands tested here import: the parser (every command's module), the
        # core, the session. Only the imports: nothing is computed before a command.
        import soie.cli, soie.optimize, soie.params, soie.session.run  # noqa: F401
        soie.cli.build_parser()

    with tempfile.TemporaryFile() as f:
        saved = os.dup(2)
        os.dup2(f.fileno(), 2)
        try:
            capture_imports()
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
        f.seek(0)
        imports_err = f.read().decode(errors="replace")
    reply = sys.__stdout__
    print(json.dumps({"imports_stderr": imports_err}), file=reply, flush=True)
    for line in sys.stdin:
        argv = json.loads(line)
        with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
            pid = os.fork()
            if pid == 0:
                os.setpgid(0, 0)  # its own group: a timeout ends it and what it started
                os.dup2(out.fileno(), 1)
                os.dup2(err.fileno(), 2)
                rc = 1
                try:
                    if isinstance(argv, dict):  # the runner's own check: code, not a command
                        exec(argv["exec"], {"__name__": "__main__"})
                    else:
                        import runpy
                        sys.argv = ["soie", *argv]
                        runpy.run_module("soie", run_name="__main__", alter_sys=True)
                    rc = 0
                except SystemExit as exc:
                    code = exc.code
                    if code is None:
                        rc = 0
                    elif isinstance(code, int):
                        rc = code
                    else:
                        print(code, file=sys.stderr)
                        rc = 1
                except BaseException:
                    import traceback
                    traceback.print_exc()
                finally:
                    import atexit, gc
                    atexit._run_exitfuncs()
                    gc.collect()
                    sys.stdout.flush()
                    sys.stderr.flush()
                    os._exit(rc)
            deadline = time.monotonic() + LIMIT_S
            while True:
                done, status = os.waitpid(pid, os.WNOHANG)
                if done:
                    break
                if time.monotonic() > deadline:  # as subprocess.run(timeout=...) ends it
                    os.killpg(pid, signal.SIGKILL)
                    done, status = os.waitpid(pid, 0)
                    break
                time.sleep(0.005)
            out.seek(0)
            err.seek(0)
            result = [os.waitstatus_to_exitcode(status), out.read().decode(), err.read().decode()]
        print(json.dumps(result), file=reply, flush=True)
    """
)


#: A command's wall-clock limit, s (the one-subprocess-per-example runner's timeout).
TIMEOUT_S = 120


class _Soie:
    """``soie ARGV`` run as a user runs it, each in its own process (:data:`_SERVER`)."""

    def __init__(self) -> None:
        env = dict(os.environ, PYTHONWARNINGS="default")  # every warning shown, as a user sees it
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _SERVER, str(TIMEOUT_S)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        hello = json.loads(self._reply(120))
        # A fresh interpreter would print these before every command's own stderr.
        assert hello["imports_stderr"] == "", hello["imports_stderr"]

    def _reply(self, timeout: float) -> str:
        assert self.proc.stdout is not None
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        assert ready, f"no reply from the command line within {timeout} s"
        line = self.proc.stdout.readline()
        assert line, "the fork server ended"
        return line

    def __call__(self, argv: list[str] | dict[str, str]) -> tuple[int, str, str]:
        """``soie ARGV``; its exit status, stdout and stderr (``{"exec": code}``: the code)."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(json.dumps(argv) + "\n")
        self.proc.stdin.flush()
        rc, out, err = json.loads(self._reply(TIMEOUT_S + 30))
        assert rc != -9, f"soie {argv} ran past {TIMEOUT_S} s"
        return int(rc), out, err

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


@pytest.fixture(scope="module")
def soie_cli() -> Iterator[_Soie]:
    cli = _Soie()
    yield cli
    cli.close()


def test_the_fork_server_shows_what_a_fresh_interpreter_shows(soie_cli: _Soie) -> None:
    # The runner must not hide what the contract is about: a warning raised by a command
    # reaches the captured stderr, a traceback too, and each child starts fresh (a warning
    # shown in one example is shown again in the next, as in a new interpreter).
    code = (
        "import os, warnings, numpy as np\n"
        "np.exp(np.array([1000.0]))\n"  # an overflow: RuntimeWarning under 'default'
        "warnings.warn('late', RuntimeWarning)\n"
        "os.write(1, b'fd\\n')\n"
        "print('x')\n"
    )
    for _ in range(2):  # shown in each child, as in each fresh interpreter
        rc, out, err = soie_cli({"exec": code})
        assert rc == 0 and out == "fd\nx\n"
        assert "RuntimeWarning: overflow" in err and "RuntimeWarning: late" in err
    rc, out, err = soie_cli({"exec": "raise ValueError('boom')"})
    assert rc == 1 and "Traceback" in err and "ValueError: boom" in err
    rc, out, err = soie_cli({"exec": "raise SystemExit(2)"})
    assert (rc, out, err) == (2, "", "")
    rc, out, err = soie_cli(["--help"])
    assert rc == 0 and "usage" in out and err == ""
    rc, out, err = soie_cli(["optimize", "--horizon=nan", "--json"])
    assert rc == 2 and out == "" and len(err.splitlines()) == 1
    assert err.startswith("soie: error:")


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
    soie_cli: _Soie, chosen: dict[str, str], horizon: str, dt: str
) -> None:
    argv = ["optimize", "--horizon", horizon, "--dt", dt, "--json"]
    for flag, value in chosen.items():
        argv += [f"{flag}={value}"]  # '=' so that values like '--' or '-1' stay values
    rc, out, err = soie_cli(argv)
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
    soie_cli: _Soie,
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
    rc, out, err = soie_cli(argv)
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
def test_values_past_the_physical_range_are_refused_not_optimised(
    soie_cli: _Soie, flag: str, value: str
) -> None:
    # Before the ranges, these exited 0 with lambda = 0 and cost null after a screen of
    # overflow warnings: a fake optimum.
    rc, out, err = soie_cli(["optimize", f"{flag}={value}", "--json"])
    assert rc == 2 and out == ""
    assert len(err.splitlines()) == 1 and "must be in [" in err, err


def test_the_range_edges_are_accepted_without_warnings(soie_cli: _Soie) -> None:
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
    rc, out, err = soie_cli(["optimize", *edges, "--json"])
    assert (rc, err) == (0, "")
    d = json.loads(out)
    assert math.isfinite(d["cost"]) and 0.0 <= d["lambda"] <= 1.0
