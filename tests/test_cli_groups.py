"""``soie --help`` lists the commands by task, and ``soie`` alone says where to start."""

from __future__ import annotations

import subprocess
import sys

from soie.cli import build_parser
from soie.cli._groups import GROUPS, START


def _commands() -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return list(sub.choices)  # type: ignore[arg-type]


def test_every_command_is_in_exactly_one_group() -> None:
    grouped = [c for cs in GROUPS.values() for c in cs]
    assert len(grouped) == len(set(grouped))
    assert sorted(grouped) == sorted(_commands())


def test_help_shows_the_headings_in_order_with_a_summary_per_command() -> None:
    text = build_parser().format_help()
    positions = [text.index(f"\n{h}:\n") for h in GROUPS]
    assert positions == sorted(positions)
    assert "positional arguments" not in text  # argparse's flat list is gone
    assert "other:" not in text
    for name in _commands():
        line = next(ln for ln in text.splitlines() if ln.startswith(f"  {name} "))
        assert len(line.split()) > 1, line  # the command and its one-line summary


def test_soie_alone_prints_where_to_start_and_exits_2_with_one_line() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "soie"], capture_output=True, text=True, timeout=60, check=False
    )
    assert proc.returncode == 2
    assert proc.stdout.splitlines() == list(START) and len(START) == 5
    assert proc.stderr.splitlines() == ["soie: error: give a command (see `soie --help`)"]
