"""The optimal impedance lambda* = argmin Jbar over [lambda_min, lambda_max] (Methods).

The search (a grid, a bounded zoom, a parabolic polish, batched over conditions) is
:func:`soie.search.optimize_conditions`, re-exported here with :class:`BatchOptimum`.
``reading=`` picks the model whose cost is searched (:mod:`soie.readings`): the paper's
eq_mean (default), the plant's signs, or the two-agent fixed point. ``at_bound`` says when
lambda* sits on a bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from soie._errors import InputError
from soie.equilibrium import fixed_points
from soie.joint import two_agent_costs
from soie.methods import CostMethod, Exact
from soie.model import DEG_PER_RAD, LinearAgent, NoiseModel
from soie.params import SOIEParams
from soie.readings import check_reading, dyad_of, one_agent_noise
from soie.sampled import SampledModel, sampled_costs
from soie.sampled_equilibrium import sampled_equilibria
from soie.search import BatchOptimum, optimize_conditions

__all__ = ["BatchOptimum", "OptimalImpedance", "optimal_impedance", "optimize_conditions"]


@dataclass(frozen=True, eq=False)
class OptimalImpedance:
    """lambda* for one noise condition.

    Attributes
    ----------
    lambda_ : float
        lambda*, dimensionless (L = lambda [1 Nm/deg, rho Nm s/deg]).
    stiffness_Nm_per_rad : float
        Control stiffness lambda* 180/pi, Nm/rad.
    damping_Nms_per_rad : float
        Control viscosity rho lambda* 180/pi, Nm s/rad.
    cost : float
        Jbar(lambda*), dimensionless.
    cost_se : float
        Its standard error (0 for the exact method), same units.
    at_bound : bool
        lambda* is on lambda_min or lambda_max.
    method : str
        "exact" or "montecarlo".
    grid_lambda, grid_cost : ndarray, shape (G,)
        The grid stage (lambda, dimensionless, and Jbar), for plots of the cost curve.
    reading : str
        The reading of the model that picked lambda* (:mod:`soie.readings`).
    partner_lambda : float or None
        ``dyad`` and ``sampled`` readings: the partner's lambda at the fixed point,
        dimensionless; else None.
    status : str
        ``dyad`` and ``sampled`` readings: the fixed point's status ("converged", "cycle",
        "max_iterations"); "converged" for the one-agent readings.
    period_s : float or None
        ``sampled`` reading: the control period of the model, s; else None.
    equilibrium : dict or None
        ``sampled`` reading: the iteration's start, and another fixed point where one was
        found (:meth:`soie.sampled_equilibrium.SampledEquilibria.to_dict`); else None.
    """

    lambda_: float
    stiffness_Nm_per_rad: float
    damping_Nms_per_rad: float
    cost: float
    cost_se: float
    at_bound: bool
    method: str
    grid_lambda: NDArray[np.float64]
    grid_cost: NDArray[np.float64]
    reading: str = "paper"
    partner_lambda: float | None = None
    status: str = "converged"
    period_s: float | None = None
    equilibrium: dict[str, object] | None = None

    def to_dict(self) -> dict[str, object]:
        """The JSON keys of ``soie optimize --json`` (``partner_lambda`` for the two-agent
        readings, ``period_s`` and the equilibrium's start and others for ``sampled``)."""
        out: dict[str, object] = {
            "lambda": self.lambda_,
            "stiffness_Nm_per_rad": self.stiffness_Nm_per_rad,
            "damping_Nms_per_rad": self.damping_Nms_per_rad,
            "cost": self.cost,
            "cost_se": self.cost_se,
            "at_bound": self.at_bound,
            "method": self.method,
            "reading": self.reading,
        }
        if self.partner_lambda is not None:
            out.update(partner_lambda=self.partner_lambda, status=self.status)
        if self.period_s is not None:
            out["period_s"] = self.period_s
        if self.equilibrium is not None:
            out.update(self.equilibrium)
        return out


def optimal_impedance(
    params: SOIEParams,
    *,
    reading: str = "paper",
    method: CostMethod | None = None,
    grid_points: int = 101,
    zoom_points: int = 21,
    zoom_levels: int = 2,
    period_s: float = 0.001,
    sampled: SampledModel | None = None,
) -> OptimalImpedance:
    """lambda* for the noise condition of ``params``, under a reading of the model.

    Parameters
    ----------
    params : SOIEParams
        Agent, noise and cost (see :func:`soie.params.paper_defaults`).
    reading : {"paper", "plant", "dyad", "sampled"}
        Which model picks lambda (:mod:`soie.readings`). ``"paper"`` (default): eq_mean as
        written, today's numbers bit for bit. ``"plant"``: the own bias negated. ``"dyad"``:
        the own robot's lambda at the two-agent fixed point (:func:`soie.readings.dyad_of`
        reads ``params.noise.partner_*`` as the partner's sensing noise); exact method only,
        its own zoom (``zoom_points`` and ``zoom_levels`` are not used). ``"sampled"``: the
        same for the two-agent model sampled at the device's period (:mod:`soie.sampled`).
    method : CostMethod, optional
        :class:`~soie.methods.Exact` (default) or :class:`~soie.methods.MonteCarlo`.
    grid_points, zoom_points, zoom_levels : int
        See :func:`soie.search.optimize_conditions`.
    period_s : float
        ``"sampled"``: the control period, s (0.001); the model is
        :meth:`soie.sampled.SampledModel.robot_robot` of ``params`` at this period.
    sampled : SampledModel, optional
        ``"sampled"``: the model itself (another partner, horizon or period), in place of
        the robot-robot one; its members' biases are those of ``params.noise``.

    Returns
    -------
    OptimalImpedance
        lambda*, the stiffness and viscosity it gives, its cost and the grid stage (for
        ``"dyad"``: the own robot's cost over the grid with the partner at its fixed-point
        lambda, ``partner_lambda``).

    Examples
    --------
    >>> from soie import paper_defaults, optimal_impedance
    >>> r = optimal_impedance(paper_defaults().with_(own_bias_deg=0.0, partner_bias_deg=3.67))
    >>> round(r.stiffness_Nm_per_rad, 2)
    30.79
    """
    name = check_reading(reading)
    cost_method: CostMethod = Exact() if method is None else method
    if name == "dyad":
        return _dyad_optimum(params, cost_method, grid_points)
    if name == "sampled":
        model = SampledModel.robot_robot(params, period_s=period_s) if sampled is None else sampled
        return _sampled_optimum(params, model, cost_method, grid_points)
    agent = LinearAgent.from_params(params.agent)
    noise = one_agent_noise(NoiseModel.from_params(params.noise), name)
    r = optimize_conditions(
        agent,
        noise,
        params.cost,
        method=cost_method,
        grid_points=grid_points,
        zoom_points=zoom_points,
        zoom_levels=zoom_levels,
    )
    lam = float(r.lam[0])
    return OptimalImpedance(
        lambda_=lam,
        stiffness_Nm_per_rad=lam * DEG_PER_RAD,
        damping_Nms_per_rad=lam * DEG_PER_RAD * params.agent.rho_s,
        cost=float(r.cost[0]),
        cost_se=float(r.se[0]),
        at_bound=bool(r.at_bound[0]),
        method=cost_method.name,
        grid_lambda=r.grid,
        grid_cost=r.grid_cost[0],
        reading=name,
    )


def _dyad_optimum(params: SOIEParams, method: CostMethod, grid_points: int) -> OptimalImpedance:
    """The own robot's lambda at the two-agent fixed point (the ``dyad`` reading)."""
    if not isinstance(method, Exact):
        raise InputError("the dyad reading is computed from exact moments: use method=Exact()")
    dyad = dyad_of(params)
    fp = fixed_points(
        dyad, [params.noise.own_bias_deg], [params.noise.partner_bias_deg], grid_points=grid_points
    )
    lam, partner = float(fp.lam[0, 0]), float(fp.lam[0, 1])
    c = params.cost
    grid = np.linspace(c.lambda_min, c.lambda_max, grid_points)
    grid_cost, _ = two_agent_costs(dyad, grid, partner)
    span = c.lambda_max - c.lambda_min
    return OptimalImpedance(
        lambda_=lam,
        stiffness_Nm_per_rad=lam * DEG_PER_RAD,
        damping_Nms_per_rad=lam * DEG_PER_RAD * params.agent.rho_s,
        cost=float(fp.cost[0, 0]),
        cost_se=0.0,
        at_bound=bool(lam <= c.lambda_min + 1e-9 * span or lam >= c.lambda_max - 1e-9 * span),
        method=method.name,
        grid_lambda=grid,
        grid_cost=np.asarray(grid_cost, dtype=float),
        reading="dyad",
        partner_lambda=partner,
        status=str(fp.status[0]),
    )


def _sampled_optimum(
    params: SOIEParams, model: SampledModel, method: CostMethod, grid_points: int
) -> OptimalImpedance:
    """The own robot's lambda at the sampled model's fixed point (the ``sampled`` reading)."""
    if not isinstance(method, Exact):
        raise InputError("the sampled reading is computed from exact moments: use method=Exact()")
    ob, pb = params.noise.own_bias_deg, params.noise.partner_bias_deg
    eq = sampled_equilibria(model, [ob], [pb], grid_points=grid_points)
    lam, partner = float(eq.lam[0, 0]), float(eq.lam[0, 1])
    c = model.dyad.own.cost
    grid = np.linspace(c.lambda_min, c.lambda_max, grid_points)
    grid_cost, _ = sampled_costs(model, grid, partner, ob, pb)
    span = c.lambda_max - c.lambda_min
    rho = model.dyad.own.agent.rho_s
    return OptimalImpedance(
        lambda_=lam,
        stiffness_Nm_per_rad=lam * DEG_PER_RAD,
        damping_Nms_per_rad=lam * DEG_PER_RAD * rho,
        cost=float(eq.cost[0, 0]),
        cost_se=0.0,
        at_bound=bool(lam <= c.lambda_min + 1e-9 * span or lam >= c.lambda_max - 1e-9 * span),
        method=method.name,
        grid_lambda=grid,
        grid_cost=np.asarray(grid_cost, dtype=float),
        reading="sampled",
        partner_lambda=partner,
        status=str(eq.status[0]),
        period_s=model.period_s,
        equilibrium={**eq.to_dict(0), "horizon_s": model.horizon_s},
    )
