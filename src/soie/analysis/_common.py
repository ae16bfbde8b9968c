"""Input helpers shared by the analysis modules (a private module; its names are public).

:func:`as_names` turns the column argument of the tests (``within=``, ``by=``, ...) into a
list of names; :func:`require_columns` and :func:`numeric_dv` check a long-format table and its
response column. :mod:`soie.analysis.art` and :mod:`soie.analysis.stats` both use them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import pandas as pd

from soie._errors import InputError

__all__ = ["as_names", "numeric_dv", "require_columns"]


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


def require_columns(data: Any, wanted: Sequence[str], repeated: str) -> None:
    """Check that ``data`` is a DataFrame holding every column of ``wanted``, each named once.

    Parameters
    ----------
    data : Any
        The table to check (a :class:`pandas.DataFrame`, else InputError).
    wanted : sequence of str
        The column names the call uses (response, factors, subject, ...).
    repeated : str
        The end of the message for a name given more than once, after the names.

    Raises
    ------
    InputError
        If `data` is not a DataFrame, a column is missing, or a name is repeated.
    """
    if not isinstance(data, pd.DataFrame):
        raise InputError(f"data must be a pandas DataFrame; got {type(data).__name__}")
    wanted = list(wanted)
    missing = [c for c in wanted if c not in data.columns]
    if missing:
        raise InputError(
            f"column(s) {missing} not in data; available columns: {list(data.columns)}"
        )
    twice = sorted({c for c in wanted if wanted.count(c) > 1})
    if twice:
        raise InputError(f"column(s) {twice}{repeated}")


def numeric_dv(data: pd.DataFrame, dv: str) -> pd.Series:
    """The response column ``dv`` as floats, or InputError if a value is missing or not a number.

    Parameters
    ----------
    data : pandas.DataFrame
        Long-format data holding column ``dv``.
    dv : str
        The response column.

    Returns
    -------
    pandas.Series
        ``data[dv]`` as float64, same index.

    Raises
    ------
    InputError
        If a value of ``dv`` is missing or non-numeric.
    """
    y = pd.to_numeric(data[dv], errors="coerce").astype(float)
    if y.isna().any():
        raise InputError(
            f"dv column {dv!r} has {int(y.isna().sum())} missing or non-numeric value(s); "
            "drop or impute those rows first"
        )
    return y
