"""Small data sets shipped with soie, behind :func:`read_dataset`.

``synthetic_human_human``
    **Synthetic** human-human condition means and sds (Fig. 3), made by the SOIE model at
    known hyper-parameters (sharp bias 2.56 deg, noisy bias 3.67 deg, effort weight 4.02)
    with :func:`soie.experiments.human_human.make_synthetic_dataset` ``(seed=0)``. It is
    not experimental data: every row's ``source`` column says so. Columns and units:
    ``docs/human_data.md``.
"""

from __future__ import annotations

from importlib import resources
from typing import TYPE_CHECKING

from soie._errors import InputError

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["DATASETS", "dataset_path", "read_dataset"]

#: Name -> file of every shipped data set.
DATASETS: dict[str, str] = {"synthetic_human_human": "synthetic_human_human.csv"}


def dataset_path(name: str) -> str:
    """The file system path of a shipped data set.

    Parameters
    ----------
    name : str
        One of :data:`DATASETS`.
    """
    if name not in DATASETS:
        raise InputError(f"unknown data set {name!r}: use one of {', '.join(sorted(DATASETS))}")
    return str(resources.files(__name__).joinpath(DATASETS[name]))


def read_dataset(name: str) -> pd.DataFrame:
    """Read a shipped data set by name.

    Parameters
    ----------
    name : str
        One of :data:`DATASETS` (``"synthetic_human_human"``).

    Returns
    -------
    pandas.DataFrame

    Examples
    --------
    >>> df = read_dataset("synthetic_human_human")
    >>> list(df["condition"])
    ['SN', 'SS', 'NS', 'NN']
    """
    if name not in DATASETS:
        raise InputError(f"unknown data set {name!r}: use one of {', '.join(sorted(DATASETS))}")
    # Imported here: the display and device processes import soie.data.live, not pandas.
    import pandas as pd

    with resources.files(__name__).joinpath(DATASETS[name]).open("rb") as fh:
        return pd.read_csv(fh)
