"""The optimal impedance for your noise condition, exactly and by the paper's Monte Carlo.

Run: python examples/optimal_impedance.py
"""

from soie import MonteCarlo, optimal_impedance, paper_defaults

# Table I defaults, with a robot whose own sensing is biased by 7.01 deg and a partner
# whose tracking error (the haptic noise) is biased by 2.56 deg: the paper's NS condition.
params = paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56)

exact = optimal_impedance(params)
print(
    f"exact:       lambda* = {exact.lambda_:.4f}, "
    f"stiffness = {exact.stiffness_Nm_per_rad:.2f} Nm/rad"
)

# The paper's method: 500 sample paths, common random numbers across the lambda grid.
mc = optimal_impedance(params, method=MonteCarlo(n_paths=500, seed=0))
print(
    f"Monte Carlo: lambda* = {mc.lambda_:.4f}, stiffness = {mc.stiffness_Nm_per_rad:.2f} Nm/rad "
    f"(cost {mc.cost:.1f} ± {mc.cost_se:.1f}, exact {exact.cost:.1f})"
)
