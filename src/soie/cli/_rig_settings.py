"""The rig file's values that ``soie robot-robot`` and ``soie human-robot`` take (``--rig``).

Both simulate the rig's handles: its inertia, torque limit, sensor range and noise, control
and record periods (:meth:`soie.rig.Rig.hi5_params`), the spring between the handles (the
coupling stiffness) and the robot's sensing noise std (``[noise] own_std_deg``). The SOIE
model that picks the robot's impedance is the rig's (:meth:`soie.rig.Rig.soie_params`:
inertia, coupling). Flags given on the command line override the file: ``--sensing-std``
sets the simulated sensing noise std over the rig's ``own_std_deg`` (the map's model keeps
the rig's noise condition). ``robot-robot --motor-std`` always sets sigma_zeta (its default
is the paper's reading, not the rig's ``[noise] motor_std_Nm``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from soie._errors import InputError

__all__ = ["human_robot_rig_settings", "robot_robot_rig_settings"]


def _any(kw: dict[str, float]) -> dict[str, Any]:
    """The rig's keywords, typed for the dataclasses' mixed fields (all floats here)."""
    return dict(kw)


def _sensing_std(value: float | None) -> float | None:
    """``--sensing-std``, checked: None, or a finite std of 0..180 deg."""
    if value is None:
        return None
    if not (math.isfinite(value) and 0 <= value <= 180):
        raise InputError(f"--sensing-std must be a std in 0..180 deg, got {value!r}")
    return float(value)


def robot_robot_rig_settings(
    rig_path: Path | None,
    *,
    motor_std_Nm: float,
    reading: str,
    sensing_std_deg: float | None = None,
) -> dict[str, Any]:
    """Keywords of :func:`soie.experiments.robot_robot.run_robot_robot` from a rig file.

    Parameters
    ----------
    rig_path : path or None
        The ``--rig`` file; None gives no keywords (the command's defaults).
    motor_std_Nm : float
        sigma_zeta of the run, Nm (``--motor-std``): the rig's map is made with it.
    reading : str
        The reading of the run (``--reading``): the rig's map is made under it.
    sensing_std_deg : float, optional
        ``--sensing-std``, deg: the robots' sensing noise std, over the rig's.

    Returns
    -------
    dict
        ``dyad`` (:class:`soie.sim.dyad.DyadParams`: the rig's handles, spring and safety
        limits), ``sigma_deg`` (deg: ``sensing_std_deg``, else the rig's ``own_std_deg``)
        and ``impedance_map`` (the 0..7 x 0..7 deg map of the rig's SOIE model); without a
        rig, only ``sigma_deg`` when ``sensing_std_deg`` is given.

    Raises
    ------
    InputError
        For a bad rig file or ``sensing_std_deg``.
    """
    std = _sensing_std(sensing_std_deg)
    if rig_path is None:
        return {} if std is None else {"sigma_deg": std}
    import numpy as np

    from soie.control.safety import SafetyLimits
    from soie.experiments.robot_robot import FULL_BIASES_DEG
    from soie.impedance_map import impedance_map
    from soie.rig import load_rig
    from soie.sim.dyad import DyadParams
    from soie.sim.hi5 import Hi5Params

    rig = load_rig(rig_path)
    full = np.asarray(FULL_BIASES_DEG)
    params = rig.soie_params().with_(motor_std_Nm=float(motor_std_Nm))
    out: dict[str, Any] = {
        "dyad": DyadParams(
            hi5=Hi5Params(**_any(rig.hi5_params())),
            spring_Nm_per_rad=rig.spring_Nm_per_rad,
            limits=SafetyLimits(**_any(rig.safety_limits())),
        ),
        "sigma_deg": rig.own_std_deg if std is None else std,
    }
    if reading != "sampled":  # the sampled map models the run's plant: the run makes it
        out["impedance_map"] = impedance_map(full, full, params, reading=reading)
    return out


def human_robot_rig_settings(
    rig_path: Path | None, *, sensing_std_deg: float | None = None
) -> dict[str, Any]:
    """Keywords of :class:`soie.experiments.human_robot_sim.HumanRobotSettings` from a rig.

    Parameters
    ----------
    rig_path : path or None
        The ``--rig`` file; None gives no keywords (the defaults).
    sensing_std_deg : float, optional
        ``--sensing-std``, deg: the robot's sensing noise std, over the rig's.

    Returns
    -------
    dict
        ``hi5`` (:class:`soie.sim.hi5.Hi5Params`: the rig's handle; its torque limit clips
        the robot's command), ``spring_Nm_per_rad`` (Nm/rad), ``robot_std_deg`` (deg:
        ``sensing_std_deg``, else the rig's ``own_std_deg``) and ``soie`` (the rig's
        :class:`soie.params.SOIEParams`); without a rig, only ``robot_std_deg`` when
        ``sensing_std_deg`` is given.

    Raises
    ------
    InputError
        For a bad rig file or ``sensing_std_deg``.
    """
    std = _sensing_std(sensing_std_deg)
    if rig_path is None:
        return {} if std is None else {"robot_std_deg": std}
    from soie.rig import load_rig
    from soie.sim.hi5 import Hi5Params

    rig = load_rig(rig_path)
    return {
        "hi5": Hi5Params(**_any(rig.hi5_params())),
        "spring_Nm_per_rad": rig.spring_Nm_per_rad,
        "robot_std_deg": rig.own_std_deg if std is None else std,
        "soie": rig.soie_params(),
    }
