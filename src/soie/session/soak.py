"""The soak harness of the device link: sessions through a faulty loopback link.

:class:`LoopbackRig` runs the simulated Hi5 server
(:class:`soie.device.sim_server.SimHi5Server`) and, when rates are given, the fault proxy
(:class:`soie.device.faults.FaultProxy`) in front of it, in a child process, so their
1 kHz threads do not share the controller's interpreter lock.

:func:`fault_report` runs the controller loop through that rig for a few seconds of
trials, records them into a temporary session store exactly as ``soie session run`` does
(:func:`soie.session.record.run_device_trial`), and compares every recorded sample with
what the server sent; :func:`fault_table` is the table of ``docs/device.md``, one report
per row of :data:`FAULT_TABLE_ROWS`.
"""

from __future__ import annotations

import contextlib
import json
import math
import select
import subprocess
import sys
import tempfile
from dataclasses import asdict
from types import TracebackType
from typing import Any

import numpy as np

from soie._errors import InputError
from soie.data.store import SessionStore
from soie.device.faults import FaultRates
from soie.device.rig_child import rig_child  # noqa: F401  (its former home)
from soie.device.udp import UdpDevice
from soie.experiments.protocol import TrialSpec
from soie.model import DEG_PER_RAD
from soie.session.record import run_device_trial

__all__ = [
    "FAULT_TABLE_ROWS",
    "LoopbackRig",
    "fault_report",
    "fault_table",
]


# ------------------------------------------------------------------------------ the rig


class LoopbackRig:
    """The simulated Hi5 server (and a fault proxy) in a child process on 127.0.0.1.

    Parameters
    ----------
    rates : FaultRates, optional
        Put a :class:`~soie.device.faults.FaultProxy` with these rates in front of the
        server; None: no proxy.
    seed : int
        Seed of the server's start phases and of the proxy.
    log_states : bool
        Keep every STATE the server sent (returned by :meth:`finish`).
    max_seconds : float
        The child stops by itself after this long, s. 300.
    start_timeout_s : float
        How long to wait for the child to be ready, s. 60.
    realtime : bool
        Run the child's server and proxy threads under SCHED_FIFO (Linux, needs the
        privilege).

    Notes
    -----
    A context manager: the child (``python -c``, the same interpreter) starts on entry and
    is stopped, then killed if it does not stop, on exit. ``address`` is where the
    controller sends.
    """

    def __init__(
        self,
        *,
        rates: FaultRates | None = None,
        seed: int = 0,
        log_states: bool = False,
        max_seconds: float = 300.0,
        start_timeout_s: float = 60.0,
        realtime: bool = False,
    ) -> None:
        if not (math.isfinite(max_seconds) and max_seconds > 0):
            raise InputError(f"max_seconds must be > 0, got {max_seconds!r}")
        self.realtime = bool(realtime)
        self.rates = rates
        self.seed = int(seed)
        self.log_states = bool(log_states)
        self.max_seconds = float(max_seconds)
        self.start_timeout_s = float(start_timeout_s)
        self.address: tuple[str, int] = ("127.0.0.1", 0)
        self._proc: subprocess.Popen[str] | None = None
        self._result: dict[str, Any] | None = None

    @property
    def url(self) -> str:
        """``udp://HOST:PORT`` to give the controller."""
        return f"udp://{self.address[0]}:{self.address[1]}"

    def _line(self, timeout_s: float) -> dict[str, Any] | None:
        proc = self._proc
        if proc is None or proc.stdout is None:
            return None
        ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
        if not ready:
            return None
        line = proc.stdout.readline()
        return json.loads(line) if line else None

    def _order(self, msg: dict[str, Any]) -> None:
        proc = self._proc
        if proc is None or proc.stdin is None:
            raise InputError("the loopback rig is not running")
        try:
            proc.stdin.write(json.dumps(msg) + "\n")
            proc.stdin.flush()
        except (BrokenPipeError, OSError):
            raise InputError("the loopback rig has stopped") from None

    def __enter__(self) -> LoopbackRig:
        self._proc = subprocess.Popen(
            [sys.executable, "-c", "from soie.device.rig_child import rig_child; rig_child()"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        cfg = {
            "seed": self.seed,
            "log": self.log_states,
            "max_seconds": self.max_seconds,
            "realtime": self.realtime,
            "rates": None if self.rates is None else self.rates.to_dict(),
        }
        try:
            self._order(cfg)
            first = self._line(self.start_timeout_s)
        except BaseException:
            self._kill()
            raise
        if first is None or "address" not in first:
            self._kill()
            raise InputError("the loopback rig did not start")
        self.address = (str(first["address"][0]), int(first["address"][1]))
        return self

    def blackout(self, seconds: float) -> None:
        """Make the proxy drop everything for ``seconds`` (needs ``rates``).

        Parameters
        ----------
        seconds : float
            Length of the blackout, s.
        """
        if self.rates is None:
            raise InputError("a blackout needs the proxy: give rates")
        self._order({"blackout": float(seconds)})

    def finish(self, timeout_s: float = 30.0) -> dict[str, Any]:
        """Stop the child and return its counters: ``server``, ``proxy`` and ``log``.

        Parameters
        ----------
        timeout_s : float
            How long to wait for the child's answer, s.

        Returns
        -------
        dict
            ``server`` (:class:`soie.device.sim_server.ServerStats` as a dict),
            ``proxy`` (:meth:`soie.device.faults.FaultProxy.counts`, or None) and ``log``
            (seq -> the nine float fields of each STATE sent, when ``log_states``).
        """
        if self._result is not None:
            return self._result
        if self._proc is None:
            raise InputError("the loopback rig is not running")
        with contextlib.suppress(InputError):
            self._order({"stop": True})
        got = self._line(timeout_s)
        self._kill()
        if got is None:
            raise InputError("the loopback rig stopped without its counters")
        log = {int(r[0]): tuple(float(v) for v in r[1:]) for r in got.pop("log")}
        self._result = {**got, "log": log}
        return self._result

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        # Closing stdin stops the child; closing stdout too means it never blocks on
        # writing counters nobody reads.
        for f in (proc.stdin, proc.stdout):
            with contextlib.suppress(OSError):
                if f is not None:
                    f.close()
        try:
            proc.wait(10.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10.0)

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._result is None and self._proc is not None and exc_type is None:
            self.finish()
        self._kill()


# ------------------------------------------------------------------------------ the report

_VALUE_COLUMNS = (
    "target_deg",
    "robot_deg",
    "robot_velocity_deg_s",
    "human_deg",
    "interaction_torque_Nm",
    "motor_torque_Nm",
)


def fault_report(
    *,
    seconds: float = 4.0,
    rates: FaultRates | None = None,
    seed: int = 0,
    trial_s: float = 1.0,
    realtime: bool = False,
) -> dict[str, Any]:
    """Run the controller through a faulty loopback link and count what happened.

    ``round(seconds / trial_s)`` SOIE trials of the human-robot protocol (condition NS)
    run on :class:`soie.device.udp.UdpDevice` through :class:`LoopbackRig`; each is
    recorded into a temporary :class:`soie.data.store.SessionStore` by the session
    runner's code (:func:`soie.session.record.run_device_trial`). Then every recorded
    sample is
    checked: a valid one must equal, bit for bit, the STATE the server sent with that seq;
    an invalid one must hold NaN values only.

    Parameters
    ----------
    seconds : float
        Total trial time, s (> 0).
    rates : FaultRates, optional
        The proxy's fault rates (none by default: a baseline).
    seed : int
        Seed of the proxy, the server and the sensing noise.
    trial_s : float
        Length of each trial, s.
    realtime : bool
        Run the control loop, the server and the proxy under SCHED_FIFO (Linux, needs the
        privilege), so that the machine's own scheduling stalls do not add trips.

    Returns
    -------
    dict
        ``rates``; ``proxy`` (per direction: received, forwarded, dropped, corrupted, duplicated,
        delayed); ``controller_link`` (the controller side's
        :class:`~soie.device.udp.LinkStats` summed over the trials); ``server`` (the device
        side's counters); ``watchdog_trips``; ``trials``, ``trials_marked``;
        ``samples_recorded``, ``samples_invalid``, ``recorded_mismatches`` and
        ``invalid_with_values`` (both 0 when nothing was recorded wrong); ``store`` (the
        store's status: duplicates, corrupt, ...).
    """
    if not (math.isfinite(seconds) and seconds > 0 and math.isfinite(trial_s) and trial_s > 0):
        raise InputError("seconds and trial_s must be numbers > 0")
    rates = FaultRates() if rates is None else rates
    n = max(1, round(seconds / trial_s))
    k = 8.74  # the robot's SOIE stiffness in NS is about this; any positive value serves
    specs = [
        TrialSpec(
            participant=0,
            index=i,
            phase="interaction",
            block=0,
            half=0,
            trial_in_block=i,
            controller="SOIE",
            condition="NS",
            robot_noisy=True,
            human_noisy=False,
            robot_bias_deg=7.01,
            human_partner_bias_deg=2.56,
            robot_stiffness_Nm_per_rad=k,
            robot_damping_Nms_per_rad=0.01 * k,
            duration_s=float(trial_s),
        )
        for i in range(n)
    ]
    links: list[dict[str, int]] = []
    trips = dict.fromkeys(("watchdog_trips", "trips_link", "trips_overrun", "trips_sensor"), 0)
    marked = 0
    with (
        tempfile.TemporaryDirectory(prefix="soie-faults-") as tmp,
        LoopbackRig(rates=rates, seed=seed, log_states=True, realtime=realtime) as rig,
    ):
        store = SessionStore(tmp)
        sid = "fault-report"
        store.open_session(
            sid,
            protocol="fault-report",
            participant="rig",
            seed=int(seed),
            planned=[asdict(s) for s in specs],
        )
        with UdpDevice(*rig.address) as dev:
            for s in specs:
                rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(s.index,)))
                out = run_device_trial(dev, s, rng=rng, realtime=realtime)
                store.record_trial(
                    sid, s.index, out.samples, measures=out.measures, flags=out.flags
                )
                links.append({k[5:]: v for k, v in out.flags.items() if k.startswith("link_")})
                for key in trips:
                    trips[key] += int(out.flags[key])
                marked += bool(out.flags["device_fault"])
        rig_out = rig.finish()
        log: dict[int, tuple[float, ...]] = rig_out["log"]
        recorded = invalid = mismatches = invalid_values = 0
        for s in specs:
            df = store.read_trial(sid, s.index)
            recorded += len(df)
            valid = df["valid"].to_numpy()
            invalid += int((~valid).sum())
            vals = df[list(_VALUE_COLUMNS)].to_numpy()
            invalid_values += int(np.isfinite(vals[~valid]).any(axis=1).sum())
            for seq, row in zip(df["seq"].to_numpy()[valid], vals[valid], strict=True):
                sent = log.get(int(seq))
                if sent is None:
                    mismatches += 1
                    continue
                ref = np.array([sent[4], sent[0], sent[1], sent[7], sent[2], sent[3]], dtype=float)
                ref[:4] *= DEG_PER_RAD
                if not np.array_equal(row, ref):
                    mismatches += 1
        status = store.status(sid).to_dict()
    total = {key: sum(d[key] for d in links) for key in links[0]}
    return {
        "rates": rates.to_dict(),
        "seconds": float(seconds),
        "trials": n,
        "trials_marked": marked,
        **trips,
        "proxy": rig_out["proxy"],
        "controller_link": total,
        "server": rig_out["server"],
        "samples_recorded": recorded,
        "samples_invalid": invalid,
        "recorded_mismatches": mismatches,
        "invalid_with_values": invalid_values,
        "store": status,
    }


#: The rows of the table in ``docs/device.md``: (label, rates).
FAULT_TABLE_ROWS: tuple[tuple[str, FaultRates], ...] = (
    ("none", FaultRates()),
    ("drop 1 %", FaultRates(drop=0.01)),
    ("drop 5 %", FaultRates(drop=0.05)),
    ("corrupt 2 %", FaultRates(corrupt=0.02)),
    ("duplicate 5 %", FaultRates(duplicate=0.05)),
    ("delay 5 % by 5 ms", FaultRates(delay=0.05)),
    ("1 % of each", FaultRates(drop=0.01, corrupt=0.01, duplicate=0.01, delay=0.01)),
)


def fault_table(
    *, seconds: float = 4.0, seed: int = 0, trial_s: float = 1.0, realtime: bool = False
) -> str:
    """The Markdown table of ``docs/device.md``: one :func:`fault_report` per preset row.

    Parameters
    ----------
    seconds : float
        Trial time per row, s.
    seed : int
        Seed of every row.
    trial_s : float
        Trial length, s.
    realtime : bool
        As in :func:`fault_report`.

    Returns
    -------
    str
        A Markdown table: the rates set (each direction) against the counts measured.
    """
    head = (
        "| rates set (each way) | proxy: dropped / corrupted / duplicated / delayed "
        "| controller side: lost / malformed / duplicates / late / stale reads "
        "| device side: lost / malformed | watchdog trips: link / overrun "
        "| trials marked | samples recorded (invalid) | recorded wrong |\n"
        "|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for label, rates in FAULT_TABLE_ROWS:
        r = fault_report(
            seconds=seconds, rates=rates, seed=seed, trial_s=trial_s, realtime=realtime
        )
        px = r["proxy"]
        tot = {k: px["to_device"][k] + px["to_controller"][k] for k in px["to_device"]}
        c = r["controller_link"]
        d = r["server"]["commands"]
        wrong = r["recorded_mismatches"] + r["invalid_with_values"]
        lines.append(
            f"| {label} | {tot['dropped']} / {tot['corrupted']} / {tot['duplicated']} / "
            f"{tot['delayed']} | {c['lost']} / {c['malformed']} / {c['duplicates']} / "
            f"{c['late']} / {c['stale_reads']} | {d['lost']} / {d['malformed']} | "
            f"{r['trips_link']} / {r['trips_overrun']} | {r['trials_marked']} / {r['trials']} | "
            f"{r['samples_recorded']} ({r['samples_invalid']}) | {wrong} |"
        )
    return head + "\n".join(lines) + "\n"
