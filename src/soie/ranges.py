"""Ranges of values on the command line: ``START:STOP:COUNT`` (``soie map``'s bias grids).

:func:`parse_range` was part of :mod:`soie.impedance_map`, which still imports it under
that name.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from soie._errors import InputError

__all__ = ["parse_range"]


def parse_range(text: str, name: str = "range") -> NDArray[np.float64]:
    """Parse ``START:STOP:COUNT`` (inclusive linspace) or a single number.

    Raises :class:`~soie._errors.InputError` with a one-line message if malformed.

    Parameters
    ----------
    text : str
        ``"START:STOP:COUNT"`` (e.g. ``"0:7:8"``; STOP > START when COUNT > 1) or one
        number.
    name : str, optional
        What the range is, for the error message (e.g. ``"--own-bias"``).

    Returns
    -------
    ndarray, shape (COUNT,)
        The values, in the units of the text (shape (1,) for a single number).
    """
    parts = str(text).split(":")
    try:
        if len(parts) == 1:
            vals = np.array([float(parts[0])])
        elif len(parts) == 3:
            start, stop, count = float(parts[0]), float(parts[1]), parts[2]
            if not count.strip().isdigit() or int(count) < 1:
                raise ValueError
            vals = np.linspace(start, stop, int(count))
            if int(count) > 1 and not stop > start:
                raise InputError(f"{name} {text!r}: STOP must exceed START")
        else:
            raise ValueError
    except InputError:
        raise
    except ValueError:
        raise InputError(
            f"{name} {text!r} is malformed: write START:STOP:COUNT, e.g. 0:7:8"
        ) from None
    if not np.all(np.isfinite(vals)):
        raise InputError(f"{name} {text!r} must be finite numbers")
    return vals
