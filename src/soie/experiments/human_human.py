"""Human-human interaction (Fig. 3): SOIE's prediction of cocontraction and tracking error.

Börner et al. (2022) connected 22 pairs of participants through the Hi5 and gave each
either sharp (a disk) or noisy (a cloud of dots) visual feedback of a common target. The
four conditions are named *self-partner*: SN, SS, NS, NN. The paper predicts each
participant's cocontraction and tracking error with the one-agent SOIE model and fits three
hyper-parameters to the condition means by particle swarm optimisation: the sensing bias
with sharp and with noisy feedback, and the effort weight R.

The model of one participant in condition XY (:mod:`soie.sim.human`):

- own sensing bias ``delta_nu`` = the X hyper-parameter (sharp or noisy), haptic bias
  ``delta_mu`` = the Y one (the partner's visual noise, as the paper uses Table I's two
  visual-noise means for both roles), both stds 0.05 deg;
- the relaxed wrist ``K_0 = 1.28 Nm/rad, D_0 = 0.064 Nm s/rad`` in ``A``, H = 17.32 Nm/rad,
  Q = diag(1, 0.01), T = 20 s, dt = 0.01 s;
- lambda* by :func:`soie.sim.human.soie_lambda`; **cocontraction** ``c = lambda (180/pi) /
  kappa`` Nm with ``kappa = 10`` Nm/rad per Nm (the stated gain of
  :func:`soie.sim.human.cocontraction_from_lambda`); **tracking error** the RMS of the
  model's error over the 20 s horizon (:func:`soie.sim.human.predicted_error_deg`).

The data of Börner et al. are not public. :func:`make_synthetic_dataset` makes a
**synthetic** data set with this model at known hyper-parameters, shipped as
``soie/data/synthetic_human_human.csv`` and labelled synthetic in its file name, its
``source`` column, the docs and the figure titles. Any CSV with the same columns can be
fitted instead (``soie fit-human --data FILE``; format in ``docs/human_data.md``).

The conditions and the data tables (reading, checking) are :mod:`soie.experiments.human_data`;
the swarm over the hyper-parameters and its search box are :mod:`soie.fit.human_human`; Fig. 3
is drawn by :mod:`soie.figures.fig3_human_human`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._io import atomic_write_json, write_figure, write_frame
from soie.experiments.human_data import (
    CONDITIONS,
    is_synthetic,
    noise_pattern,
    read_human_data,
    validate_human_data,
)
from soie.experiments.human_human_dyad import (
    HumanHumanDyad,
    dyad_settings,
    dyad_summary,
    simulate_human_human,
)
from soie.experiments.human_model import (
    condition_predictor,
    noise_masks,
    predict_conditions,
    predict_human_human,
)
from soie.fit.human_human import (
    PAPER_FREE,
    FitBounds,
    ParameterFit,
    fit_parameters,
    parse_free,
    targets,
)
from soie.fit.pso import SwarmResult
from soie.fit.results import PolishFit
from soie.params import CostParams
from soie.sim.human import (
    HumanHyper,
    WristParams,
    cocontraction_from_lambda,
    predicted_error_deg,
    soie_lambda,
)
from soie.sim.population import HumanPopulation

__all__ = [
    "SYNTHETIC_SOURCE",
    "HumanFit",
    "HumanHumanResult",
    "dyad_settings",
    "dyad_summary",
    "fit_human",
    "make_synthetic_dataset",
    "predict_conditions",
    "predict_human_human",
    "run_human_human",
]

FloatArray = NDArray[np.float64]

#: The label of the shipped data set; it is in every row's ``source``.
SYNTHETIC_SOURCE = (
    "SYNTHETIC: made by the soie SOIE model (sharp bias 2.56 deg, noisy bias 3.67 deg, "
    "effort weight 4.02); not experimental data"
)


def make_synthetic_dataset(
    seed: int = 0,
    *,
    hyper: HumanHyper | None = None,
    n_pairs: int = 22,
    population: HumanPopulation | None = None,
    wrist: WristParams | None = None,
    cost: CostParams | None = None,
) -> pd.DataFrame:
    """The synthetic human-human data set: SOIE's prediction at known hyper-parameters.

    The **means** are the model's prediction at ``hyper`` exactly (rounded to 6
    significant digits), so a fit can recover ``hyper``. The **sds** are the spread of
    the individual predictions of ``2 n_pairs`` simulated participants: participant i of a
    pair has a sensing-bias factor ``b_i`` and an effort weight ``R_i`` (log-normal spreads
    of :class:`soie.sim.population.HumanPopulation`), its own bias is ``b_i`` times the
    hyper-parameter of its own feedback and its haptic bias ``b_j`` times that of the
    partner's feedback.

    Parameters
    ----------
    seed : int
        Seed of the simulated participants.
    hyper : HumanHyper, optional
        The known hyper-parameters (Table I: 2.56 deg, 3.67 deg, 4.02).
    n_pairs : int
        Pairs, as in Börner et al. (22).
    population, wrist, cost : optional
        Spreads, the wrist (kappa) and the cost.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`~soie.fit.human_data.DATA_COLUMNS`, ``n`` and ``source``
        (which says SYNTHETIC).
    """
    h = HumanHyper() if hyper is None else hyper
    pop = HumanPopulation() if population is None else population
    w = WristParams() if wrist is None else wrist
    c = CostParams() if cost is None else cost
    if isinstance(n_pairs, bool) or not isinstance(n_pairs, int) or n_pairs < 1:
        raise InputError(f"n_pairs must be an integer >= 1, got {n_pairs!r}")
    mean = predict_human_human(h, wrist=w, cost=c)
    rng = np.random.default_rng(np.random.SeedSequence(int(seed)))
    m = 2 * n_pairs
    b = np.exp(pop.bias_spread * rng.standard_normal(m))
    r = h.effort_weight * np.exp(pop.effort_weight_spread * rng.standard_normal(m))
    partner_of = np.arange(m) ^ 1  # 0-1, 2-3, ... are pairs
    own_n, par_n = noise_masks(CONDITIONS)
    s, n = h.sharp_bias_deg, h.noisy_bias_deg
    own = b[:, None] * (s + (n - s) * own_n)
    partner = b[partner_of][:, None] * (s + (n - s) * par_n)
    lam = soie_lambda(own, partner, r[:, None], wrist=w, cost=c)
    err = predicted_error_deg(own, partner, lam, wrist=w, cost=c)
    coc = cocontraction_from_lambda(lam, gain_per_rad=w.stiffness_gain_per_rad)

    def sig(x: ArrayLike) -> FloatArray:
        a = np.asarray(x, dtype=float)
        return np.array([float(f"{v:.6g}") for v in a.ravel()]).reshape(a.shape)

    return pd.DataFrame(
        {
            "condition": list(CONDITIONS),
            "cocontraction_mean_Nm": sig(mean["cocontraction_Nm"]),
            "cocontraction_sd_Nm": sig(coc.std(axis=0, ddof=1)),
            "error_mean_deg": sig(mean["error_deg"]),
            "error_sd_deg": sig(err.std(axis=0, ddof=1)),
            "n": m,
            "source": SYNTHETIC_SOURCE,
        }
    )


# ------------------------------------------------------------------------------ the fit


@dataclass(frozen=True, eq=False)
class HumanFit:
    """Result of :func:`fit_human`.

    Attributes
    ----------
    hyper : HumanHyper
        The fitted (or, for parameters not free, fixed) sensing biases and effort weight.
    objective : float
        Mean squared scaled residual at the fit (dimensionless).
    prediction : pandas.DataFrame
        :func:`predict_human_human` at the fit, for the data's conditions.
    data : pandas.DataFrame
        The validated data.
    scales : dict
        The residual scale of each measure (``cocontraction_Nm``, ``error_deg``).
    result : ParameterFit
        The fit of :func:`soie.fit.human_human.fit_parameters`: the swarm's own result, the
        polish, the seed spread and the identifiability checks.
    seed : int
    """

    hyper: HumanHyper
    objective: float
    prediction: pd.DataFrame
    data: pd.DataFrame
    scales: dict[str, float]
    result: ParameterFit
    seed: int

    @property
    def swarm(self) -> SwarmResult:
        """The particle swarm run, in search coordinates."""
        return self.result.swarm.result

    @property
    def polished(self) -> PolishFit:
        """The least-squares polish (``improved``: whether it moved the fit)."""
        return self.result.polished

    @property
    def bounds(self) -> FitBounds:
        """The search box."""
        return self.result.bounds

    @property
    def stiffness_gain_per_rad(self) -> float:
        """kappa at the fit (fitted or fixed), Nm/rad per Nm."""
        return self.result.values["stiffness_gain_per_rad"]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary of the fit.

        The fitted values (polished when the polish improved) with ``objective``; ``free``,
        ``fixed``; ``swarm`` (the swarm's own best point, objective, ``n_iter``,
        ``n_evals``, ``converged``, ``trace``) and ``polished`` (the polished point,
        objective, ``ran``, ``improved``); ``seed_spread`` and ``identifiability`` when
        computed. ``swarm_best``, ``n_iter``, ``n_evals`` and ``converged`` repeat the swarm's.
        """
        r = self.result
        out: dict[str, Any] = {
            "sharp_bias_deg": self.hyper.sharp_bias_deg,
            "noisy_bias_deg": self.hyper.noisy_bias_deg,
            "effort_weight": self.hyper.effort_weight,
            "stiffness_gain_per_rad": self.stiffness_gain_per_rad,
            "objective": self.objective,
            "free": list(r.free),
            "fixed": dict(r.fixed),
            "scales": dict(self.scales),
            "n_iter": self.swarm.n_iter,
            "n_evals": self.swarm.n_evals,
            "converged": self.swarm.converged,
            "swarm_best": {**r.swarm.values, "objective": r.swarm.objective},
            "swarm": r.swarm.to_dict(),
            "polished": r.polished.to_dict(),
            "seed": self.seed,
            "conditions": list(self.data["condition"]),
        }
        if r.seed_spread is not None:
            out["seed_spread"] = r.seed_spread.to_dict()
        if r.identifiability is not None:
            out["identifiability"] = r.identifiability
        return out


def fit_human(
    data: pd.DataFrame,
    *,
    seed: int = 0,
    n_particles: int = 24,
    n_iter: int = 60,
    bounds: FitBounds | None = None,
    wrist: WristParams | None = None,
    cost: CostParams | None = None,
    polish: bool = True,
    free: str | tuple[str, ...] = PAPER_FREE,
    hyper: HumanHyper | None = None,
    n_seeds: int = 1,
    identify: bool = False,
) -> HumanFit:
    """Fit the human model's parameters to condition means by particle swarm optimisation.

    The objective is the mean over conditions and the two measures of the squared
    residual ``(model - data mean) / scale``, the scale of a measure being the RMS of its
    sds over conditions (the typical participant spread; the mean of its means when every
    sd is 0). Every particle's conditions are one batched SOIE optimisation. The swarm, its
    search coordinates, the least-squares polish and the checks are
    :func:`soie.fit.human_human.fit_parameters`'s, with
    :func:`soie.experiments.human_model.condition_predictor`.

    Parameters
    ----------
    data : pandas.DataFrame
        Columns :data:`~soie.fit.human_data.DATA_COLUMNS` (see
        :func:`~soie.fit.human_data.validate_human_data`).
    seed : int
        Seed of the swarm.
    n_particles, n_iter : int
        Swarm size and iterations (:func:`soie.fit.pso.particle_swarm`).
    bounds : FitBounds, optional
        The search box.
    wrist, cost : optional
        The model (defaults as :func:`predict_human_human`); kappa, when not free, is the
        wrist's ``stiffness_gain_per_rad``.
    polish : bool
        Refine the swarm's best point by least squares; False gives the swarm alone, as in
        the paper.
    free : str or tuple of str
        The free parameters (:data:`~soie.fit.human_human.PARAMETERS`, comma list or
        tuple); default the paper's three.
    hyper : HumanHyper, optional
        Values of the biases and R that are not free (Table I by default).
    n_seeds, identify : optional
        As :func:`soie.fit.human_human.fit_parameters` (default: no seed spread, no checks).

    Returns
    -------
    HumanFit
    """
    df = validate_human_data(data)
    w = WristParams() if wrist is None else wrist
    c = CostParams() if cost is None else cost
    h0 = HumanHyper() if hyper is None else hyper
    conds = tuple(df["condition"])
    names = parse_free(free)
    start = {
        "sharp_bias_deg": h0.sharp_bias_deg,
        "noisy_bias_deg": h0.noisy_bias_deg,
        "effort_weight": h0.effort_weight,
        "stiffness_gain_per_rad": w.stiffness_gain_per_rad,
    }
    fixed = {n: v for n, v in start.items() if n not in names}
    predict = condition_predictor(conds, (*names, *fixed), wrist=w, cost=c)
    found = fit_parameters(
        predict,
        df,
        names,
        fixed=fixed,
        bounds=bounds,
        seed=seed,
        n_particles=n_particles,
        n_iter=n_iter,
        polish=polish,
        n_seeds=n_seeds,
        identify=identify,
    )
    v = found.values
    hyper_fit = HumanHyper(
        sharp_bias_deg=v["sharp_bias_deg"],
        noisy_bias_deg=v["noisy_bias_deg"],
        effort_weight=v["effort_weight"],
    )
    w_fit = replace(w, stiffness_gain_per_rad=v["stiffness_gain_per_rad"])
    pred = predict_human_human(hyper_fit, wrist=w_fit, cost=c, conditions=conds)
    t = targets(df)
    return HumanFit(
        hyper=hyper_fit,
        objective=found.objective,
        prediction=pred,
        data=df,
        scales={"cocontraction_Nm": t.cocontraction_scale_Nm, "error_deg": t.error_scale_deg},
        result=found,
        seed=int(seed),
    )


# ------------------------------------------------------------------------------ the run


def _table_dict(table: pd.DataFrame) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for row in table.to_dict(orient="records"):
        cond = str(row.pop("condition"))
        out[cond] = {str(k): float(v) for k, v in row.items()}
    return out


@dataclass(frozen=True, eq=False)
class HumanHumanResult:
    """Fig. 3: the prediction at given hyper-parameters and the fit to data.

    Attributes
    ----------
    prediction : pandas.DataFrame
        :func:`predict_human_human` at ``hyper``.
    hyper : HumanHyper
        The hyper-parameters of ``prediction`` (Table I by default).
    fit : HumanFit
        The fit to ``fit.data``.
    data_label : str
        Where the data came from (the shipped synthetic set, or a file).
    synthetic : bool
        Whether the data are synthetic (a ``source`` column says so).
    truth : HumanHyper or None
        The known hyper-parameters, for the shipped synthetic set.
    extra : dict
        More entries for ``summary.json``.
    dyad : HumanHumanDyad or None
        The time-domain experiment (:mod:`soie.experiments.human_human_dyad`), if run.
    """

    prediction: pd.DataFrame
    hyper: HumanHyper
    fit: HumanFit
    data_label: str
    synthetic: bool
    truth: HumanHyper | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    dyad: HumanHumanDyad | None = None

    @property
    def summary(self) -> dict[str, Any]:
        """The content of ``summary.json``.

        ``fit`` is :meth:`HumanFit.to_dict`; when the fit computed its seed spread and
        identifiability checks, ``swarm``, ``polished``, ``seed_spread`` and
        ``identifiability`` are also at the top level.
        """
        fit = self.fit.to_dict()
        out: dict[str, Any] = {
            "data": self.data_label,
            "synthetic_data": self.synthetic,
            "conditions": list(CONDITIONS),
            "cocontraction_unit": (
                "Nm: c = lambda (180/pi) / kappa with kappa = "
                f"{WristParams().stiffness_gain_per_rad:g} Nm/rad of stiffness "
                "per Nm of cocontraction in the prediction; the fit's kappa is "
                "fit.stiffness_gain_per_rad"
            ),
            "hyper": {
                "sharp_bias_deg": self.hyper.sharp_bias_deg,
                "noisy_bias_deg": self.hyper.noisy_bias_deg,
                "effort_weight": self.hyper.effort_weight,
            },
            "prediction": _table_dict(self.prediction),
            "pattern": noise_pattern(self.prediction, "cocontraction_Nm"),
            "error_pattern": noise_pattern(self.prediction, "error_deg"),
            "fit": fit,
            "fitted_prediction": _table_dict(self.fit.prediction),
        }
        if self.truth is not None:
            out["truth"] = {
                "sharp_bias_deg": self.truth.sharp_bias_deg,
                "noisy_bias_deg": self.truth.noisy_bias_deg,
                "effort_weight": self.truth.effort_weight,
            }
        out["paper"] = {
            "pattern": (
                "cocontraction decreases with own visual noise and increases with the partner's; "
                "own noise has the larger effect; the error is affected by both"
            ),
            "table_I_visual_noise_deg": {"sharp": 2.56, "noisy": 3.67},
            "effort_weight": 4.02,
        }
        if "seed_spread" in fit or "identifiability" in fit:
            for key in ("swarm", "polished", "seed_spread", "identifiability"):
                if key in fit:
                    out[key] = fit[key]
        if self.dyad is not None:
            out.update(dyad_summary(self.dyad, self.prediction))
        out.update(self.extra)
        return out

    @property
    def figure_name(self) -> str:
        """File name of Fig. 3 for this result: ``fig3_synthetic.png`` on synthetic data."""
        return "fig3_synthetic.png" if self.synthetic else "fig3.png"

    def save(self, out_dir: str | Path, *, figure: Any | None = None) -> dict[str, Path]:
        """Write ``prediction.csv``, ``fit_prediction.csv``, the figure, ``summary.json``.

        Parameters
        ----------
        out_dir : str or Path
            Output folder (made if missing).
        figure : matplotlib.figure.Figure, optional
            Fig. 3 of this result (:func:`soie.figures.fig3_human_human.result_figure`), written
            as :attr:`figure_name`; none is written when omitted (the experiment does not
            plot).
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {
            "prediction": write_frame(self.prediction, out / "prediction.csv"),
            "fit_prediction": write_frame(self.fit.prediction, out / "fit_prediction.csv"),
        }
        if self.dyad is not None:
            paths["dyad_trials"] = write_frame(self.dyad.trials, out / "dyad_trials.parquet")
            paths["dyad_conditions"] = write_frame(self.dyad.table, out / "dyad_conditions.csv")
        if figure is not None:
            paths["figure"] = write_figure(figure, out / self.figure_name)
        paths["summary"] = atomic_write_json(out / "summary.json", self.summary)
        return paths


def run_human_human(
    *,
    seed: int = 0,
    data: pd.DataFrame | str | Path | None = None,
    hyper: HumanHyper | None = None,
    quick: bool = False,
    wrist: WristParams | None = None,
    cost: CostParams | None = None,
    reading: str = "paper",
    free: str | tuple[str, ...] = PAPER_FREE,
    kappa: float | None = None,
    n_seeds: int = 1,
    identify: bool = False,
    dyad: bool = True,
    pairs: int | None = None,
    haptic: Literal["white", "markov"] = "white",
) -> HumanHumanResult:
    """Fig. 3: the SOIE prediction and its fit to human-human data.

    Parameters
    ----------
    seed : int
        Seed of the particle swarm.
    data : DataFrame, path or None
        The data to fit; None: the shipped synthetic set
        (:func:`soie.data.read_dataset` ``("synthetic_human_human")``).
    hyper : HumanHyper, optional
        Hyper-parameters of the prediction (Table I by default).
    quick : bool
        A smaller swarm (12 particles, 25 iterations).
    wrist, cost : optional
        The model.
    reading : {"paper", "plant"}
        The one-agent reading of the prediction (:func:`predict_human_human`); the fit to
        the data keeps the paper's model (the shipped synthetic set was made with it). The
        summary carries it under ``reading``.
    free : str or tuple of str
        The fitted parameters (:func:`fit_human`); default the paper's three.
    kappa : float, optional
        The fixed cocontraction gain kappa of the fit, Nm/rad per Nm (default the wrist's,
        10); ignored when kappa is free.
    n_seeds, identify : optional
        The seed spread and the identifiability checks of the fit (:func:`fit_human`).
    dyad : bool
        Also run the time-domain experiment, two sensing humans per pair on the simulated
        Hi5 (:func:`soie.experiments.human_human_dyad.simulate_human_human`, seeded by
        ``seed``); its table is the summary's ``dyad``.
    pairs : int, optional
        Its simulated pairs: 22 by default (Börner et al.); ``quick`` runs 4 pairs of
        6 trials per block (:func:`dyad_settings`).
    haptic : {"white", "markov"}
        How its humans model what they feel
        (:class:`~soie.experiments.human_human_dyad.DyadSettings`).

    Returns
    -------
    HumanHumanResult
    """
    from soie.data import read_dataset

    h = HumanHyper() if hyper is None else hyper
    truth = None
    if data is None:
        df = read_dataset("synthetic_human_human")
        label = "soie/data/synthetic_human_human.csv (SYNTHETIC, made by the model)"
        truth = HumanHyper()
    elif isinstance(data, pd.DataFrame):
        df = validate_human_data(data)
        label = "a data table"
    else:
        df = read_human_data(data)
        label = str(data)
    pred = predict_human_human(h, wrist=wrist, cost=cost, reading=reading)
    n_particles, n_iter = (12, 25) if quick else (24, 60)
    w_fit = WristParams() if wrist is None else wrist
    if kappa is not None:
        w_fit = replace(w_fit, stiffness_gain_per_rad=float(kappa))
    fit = fit_human(
        df,
        seed=seed,
        n_particles=n_particles,
        n_iter=n_iter,
        wrist=w_fit,
        cost=cost,
        free=free,
        n_seeds=n_seeds,
        identify=identify,
    )
    sim = None
    if dyad:
        sim = simulate_human_human(
            seed=seed, settings=replace(dyad_settings(quick, pairs), haptic=haptic)
        )
    return HumanHumanResult(
        prediction=pred,
        hyper=h,
        fit=fit,
        data_label=label,
        synthetic=is_synthetic(df),
        truth=truth,
        extra={"reading": reading},
        dyad=sim,
    )
