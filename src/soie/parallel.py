"""Run independent tasks in-process, on local processes (joblib) or on a dask cluster.

Results come back in task order and every task carries its own seed, so the numbers are
the same bits whatever the executor: one process, ``workers=N``, or a dask.distributed
scheduler (the optional extra ``soie[dask]``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from soie._errors import InputError

__all__ = [
    "MAX_DEFAULT_WORKERS",
    "available_cpus",
    "check_executor",
    "default_workers",
    "parallel_map",
]

T = TypeVar("T")
R = TypeVar("R")

#: How long :func:`parallel_map` tries to reach a dask scheduler before giving up, s.
SCHEDULER_TIMEOUT_S = 10.0


#: The most local processes :func:`default_workers` chooses (each holds its own interpreter,
#: a few hundred MiB).
MAX_DEFAULT_WORKERS = 8


def available_cpus() -> int:
    """The CPUs this process may run on (its affinity where the system has one), >= 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # no affinity on this system (macOS, Windows)
        return max(1, os.cpu_count() or 1)


def default_workers() -> int:
    """Local processes for a job of independent experiments: :func:`available_cpus`, at
    most :data:`MAX_DEFAULT_WORKERS`."""
    return min(available_cpus(), MAX_DEFAULT_WORKERS)


def check_executor(workers: int, scheduler: str | None) -> None:
    """Validate ``--workers`` and ``--scheduler`` before any work starts.

    Parameters
    ----------
    workers : int
        Number of local processes; an integer >= 1.
    scheduler : str or None
        Address of a dask.distributed scheduler, or None for local execution; must not
        be blank.

    Raises
    ------
    InputError
        When either value is invalid.
    """
    if int(workers) != workers or workers < 1:
        raise InputError(f"--workers must be an integer >= 1, got {workers!r}")
    if scheduler is not None and not str(scheduler).strip():
        raise InputError("--scheduler must be an address such as tcp://127.0.0.1:8786")


def parallel_map(
    fn: Callable[[T], R],
    tasks: Sequence[T],
    *,
    workers: int = 1,
    scheduler: str | None = None,
) -> list[R]:
    """``[fn(t) for t in tasks]``, possibly in parallel; the order of results is kept.

    Parameters
    ----------
    fn : callable
        A picklable (module-level) function of one task.
    tasks : sequence
        Picklable task arguments.
    workers : int
        Local processes (joblib's loky backend) when > 1 and no scheduler is given.
    scheduler : str, optional
        Address of a running dask.distributed scheduler (e.g. ``tcp://127.0.0.1:8786``).

    Returns
    -------
    list
        ``fn(t)`` for each task, in the order of ``tasks``.
    """
    check_executor(workers, scheduler)
    if scheduler is not None:
        try:
            from dask.distributed import Client
        except ImportError:
            raise InputError(
                "--scheduler needs dask.distributed: pip install 'soie[dask]'"
            ) from None
        try:
            client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S:g}s")
        except (OSError, TimeoutError) as exc:
            raise InputError(f"cannot reach the dask scheduler at {scheduler}: {exc}") from None
        try:
            futures = client.map(fn, list(tasks), pure=False)
            out: list[Any] = client.gather(futures)
        finally:
            client.close()
        return out
    if workers > 1 and len(tasks) > 1:
        from joblib import Parallel, delayed

        return list(Parallel(n_jobs=min(workers, len(tasks)))(delayed(fn)(t) for t in tasks))
    return [fn(t) for t in tasks]
