"""The README is short, starts with its two set-up commands, and its Python example runs."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def test_readme_is_a_few_screens() -> None:
    assert len(README.splitlines()) <= 150


def test_the_two_set_up_commands_come_first() -> None:
    first = re.search(r"^```bash\n(.*?)^```", README, re.M | re.S)
    assert first and README.index(first.group(0)) < README.index("\n## ")
    install, test = first.group(1).strip().splitlines()
    assert install.endswith("soie reproduce --out soie-output")
    assert test.endswith("python -m pytest -n 2")


def test_the_python_example_is_ten_lines_and_runs() -> None:
    [code] = re.findall(r"^```python\n(.*?)^```", README, re.M | re.S)
    assert len(code.strip().splitlines()) <= 10
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stderr
    # lambda* for 7.01 / 2.56 deg under the paper reading (tests/test_optimize.py checks it).
    assert "stiffness = 6.30 Nm/rad" in proc.stdout
    assert proc.stdout.count("[") >= 8  # the 8 x 8 map printed


def test_every_linked_file_exists() -> None:
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README):
        if not target.startswith("http"):
            assert (ROOT / target).exists(), target


def test_the_benchmark_lines_are_generated_from_the_committed_results() -> None:
    import json

    from soie.report.readme import BENCH_BEGIN, BENCH_END, bench_section

    i, j = README.index(BENCH_BEGIN), README.index(BENCH_END)
    results = json.loads((ROOT / "docs" / "bench.json").read_text(encoding="utf-8"))
    assert README[i + len(BENCH_BEGIN) : j].strip("\n") + "\n" == bench_section(results), (
        'run: python -c "from soie.report.readme import update_bench; '
        "update_bench('README.md', 'docs/bench.json')\""
    )
    assert "| the paper's 8 x 8 map (`map8x8_exact_s`) |" in README


def test_no_placeholder_is_left() -> None:
    assert not re.search(r"\b[A-Z]{3,}_[A-Z]{3,}\b", README.replace("BSD-3-Clause", ""))
    assert "TODO" not in README and "XXX" not in README
