"""The two kinds of entry of :mod:`soie.paper`: a printed number and a result in words.

:mod:`soie.paper` holds the entries (:data:`soie.paper.VALUES`, :data:`soie.paper.STATEMENTS`)
and re-exports both classes; the criteria of its claims are :mod:`soie.criteria`.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PaperStatement", "PaperValue"]


@dataclass(frozen=True)
class PaperValue:
    """One number the paper reports.

    Attributes
    ----------
    key : str
        Dotted name, ``<experiment>.<measure>[.<controller or condition>]``
        (``"robot_robot.pearson_r.soie"``).
    value : float
        The number as printed (an ``int`` for counts), in ``unit``.
    unit : str
        Its unit (``"Nm/rad"``, ``"deg"``, ``"dB"``, ``"s"``); ``""`` when dimensionless.
    source : str
        Where it is: section, and the figure or table it describes.
    sentence : str
        The sentence that reports it, quoted (see the module docstring).
    """

    key: str
    value: float
    unit: str
    source: str
    sentence: str


@dataclass(frozen=True)
class PaperStatement:
    """A result the paper states in words rather than as one number.

    Attributes
    ----------
    key : str
        Dotted name, as for :class:`PaperValue`.
    text : str
        The result in soie's words (the text ``summary.json`` carries).
    source : str
        Where it is: section, and the figure it describes.
    sentence : str
        The sentence(s) that state it, quoted (see the module docstring).
    """

    key: str
    text: str
    source: str
    sentence: str
