"""The robot-robot experiment (Fig. 2) on a reduced grid of noise conditions.

Run: python examples/robot_robot.py
"""

from soie.experiments import run_robot_robot

r = run_robot_robot(seed=0, quick=True)  # biases 0, 3, 7 deg: 27 trials of 10 s at 1 kHz
s = r.summary
for measure in ("effort_rms_Nm", "error_rms_deg", "snr_db"):
    v = s[measure]
    print(f"{measure:15s} SOIE {v['soie']:.3f}  high {v['high']:.3f}  low {v['low']:.3f}")
print("error difference vs noise difference r:", s["error_diff_vs_noise_diff_r"])
print(r.trials[["controller", "bias_1_deg", "bias_2_deg", "effort_rms_Nm"]].head())
