"""Compile the numba kernels once, before the test processes start.

On a fresh clone numba's on-disk cache is empty, and every process that first calls a kernel
compiles it: about 18 s for the sampled reading's sums, 5 s for the one-joint cost and 3 s
for the 1 kHz dyad loop, in each pytest-xdist worker and in each session subprocess started
before a cache file exists. So the controlling process (not an xdist worker) compiles them
first, in two parallel interpreters, when a kernel's cache index is missing; later
processes load the cache (``SOIE_TESTS_NO_WARM=1`` skips this).
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

#: Each interpreter's code: the sampled sums alone (the longest), then the other two.
_WARM = (
    "from soie.impedance_map import impedance_map\n"
    "impedance_map([0.0, 1.0], [0.0, 1.0], reading='sampled')\n",
    "from soie import optimal_impedance, paper_defaults\n"
    "from soie.experiments.robot_robot import run_robot_robot\n"
    "optimal_impedance(paper_defaults())\n"
    "run_robot_robot(quick=True, controllers=('soie',))\n",
)
#: The kernels' cache indexes, relative to the package (numba writes __pycache__ beside).
_INDEXES = (
    "__pycache__/sampled_kernel._sums-*.nbi",
    "__pycache__/cost_kernel._sums-*.nbi",
    "sim/__pycache__/dyad_kernel._cycles-*.nbi",
)


def _caches_missing() -> bool:
    spec = importlib.util.find_spec("soie")
    assert spec is not None and spec.origin is not None
    root = Path(spec.origin).parent
    return any(not list(root.glob(pattern)) for pattern in _INDEXES)


def pytest_configure(config: pytest.Config) -> None:
    """Warm numba's cache in the controlling process, when it is missing."""
    if hasattr(config, "workerinput") or os.environ.get("SOIE_TESTS_NO_WARM"):
        return
    if importlib.util.find_spec("numba") is None or not _caches_missing():
        return
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
        for code in _WARM
    ]
    for p in procs:
        _, err = p.communicate(timeout=600)
        # A failure here shows again, with its test, where the kernel is used.
        if p.returncode != 0:
            print(f"warming numba's cache failed: {err.decode()[-500:]}", file=sys.stderr)
