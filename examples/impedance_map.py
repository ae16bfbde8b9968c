"""An impedance map over own x partner noise biases (the paper's Fig. 2A), saved as data.

Run: python examples/impedance_map.py [OUT_DIR]
"""

import sys
import tempfile

import numpy as np

from soie import ImpedanceMap, impedance_map

biases = np.arange(8.0)  # 0, 1, ..., 7 deg, as in the robot-robot experiment
m = impedance_map(biases, biases)
print("stiffness (Nm/rad), rows = own bias, columns = partner bias")
print(np.round(m.stiffness_Nm_per_rad, 1))
print(m.effect_sizes())

out = sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp()
m.save(out)  # impedance_map.csv, .parquet, .json and the heatmap .png
back = ImpedanceMap.load(out)
print(f"saved to {out}; lambda at (3.5, 2.0) deg = {back.lookup(3.5, 2.0):.4f}")
