"""The README's picture: soie's impedance map, and Fig. 4A's printed stiffness beside soie's.

:func:`overview_data` computes the numbers (the 8 x 8 map under the ``paper`` reading, and
the robot's SOIE stiffness in the four human-robot conditions under every reading, beside
the values the paper prints); :func:`overview_figure` draws them. A test recomputes the
numbers and compares them with the committed ``docs/img/readme_overview.json``, so the
picture cannot drift from the code unseen.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from soie._io import pyplot

__all__ = ["overview_data", "overview_figure"]

_CONDITIONS = ("SN", "SS", "NS", "NN")


def overview_data() -> dict[str, Any]:
    """The numbers of the README's picture.

    Returns
    -------
    dict
        ``own_bias_deg`` and ``partner_bias_deg`` (8 each, deg), ``map_stiffness_Nm_per_rad``
        (8 x 8 nested lists, own x partner, ``paper`` reading), ``paper_stiffness_Nm_per_rad``
        (condition -> the printed Fig. 4A value) and ``soie_stiffness_Nm_per_rad`` (reading
        -> condition -> the human-robot robot's SOIE stiffness).
    """
    from soie import paper
    from soie.experiments.human_robot import robot_gains
    from soie.experiments.human_robot_sim import HumanRobotSettings
    from soie.impedance_map import impedance_map
    from soie.readings import TEN_MS_READINGS as READINGS

    grid = np.arange(8.0)
    m = impedance_map(grid, grid, reading="paper")
    soie: dict[str, dict[str, float]] = {}
    for reading in READINGS:
        g = robot_gains(HumanRobotSettings(reading=reading))
        rows = g[g["controller"] == "SOIE"].to_dict(orient="records")
        k = {str(r["condition"]): float(r["stiffness_Nm_per_rad"]) for r in rows}
        soie[reading] = {c: k[c] for c in _CONDITIONS}
    return {
        "own_bias_deg": grid.tolist(),
        "partner_bias_deg": grid.tolist(),
        "map_stiffness_Nm_per_rad": np.asarray(m.stiffness_Nm_per_rad).tolist(),
        "paper_stiffness_Nm_per_rad": {
            c: paper.value(f"human_robot.soie_stiffness_Nm_per_rad.{c}") for c in _CONDITIONS
        },
        "soie_stiffness_Nm_per_rad": soie,
    }


def overview_figure(data: dict[str, Any]) -> Any:
    """Two panels: the map (Fig. 2A) and Fig. 4A's stiffness, paper's printed and soie's.

    Parameters
    ----------
    data : dict
        :func:`overview_data`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6), gridspec_kw={"width_ratios": [1, 1.35]})
    k = np.asarray(data["map_stiffness_Nm_per_rad"])
    own, partner = data["own_bias_deg"], data["partner_bias_deg"]
    im = a.imshow(
        k,
        origin="lower",
        cmap="viridis",
        extent=(partner[0] - 0.5, partner[-1] + 0.5, own[0] - 0.5, own[-1] + 0.5),
        aspect="auto",
    )
    fig.colorbar(im, ax=a, label="SOIE stiffness (Nm/rad)")
    a.set_xlabel("partner (haptic) bias (deg)")
    a.set_ylabel("own sensing bias (deg)")
    a.set_title("soie's impedance map (Fig. 2A, paper reading)", fontsize=10)
    series = {"paper (printed)": data["paper_stiffness_Nm_per_rad"]}
    series |= {f"soie, {r}": v for r, v in data["soie_stiffness_Nm_per_rad"].items()}
    x = np.arange(len(_CONDITIONS))
    w = 0.8 / len(series)
    for i, (label, values) in enumerate(series.items()):
        colour = "k" if i == 0 else f"C{i - 1}"
        b.bar(x + (i - (len(series) - 1) / 2) * w, [values[c] for c in _CONDITIONS], w,
              label=label, color=colour, alpha=0.85 if i else 0.6)  # fmt: skip
    b.set_xticks(x, _CONDITIONS)
    b.set_xlabel("human-robot condition (own, partner: S sharp, N noisy)")
    b.set_ylabel("robot stiffness (Nm/rad)")
    b.set_title("Fig. 4A: the paper's printed values and soie's", fontsize=10)
    b.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    return fig
