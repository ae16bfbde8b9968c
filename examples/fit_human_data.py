"""Fit SOIE's three hyper-parameters to human-human condition means by particle swarm.

The shipped data set is SYNTHETIC (made by the model with known hyper-parameters); give
your own CSV with the same columns (docs/human_data.md). Run: python examples/fit_human_data.py
"""

from soie.data import read_dataset
from soie.experiments.human_human import fit_human

data = read_dataset("synthetic_human_human")  # SYNTHETIC: sharp 2.56, noisy 3.67 deg, R 4.02
print(data.head(4))
fit = fit_human(data, seed=0, n_particles=16, n_iter=25)
print("fitted:", fit.hyper)
