"""Both handles over UDP: the simulated dyad, the pair of links under faults, the watchdog.

Loopback only; each loop is a fraction of a second.
"""

from __future__ import annotations

import itertools
import math
import time
from typing import Any

import numpy as np
import pytest

from soie._errors import InputError
from soie.control.controller import ImpedanceController
from soie.control.schedule import Gains
from soie.device.faults import FaultProxy, FaultRates
from soie.device.two_handles import PairDevice, SimDyadServer, handle_addresses, run_pair_loop
from soie.sim.dyad import DyadParams, DyadPlant
from soie.sim.hi5 import RelaxedHand

GAINS = Gains(lambda_=0.5, rho_s=0.01)


def _controllers() -> list[ImpedanceController]:
    return [ImpedanceController(GAINS) for _ in range(2)]


def test_handle_addresses() -> None:
    assert handle_addresses("udp://127.0.0.1:9870") == (("127.0.0.1", 9870), ("127.0.0.1", 9871))
    with pytest.raises(InputError, match="65535"):
        handle_addresses("udp://127.0.0.1:65535")


def _run(
    rates: FaultRates | None, seconds: float = 0.6, blackout: tuple[int, float] | None = None
) -> dict[str, Any]:
    """A trial of both controllers through one fault proxy per link; what was seen."""
    with SimDyadServer(hand=True, log_states=True) as srv:
        (host, port), (_, port2) = handle_addresses(srv.url)
        with (
            FaultProxy((host, port), rates=rates, seed=1) as p1,
            FaultProxy((host, port2), rates=rates, seed=2) as p2,
            PairDevice(p1.url, second=p2.url) as dev,
        ):
            dev.start_trial()
            cs = _controllers()
            seen: list[tuple[Any, ...]] = []

            def hook(t: float, s: Any, u: tuple[float, float]) -> None:
                pk = tuple(d.last_packet for d in dev.handles)
                seen.append((pk, u, cs[0].tripped, cs[1].tripped))
                if blackout is not None and len(seen) == 100:
                    (p1, p2)[blackout[0] - 1].blackout(blackout[1])

            rt, stopped = run_pair_loop(cs, dev, seconds=seconds, on_cycle=hook)
            stats = dev.stats()
        logs = (srv.state_log(1), srv.state_log(2))
    return {"rt": rt, "stopped": stopped, "stats": stats, "seen": seen, "logs": logs}


def _nothing_garbage(out: dict[str, Any]) -> int:
    """Every packet used equals, bit for bit, the STATE the server sent with its seq."""
    used = 0
    for pk, _, _, _ in out["seen"]:
        for h in (0, 1):
            p = pk[h]
            if p is None:
                continue
            assert p.values == out["logs"][h][p.seq]
            assert all(math.isfinite(v) for v in p.values)
            used += 1
    return used


@pytest.mark.parametrize(
    ("name", "rates", "counter"),
    [
        ("drop", FaultRates(drop=0.05), "lost"),
        ("corrupt", FaultRates(corrupt=0.05), "malformed"),
        ("duplicate", FaultRates(duplicate=0.1), "duplicates"),
        ("delay", FaultRates(delay=0.1, delay_s=0.005), "late"),
    ],
)
def test_both_links_under_faults_record_nothing_garbage(
    name: str, rates: FaultRates, counter: str
) -> None:
    # The loop runs in real time, so a loaded machine runs fewer than the 600 cycles of
    # 0.6 s: the checks scale with the cycles that ran. The fault counts below need 150
    # cycles to be all but sure to be > 0: a trial that a loaded machine cut shorter is run
    # again (3 tries). At least half of the 2 x cycles handle readings must be a packet
    # that was used (the faults spoil 5-10 % of them).
    for _ in range(3):
        out = _run(rates)
        cycles = len(out["seen"])
        if cycles >= 150:
            break
    assert cycles >= 150, cycles
    assert _nothing_garbage(out) >= cycles
    # Each link counts its own faults: with 5-10 % of >= 150 STATEs faulted on each link,
    # a count of 0 has probability below 0.95**150 ~ 5e-4 per link.
    for st in out["stats"]:
        assert getattr(st, counter) > 0, (name, st)


def test_a_watchdog_trip_on_either_handle_stops_both_motors() -> None:
    for handle in (1, 2):
        out = _run(None, seconds=0.5, blackout=(handle, 0.05))
        _nothing_garbage(out)
        tripped = [(u, t1, t2) for _, u, t1, t2 in out["seen"] if (t1, t2)[handle - 1]]
        assert tripped, "a 50 ms blackout of one link trips its controller"
        # While either watchdog is tripped both motors are commanded 0 Nm.
        for u, t1, t2 in (x[1:] for x in out["seen"]):
            if t1 or t2:
                assert u == (0.0, 0.0)
        assert out["stopped"] >= len(tripped)


def test_the_simulated_dyad_is_the_simulated_experiments_plant() -> None:
    """Zero commands on both handles: the served states follow DyadPlant's exact step.

    The tolerance 1e-12 rad is rounding of one 4 x 4 matrix product (values ~0.1 rad).
    """
    with SimDyadServer(hand=True, log_states=True) as srv, PairDevice(srv.url) as dev:
        dev.start_trial()
        for _ in range(200):
            dev.read()
            dev.write((0.0, 0.0))
            time.sleep(0.001)
        logs = srv.state_log(1), srv.state_log(2)
    plant = DyadPlant.from_params(DyadParams(hand_2=RelaxedHand()))
    # Consecutive STATEs of handle 1 one tick apart with 0 Nm applied: x' = Phi x.
    seqs = sorted(logs[0])
    checked = 0
    for a, b in itertools.pairwise(seqs):
        va, vb = logs[0][a], logs[0][b]
        # (a reset puts both handles on the target: q_1 == q_2 and qdot_1 == qdot_2 exactly)
        if b != a + 1 or va[3] != 0.0 or (vb[0] == vb[7] and vb[1] == vb[8]):
            continue
        x = np.array([va[0], va[7], va[1], va[8]])
        y = plant.step(x, np.zeros(2))
        np.testing.assert_allclose([vb[0], vb[7], vb[1], vb[8]], y, rtol=0, atol=1e-12)
        checked += 1
    assert checked > 50
