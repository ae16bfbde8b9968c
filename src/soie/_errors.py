"""The one exception type that means "the caller gave bad input"."""

from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad input from a user: a parameter, a flag, a file.

    The message is one line that says what is wrong and what to do. The command line
    turns it into that line on stderr and exit status 2, with no traceback.
    """
