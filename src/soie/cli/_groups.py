"""``soie --help`` by task: the commands under four headings, and where a newcomer starts."""

from __future__ import annotations

import argparse
import textwrap

__all__ = ["GROUPS", "START", "grouped_commands"]

#: Heading -> its commands, in the order a newcomer meets them. Every command is in one
#: group (tests/test_cli_groups.py); one that is not is listed under "other".
GROUPS: dict[str, tuple[str, ...]] = {
    "compute (the controller for your noise)": (
        "optimize",
        "map",
        "two-agent",
        "schedule",
        "adapt",
    ),
    "the paper's experiments": (
        "reproduce",
        "robot-robot",
        "human-human",
        "human-robot",
        "fit-human",
        "recover-human",
    ),
    "the lab (your rig, your participants, your data)": (
        "session",
        "console",
        "display",
        "rig",
        "rt",
        "udp-sim-server",
        "emg",
        "analyse",
    ),
    "checks and reports": ("claims", "explain", "validate", "bench"),
}

#: What ``soie`` with no command prints: five lines that say where to start.
START = (
    "soie: SOIE impedance control. Where to start:",
    "  soie optimize --own-bias 7.01 --partner-bias 2.56   lambda* for one noise condition",
    "  soie map --own-bias 0:7:8 --partner-bias 0:7:8 --out map   the impedance map",
    "  soie reproduce --out soie-output --quick   the paper's experiments, one report",
    "  soie --help   every command by task; docs/getting_started.md walks the first five minutes",
)


def grouped_commands(sub: argparse._SubParsersAction, width: int = 78) -> str:
    """The commands of ``sub`` under the :data:`GROUPS` headings, one line of summary each.

    Parameters
    ----------
    sub : argparse subparsers action
        The top-level parser's subcommands, each added with ``help=``.
    width : int
        Line width, characters.

    Returns
    -------
    str
        The text, ending in a newline.
    """
    helps = {a.dest: a.help or "" for a in sub._choices_actions}
    names = list(sub.choices)
    grouped = {c for cs in GROUPS.values() for c in cs}
    groups = dict(GROUPS)
    if other := tuple(n for n in names if n not in grouped):
        groups["other"] = other
    pad = max(len(n) for n in names) + 4
    lines: list[str] = []
    for heading, commands in groups.items():
        lines += ["", f"{heading}:"]
        for name in commands:
            if name not in sub.choices:
                continue
            text = textwrap.wrap(helps.get(name, ""), max(width - pad, 20)) or [""]
            lines.append(f"  {name:<{pad - 2}}{text[0]}")
            lines += [" " * pad + t for t in text[1:]]
    return "\n".join(lines) + "\n"
