"""Input helpers shared by the analysis modules (a private module; its names are public).

:func:`as_names` turns the column argument of the tests (``within=``, ``by=``, ...) into a
list of names; :mod:`soie.analysis.art` and :mod:`soie.analysis.stats` both use it.
"""

from __future__ import annotations

from collections.abc import Sequence

from soie._errors import InputError

__all__ = ["as_names"]


def as_names(value: str | Sequence[str], what: str) -> list[str]:
    """A column name or a sequence of column names as a list, checking the type.

    Parameters
    ----------
    value : str or sequence of str
        One column name, or several.
    what : str
        The argument's name, for the message (``"within"``, ``"by"``, ...).

    Returns
    -------
    list of str
        The names, in the order given (``[value]`` for one name).

    Raises
    ------
    InputError
        If an element of `value` is not a string.
    """
    if isinstance(value, str):
        return [value]
    names = list(value)
    for name in names:
        if not isinstance(name, str):
            raise InputError(f"{what} must be column names (strings); got {name!r}")
    return names
