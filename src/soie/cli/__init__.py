"""The ``soie`` command line: thin over the library, it only parses, calls and prints.

Bad input of any kind (a flag, a parameter, a file) ends with one line on stderr and exit
status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from soie._errors import InputError

__all__ = ["ArgumentParser", "build_parser", "main"]


class ArgumentParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        """Write ``message`` and a pointer to ``--help`` as one line on stderr; exit 2.

        Parameters
        ----------
        message : str
            The usage error.

        Raises
        ------
        SystemExit
            Always, with status 2.
        """
        sys.stderr.write(f"soie: error: {message} (see `{self.prog} --help`)\n")
        raise SystemExit(2)


class _TopParser(ArgumentParser):
    """The ``soie`` parser: its help lists the commands by task (:mod:`soie.cli._groups`)."""

    def format_help(self) -> str:
        """Usage, description, options, then the commands under their headings."""
        from soie.cli._groups import grouped_commands

        text = super().format_help()
        sub = next(a for a in self._actions if isinstance(a, argparse._SubParsersAction))
        # argparse's own flat list of commands is replaced by the grouped one.
        head = text.split("\npositional arguments:")[0]
        options = text[text.index("\noptions:") :] if "\noptions:" in text else ""
        return head + options + grouped_commands(sub)


def build_parser() -> ArgumentParser:
    """The parser with every subcommand registered."""
    from soie.cli import core_commands

    parser = _TopParser(
        prog="soie",
        description="SOIE: stochastic-optimal-information-and-effort impedance control.",
    )
    from soie import __version__

    parser.add_argument("--version", action="version", version=f"soie {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=ArgumentParser)
    sub.required = True
    core_commands.register(sub)
    for module in _command_modules():
        module.register(sub)
    return parser


def _command_modules() -> list[Any]:
    """Modules contributing subcommands beyond the core ones (each has ``register``)."""
    from soie.cli import (
        analyse_commands,
        beyond_commands,
        claims_commands,
        console_commands,
        device_commands,
        display_commands,
        explain_commands,
        human_commands,
        lab_commands,
        report_commands,
        session_commands,
        sim_commands,
        validate_commands,
    )

    return [
        report_commands,
        sim_commands,
        human_commands,
        session_commands,
        console_commands,
        device_commands,
        display_commands,
        beyond_commands,
        lab_commands,
        analyse_commands,
        claims_commands,
        validate_commands,
        explain_commands,
    ]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``soie`` console script.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after ``soie``; ``sys.argv[1:]`` when None.

    Returns
    -------
    int
        Exit status: 0 on success, 2 on bad input (one line on stderr), 130 on Ctrl-C.
    """
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv:
        from soie.cli._groups import START

        sys.stdout.write("\n".join(START) + "\n")
        sys.stderr.write("soie: error: give a command (see `soie --help`)\n")
        return 2
    args = parser.parse_args(argv)
    try:
        rc = args.handler(args)
    except InputError as exc:
        lines = str(exc).splitlines() or [repr(exc)]
        sys.stderr.write(f"soie: error: {lines[0]}\n")
        return 2
    except OSError as exc:
        # A path the user gave cannot be read or written (missing, a file where a folder
        # is needed, no permission, disk full): say which and stop, without a traceback.
        where = f": {exc.filename}" if exc.filename else ""
        sys.stderr.write(f"soie: error: {exc.strerror or exc}{where}: check the path\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("soie: interrupted\n")
        return 130
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
