"""The robot-robot experiment under each reading, with and without the disturbance.

Prints one markdown table per variant (hand + motor noise, motor noise only, no
disturbance): per reading and controller, Pearson r, SNR, delay, effort, summed error and
the error-difference vs noise-difference r; then the degenerate case, the plant's own SOIE
cost of lambda = 0 on both robots against each reading's lambda*; with ``--full`` also, per
condition, the reading whose gains give the pair the lowest plant cost.

    python examples/readings.py            # quick: biases 0, 3, 7 deg (27 trials a run)
    python examples/readings.py --full     # the 192-trial design of docs/readings.md
"""

from __future__ import annotations

import argparse
import functools

import numpy as np

from soie.experiments.robot_robot import FULL_BIASES_DEG, run_robot_robot, trial_seed
from soie.impedance_map import ImpedanceMap, impedance_map
from soie.model import DEG_PER_RAD
from soie.params import SOIEParams
from soie.readings import DEFAULT_MOTOR_STD_NM, READINGS
from soie.sim import (
    ROBOT_ROBOT_TARGET,
    DyadParams,
    RelaxedHand,
    draw_motor_noise,
    draw_sensing_noise,
    simulate_dyad,
)

VARIANTS = {
    "hand + motor noise (default)": {"hand": True, "motor_std_Nm": DEFAULT_MOTOR_STD_NM},
    "motor noise, no hand (--no-hand)": {"hand": False, "motor_std_Nm": DEFAULT_MOTOR_STD_NM},
    "no disturbance (--no-hand --motor-std 0)": {"hand": False, "motor_std_Nm": 0.0},
}
MEASURES = ("pearson_r", "snr_db", "delay_s", "effort_rms_Nm", "error_rms_deg")


@functools.cache
def soie_map(reading: str, motor_std_Nm: float) -> ImpedanceMap:
    """The robot-robot SOIE map (own x partner biases 0..7 deg) under one reading and motor
    noise: Table I with ``motor_std_Nm``, made once (two variants share a motor noise)."""
    full = np.asarray(FULL_BIASES_DEG)
    return impedance_map(full, full, SOIEParams().with_(motor_std_Nm=motor_std_Nm), reading=reading)


def variant_table(name: str, hand: bool, motor_std_Nm: float, quick: bool) -> str:
    """One markdown table: rows (reading, controller), the summary measures."""
    head = (
        "| reading | controller | stiffness 1 / 2 (Nm/rad, mean) | r | SNR (dB) | delay (s) "
        "| effort (Nm) | error (deg) | err-diff vs noise-diff r |\n"
        "|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for reading in READINGS:
        r = run_robot_robot(
            seed=0,
            quick=quick,
            reading=reading,
            hand=hand,
            motor_std_Nm=motor_std_Nm,
            impedance_map=soie_map(reading, motor_std_Nm),
        )
        s, t = r.summary, r.trials
        for c in ("soie", "high", "low"):
            k = t[t["controller"] == c]
            k1, k2 = k["stiffness_Nm_per_rad_1"].mean(), k["stiffness_Nm_per_rad_2"].mean()
            stiff = f"{k1:.2f} / {k2:.2f}"
            vals = [f"{s[m][c]:.4g}" for m in MEASURES]
            ed = s["error_diff_vs_noise_diff_r"].get(c)
            rows.append(
                f"| {reading} | {c} | {stiff} | "
                + " | ".join(vals)
                + f" | {'' if ed is None else f'{ed:.3f}'} |"
            )
    return (
        f"**{name}** ({'27' if quick else '192'} trials per reading, seed 0)\n\n"
        + head
        + ("\n".join(rows))
    )


def plant_cost(
    lam: np.ndarray, biases: np.ndarray, *, hand: bool, motor_std_Nm: float, trials: int
) -> np.ndarray:
    """The SOIE cost per 100 Hz sample that the plant gives each robot, mean over trials.

    ``mean_s[(q* - q_i)^2 + 0.01 (q*' - q_i')^2] + R lambda_i^2`` (deg, deg/s; R = 4.02),
    for C conditions: ``lam`` and ``biases`` of shape (C, 2). Returns shape (C, 2).
    """
    C = lam.shape[0]
    rows = [(c, j) for c in range(C) for j in range(trials)]
    rngs = [np.random.default_rng(trial_seed(1000 + j, *biases[c])) for c, j in rows]
    zeros = ROBOT_ROBOT_TARGET.zeros()
    t0 = np.array([zeros[rng.integers(0, zeros.size)] for rng in rngs])
    dyad = DyadParams(hand_2=RelaxedHand() if hand else None, motor_std_Nm=motor_std_Nm)
    n_steps = round(ROBOT_ROBOT_TARGET.duration_s / dyad.hi5.control_period_s)
    b = np.array([biases[c] for c, _ in rows])
    nu = draw_sensing_noise(rngs, n_steps, b, 0.05)
    zeta = draw_motor_noise(rngs, n_steps, motor_std_Nm) if motor_std_Nm > 0 else None
    K = np.array([lam[c] for c, _ in rows]) * DEG_PER_RAD
    res = simulate_dyad(
        ROBOT_ROBOT_TARGET.at(t0), K, 0.01 * K, nu, params=dyad, motor_noise_Nm=zeta
    )
    e = (res.target_rad[..., None] - res.angle_rad) * DEG_PER_RAD
    ed = (res.target_velocity_rad_s[..., None] - res.velocity_rad_s) * DEG_PER_RAD
    j = np.mean(e**2 + 0.01 * ed**2, axis=0) + 4.02 * (K / DEG_PER_RAD) ** 2  # (n, 2)
    return j.reshape(C, trials, 2).mean(axis=1)


def degenerate(quick: bool) -> str:
    """lambda = 0 on both robots against each reading's lambda*, in the plant."""
    conds = np.array([[0.0, 0.0], [3.0, 3.0], [7.0, 7.0], [0.0, 7.0]])
    trials = 2 if quick else 20
    lines = [
        "| disturbance | (b1, b2) deg | J1, J2 at lambda = 0 | "
        + " | ".join(f"J1, J2 at {r} lambda*" for r in READINGS)
        + " |",
        "|---|---|---|" + "---|" * len(READINGS),
    ]
    for label, kw in VARIANTS.items():
        maps = {r: soie_map(r, kw["motor_std_Nm"]) for r in READINGS}
        lam_sets = {"0": np.zeros((len(conds), 2))}
        for r, m in maps.items():
            lam_sets[r] = np.stack(
                [m.lookup(conds[:, 0], conds[:, 1]), m.lookup(conds[:, 1], conds[:, 0])], axis=1
            )
        costs = {k: plant_cost(v, conds, trials=trials, **kw) for k, v in lam_sets.items()}
        for i, c in enumerate(conds):
            cells = [f"{costs[k][i, 0]:.4g}, {costs[k][i, 1]:.4g}" for k in ("0", *READINGS)]
            lines.append(f"| {label} | ({c[0]:g}, {c[1]:g}) | " + " | ".join(cells) + " |")
    return (
        f"**Plant SOIE cost per 100 Hz sample** (mean over {trials} trials per cell)\n\n"
        + "\n".join(lines)
    )


def where_each_wins(hand: bool, motor_std_Nm: float, biases: tuple[float, ...], trials: int) -> str:
    """Per condition, the reading whose SOIE gains give the lowest plant cost of the pair."""
    b = np.array([(x, y) for x in biases for y in biases])
    costs = {}
    for r in READINGS:
        m = soie_map(r, motor_std_Nm)
        lam = np.stack([m.lookup(b[:, 0], b[:, 1]), m.lookup(b[:, 1], b[:, 0])], axis=1)
        costs[r] = plant_cost(lam, b, hand=hand, motor_std_Nm=motor_std_Nm, trials=trials).sum(1)
    stack = np.stack([costs[r] for r in READINGS])  # (readings, C)
    best = np.argmin(stack, axis=0)
    grid = np.array(READINGS)[best].reshape(len(biases), len(biases))
    lines = ["| b1 \\ b2 | " + " | ".join(f"{v:g}" for v in biases) + " |"]
    lines.append("|---|" + "---|" * len(biases))
    for i, v in enumerate(biases):
        lines.append(f"| {v:g} | " + " | ".join(grid[i]) + " |")
    wins = {r: int(np.sum(best == k)) for k, r in enumerate(READINGS)}
    mean = {r: float(np.mean(costs[r])) for r in READINGS}
    worst = {r: float(np.max((costs[r] - stack.min(0)) / stack.min(0))) for r in READINGS}
    tail = (
        f"wins: {wins}; mean pair cost: "
        + ", ".join(f"{r} {v:.4g}" for r, v in mean.items())
        + "; worst excess over the best reading: "
        + ", ".join(f"{r} {100 * v:.1f} %" for r, v in worst.items())
    )
    return "\n".join(lines) + "\n\n" + tail


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the 192-trial design (slower)")
    args = ap.parse_args()
    quick = not args.full
    for name, kw in VARIANTS.items():
        print(variant_table(name, kw["hand"], kw["motor_std_Nm"], quick))
        print()
    print(degenerate(quick))
    if quick:
        return
    for name, kw in list(VARIANTS.items())[:2]:
        print()
        print(f"**Lowest plant cost J1 + J2 per condition, {name}** (5 trials)")
        print()
        print(where_each_wins(kw["hand"], kw["motor_std_Nm"], tuple(map(float, range(8))), 5))


if __name__ == "__main__":
    main()
