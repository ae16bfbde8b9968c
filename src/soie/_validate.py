"""The numeric checks every frozen parameter object runs in ``__post_init__``.

Each check converts to ``float`` and raises :class:`~soie.InputError` with one line that names
the field, the value and what to give instead, so a bad value never reaches the numerics.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import fields
from typing import Any

from soie._errors import InputError

__all__ = ["at_least", "check_fields", "finite", "in_range", "nonneg", "positive", "ranged"]

#: A check: ``(field name, value) -> the value as a float``, or raise InputError.
Check = Callable[[str, Any], float]


def finite(name: str, value: Any) -> float:
    """``value`` as a finite float, or InputError.

    Parameters
    ----------
    name : str
        The field's name, for the message.
    value : Any
        The value to check.

    Returns
    -------
    float
        ``float(value)``.
    """
    if isinstance(value, bool):
        raise InputError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {value!r}: give a real number")
    return v


def at_least(name: str, value: Any, low: float = 0.0, *, strict: bool = False) -> float:
    """``value`` as a finite float ``>= low`` (``> low`` when ``strict``), or InputError.

    Parameters
    ----------
    name : str
        The field's name, for the message.
    value : Any
        The value to check.
    low : float
        The bound, in the field's units.
    strict : bool
        Whether ``low`` itself is refused.

    Returns
    -------
    float
        ``float(value)``.
    """
    v = finite(name, value)
    if v < low or (strict and v == low):
        op = ">" if strict else ">="
        raise InputError(f"{name} must be {op} {low:g}, got {v:g}")
    return v


def nonneg(name: str, value: Any) -> float:
    """``value`` as a finite float ``>= 0`` (a standard deviation, a weight), or InputError.

    Parameters
    ----------
    name : str
        The field's name, for the message.
    value : Any
        The value to check.

    Returns
    -------
    float
        ``float(value)``.
    """
    v = finite(name, value)
    if v < 0:
        raise InputError(
            f"{name} must be >= 0, got {v:g}: a standard deviation or weight is never negative"
        )
    return v


def positive(name: str, value: Any) -> float:
    """``value`` as a finite float ``> 0`` (an inertia, a period), or InputError.

    Parameters
    ----------
    name : str
        The field's name, for the message.
    value : Any
        The value to check.

    Returns
    -------
    float
        ``float(value)``.
    """
    v = finite(name, value)
    if v <= 0:
        raise InputError(f"{name} must be > 0, got {v:g}")
    return v


def in_range(name: str, value: Any, low: float, high: float, unit: str = "") -> float:
    """``value`` as a finite float in ``[low, high]``, or InputError naming the range.

    The parameter objects bound every physical quantity: past the bound the model is no
    longer a description of a wrist or a robot, and far past it the moment equations
    overflow into a fake optimum.

    Parameters
    ----------
    name : str
        The field's name, for the message.
    value : Any
        The value to check.
    low, high : float
        The closed range, in the field's units.
    unit : str
        The unit, for the message.

    Returns
    -------
    float
        ``float(value)``.
    """
    v = finite(name, value)
    if not low <= v <= high:
        u = f" {unit}" if unit else ""
        raise InputError(
            f"{name} must be in [{low:g}, {high:g}]{u}, got {v:g}: give a physical value"
        )
    return v


def ranged(low: float, high: float, unit: str = "") -> Check:
    """A check for :func:`check_fields` that keeps a field in ``[low, high]``.

    Parameters
    ----------
    low, high : float
        The closed range, in the field's units.
    unit : str
        The unit, for the message.

    Returns
    -------
    callable
        ``(name, value) -> float``.
    """
    return lambda name, value: in_range(name, value, low, high, unit)


def check_fields(
    obj: Any,
    rules: Mapping[str, Check] | None = None,
    *,
    default: Check | None = finite,
    numbers_only: bool = False,
) -> None:
    """Run a check on the fields of the frozen dataclass ``obj``, replacing each in place.

    Parameters
    ----------
    obj : dataclass instance
        A frozen dataclass; each checked field is replaced by the float its check returns.
    rules : mapping of str to check, optional
        The check of each named field.
    default : check or None
        The check of every other field; None leaves them alone.
    numbers_only : bool
        Apply ``default`` only to fields that hold an int or a float (not a bool), for objects
        that also carry names, arrays or nested parameters.
    """
    rules = rules or {}
    for f in fields(obj):
        value = getattr(obj, f.name)
        rule = rules.get(f.name)
        if rule is None:
            numeric = isinstance(value, int | float) and not isinstance(value, bool)
            if default is None or (numbers_only and not numeric):
                continue
            rule = default
        object.__setattr__(obj, f.name, rule(f.name, value))
