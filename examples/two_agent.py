"""Beyond the paper: both partners optimised together, and impedance that varies in time.

Run: python examples/two_agent.py
"""

from soie import paper_defaults
from soie.beyond import Dyad, fixed_point, optimal_schedule

params = paper_defaults().with_(own_bias_deg=7.01, partner_bias_deg=2.56)  # NS
fp = fixed_point(Dyad.from_params(params, partner_motor_std_Nm=0.2))
print(
    f"two-agent fixed point: lambda {fp.lambda_self:.4f} / {fp.lambda_partner:.4f}, "
    f"{fp.iterations} iterations, converged {fp.converged}"
)

s = optimal_schedule(params, n_knots=20, initial_error_deg=5.0)
print(f"constant cost {s.cost_constant:.1f}, time-varying cost {s.cost_time_varying:.1f}")
