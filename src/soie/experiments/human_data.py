"""Human-human conditions and the per-condition tables: columns, reading, checking, the pattern.

The four conditions are named *self-partner* (:data:`~soie.fit.human_data.CONDITIONS`:
``SN``, ``SS``, ``NS``, ``NN``, S sharp and N noisy visual feedback); in condition XY a
participant's own sensing bias is that of feedback X and the haptic bias that of feedback Y
(:func:`condition_biases`). A human-human data table has one row per condition with the
mean and sd over participants of the cocontraction (Nm) and of the tracking error (deg):
:data:`~soie.fit.human_data.DATA_COLUMNS`, format in ``docs/human_data.md``.
:func:`read_human_data` reads a CSV and :func:`~soie.fit.human_data.validate_human_data`
(the fit's, re-exported here with its constants) checks a table, each with an
:class:`~soie.InputError` that names what to fix; :func:`noise_pattern` gives the Fig. 3
pattern of any per-condition table. The model, the synthetic data set and the fit that use
these tables are :mod:`soie.experiments.human_human`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from soie._errors import InputError
from soie.fit.human_data import CONDITIONS, DATA_COLUMNS, validate_human_data

__all__ = [
    "CONDITIONS",
    "DATA_COLUMNS",
    "check_conditions",
    "condition_biases",
    "is_synthetic",
    "noise_pattern",
    "read_human_data",
    "validate_human_data",
]


def condition_biases(
    condition: str, sharp_bias_deg: float, noisy_bias_deg: float
) -> tuple[float, float]:
    """(own, partner) bias of a human-human condition, deg.

    Parameters
    ----------
    condition : str
        ``"SN"``, ``"SS"``, ``"NS"`` or ``"NN"`` (self-partner).
    sharp_bias_deg, noisy_bias_deg : float
        The two sensing biases, deg.
    """
    c = str(condition).strip().upper()
    if c not in CONDITIONS:
        raise InputError(f"unknown condition {condition!r}: use one of {', '.join(CONDITIONS)}")
    pick = {"S": sharp_bias_deg, "N": noisy_bias_deg}
    return pick[c[0]], pick[c[1]]


def check_conditions(conditions: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """The conditions upper-case, each one of the four and at most once.

    The four are :data:`~soie.fit.human_data.CONDITIONS`.

    Parameters
    ----------
    conditions : sequence of str
        Condition names, any case.

    Returns
    -------
    tuple of str

    Raises
    ------
    InputError
        For an unknown or a repeated condition.
    """
    out = []
    for c in conditions:
        k = str(c).strip().upper()
        if k not in CONDITIONS:
            raise InputError(f"unknown condition {c!r}: use one of {', '.join(CONDITIONS)}")
        out.append(k)
    if len(set(out)) != len(out):
        raise InputError("each condition may appear only once")
    return tuple(out)


def noise_pattern(table: pd.DataFrame, column: str = "cocontraction_Nm") -> dict[str, Any]:
    """The Fig. 3 pattern of a per-condition table (all four conditions needed).

    Parameters
    ----------
    table : pandas.DataFrame
        With ``condition`` and ``column``.
    column : str
        The measure.

    Returns
    -------
    dict
        ``own_noise_effect`` = mean over own-sharp conditions minus mean over own-noisy
        ones (positive: ``column`` falls with own noise), ``partner_noise_effect`` = mean
        over partner-noisy minus partner-sharp (positive: rises with the partner's noise),
        ``falls_with_own_noise``, ``rises_with_partner_noise``, ``own_effect_larger``
        (|own| > |partner|), and ``ordering`` (conditions from highest to lowest).
    """
    v = dict(zip(table["condition"], table[column], strict=True))
    if set(v) != set(CONDITIONS):
        raise InputError(f"the pattern needs all four conditions {CONDITIONS}")
    own = 0.5 * (v["SN"] + v["SS"]) - 0.5 * (v["NS"] + v["NN"])
    partner = 0.5 * (v["SN"] + v["NN"]) - 0.5 * (v["SS"] + v["NS"])
    return {
        "column": column,
        "own_noise_effect": float(own),
        "partner_noise_effect": float(partner),
        "falls_with_own_noise": bool(own > 0),
        "rises_with_partner_noise": bool(partner > 0),
        "own_effect_larger": bool(abs(own) > abs(partner)),
        "ordering": " > ".join(sorted(v, key=lambda k: -v[k])),
    }


def read_human_data(path: str | Path) -> pd.DataFrame:
    """Read and validate a human-human data CSV (:func:`~soie.fit.human_data.validate_human_data`).

    Parameters
    ----------
    path : str or Path
        The CSV file.

    Raises
    ------
    InputError
        When the file is missing, not a readable CSV, or fails validation.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"data file {str(p)!r} does not exist: give the path of a CSV")
    try:
        df = pd.read_csv(p)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{p} is not a readable CSV ({first}): see docs/human_data.md") from None
    return validate_human_data(df, where=str(p))


def is_synthetic(data: pd.DataFrame) -> bool:
    """True when a ``source`` column says the data are synthetic.

    Parameters
    ----------
    data : pandas.DataFrame
        A data table.
    """
    if "source" not in data.columns:
        return False
    return bool(data["source"].astype(str).str.contains("synthetic", case=False).any())
