"""The same map and Monte Carlo, bit for bit, in-process, on 2 processes and on dask."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from soie import (
    InputError,
    LinearAgent,
    MonteCarlo,
    NoiseModel,
    impedance_map,
    monte_carlo,
    paper_defaults,
)
from soie.parallel import parallel_map

P = paper_defaults()
B = np.arange(8.0)


@pytest.fixture(scope="module")
def dask_address():
    distributed = pytest.importorskip("dask.distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    )
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


# The process-pool checks need nothing optional; only the dask ones skip without dask.


def test_exact_map_identical_in_process_and_on_two_processes() -> None:
    one = impedance_map(B, B)
    two = impedance_map(B, B, workers=2)
    assert one.lambda_.tobytes() == two.lambda_.tobytes()
    assert one.cost.tobytes() == two.cost.tobytes()


def test_exact_map_identical_on_dask(dask_address: str) -> None:
    one = impedance_map(B, B)
    dask = impedance_map(B, B, scheduler=dask_address)
    assert one.lambda_.tobytes() == dask.lambda_.tobytes()
    assert one.cost.tobytes() == dask.cost.tobytes()


def _mc(**executor: object):
    ag = LinearAgent.from_params(P.agent)
    nz = NoiseModel.create(own_bias_deg=7.01, partner_bias_deg=2.56)
    lam = np.linspace(0.05, 0.5, 4)
    return monte_carlo(ag, nz, P.cost, lam, n_paths=300, seed=11, block_paths=100, **executor)


def test_monte_carlo_identical_in_process_and_on_two_processes() -> None:
    one, two = _mc(), _mc(workers=2)
    assert one.cost.tobytes() == two.cost.tobytes()
    assert one.cost_se.tobytes() == two.cost_se.tobytes()


def test_monte_carlo_identical_on_dask(dask_address: str) -> None:
    one, dask = _mc(), _mc(scheduler=dask_address)
    assert one.cost.tobytes() == dask.cost.tobytes()
    assert one.cost_se.tobytes() == dask.cost_se.tobytes()


def test_monte_carlo_map_identical_with_workers() -> None:
    short = P.with_(horizon_s=1.0)
    mc1 = MonteCarlo(n_paths=40, seed=3)
    mc2 = MonteCarlo(n_paths=40, seed=3, workers=2)
    a = impedance_map(B[:3], B[:2], short, method=mc1, grid_points=11)
    b = impedance_map(B[:3], B[:2], short, method=mc2, grid_points=11, workers=2)
    assert a.lambda_.tobytes() == b.lambda_.tobytes()


def test_bad_executor_settings() -> None:
    with pytest.raises(InputError, match="--workers must be an integer >= 1"):
        parallel_map(abs, [1], workers=0)


def test_an_unreachable_scheduler_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("dask.distributed")
    import soie.parallel

    # Nothing listens on port 1: the client retries until its timeout (10 s by default; 1 s
    # here, the same refusal sooner).
    monkeypatch.setattr(soie.parallel, "SCHEDULER_TIMEOUT_S", 1.0)
    with pytest.raises(InputError, match="cannot reach the dask scheduler"):
        parallel_map(abs, [1], scheduler="tcp://127.0.0.1:1")


def _participants(**executor: object):
    import soie.experiments.human_robot as hr

    # Two groups of one participant each, so the loop really is split into tasks.
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(hr, "PARTICIPANTS_PER_TASK", 1)
        return hr.run_human_robot(participants=2, seed=5, quick=True, **executor)


@pytest.fixture(scope="module")
def in_process():
    """The quick participant loop of 2 participants, in this process (computed once)."""
    return _participants()


def test_participant_loop_identical_in_process_and_on_two_processes(in_process) -> None:
    one = in_process
    two = _participants(workers=2)
    assert len(one.trials) == 2 * 90 and not one.samples.empty
    pd.testing.assert_frame_equal(one.trials, two.trials, check_exact=True)
    pd.testing.assert_frame_equal(one.samples, two.samples, check_exact=True)


def test_participant_loop_identical_on_dask(dask_address: str, in_process) -> None:
    # The groups are formed here; the dask workers only simulate them.
    one = in_process
    dask = _participants(scheduler=dask_address)
    pd.testing.assert_frame_equal(one.trials, dask.trials, check_exact=True)
    pd.testing.assert_frame_equal(one.samples, dask.samples, check_exact=True)
