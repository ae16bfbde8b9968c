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

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._io import atomic_write_json, write_figure, write_frame
from soie.experiments.human_data import (
    CONDITIONS,
    check_conditions,
    condition_biases,
    is_synthetic,
    noise_pattern,
    read_human_data,
    validate_human_data,
)
from soie.experiments.human_human_dyad import (
    DyadSettings,
    HumanHumanDyad,
    pair_effects,
    simulate_human_human,
)
from soie.fit.human_human import FitBounds, fit_hyper
from soie.fit.pso import SwarmResult
from soie.model import DEG_PER_RAD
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


def _masks(conditions: tuple[str, ...]) -> tuple[FloatArray, FloatArray]:
    own_noisy = np.array([c[0] == "N" for c in conditions], dtype=float)
    partner_noisy = np.array([c[1] == "N" for c in conditions], dtype=float)
    return own_noisy, partner_noisy


def predict_conditions(
    sharp_bias_deg: ArrayLike,
    noisy_bias_deg: ArrayLike,
    effort_weight: ArrayLike,
    conditions: tuple[str, ...],
    *,
    wrist: WristParams,
    cost: CostParams,
    reading: str = "paper",
) -> tuple[FloatArray, FloatArray]:
    """lambda* and predicted error of P hyper-parameter sets in C conditions, batched.

    Condition XY gives the own bias of feedback X and the haptic bias of feedback Y
    (:func:`~soie.experiments.human_data.condition_biases`); all P x C impedance choices are one
    batched SOIE optimisation (:func:`soie.sim.human.soie_lambda`).

    Parameters
    ----------
    sharp_bias_deg, noisy_bias_deg : array_like, shape (P,)
        The sensing biases of each set, deg.
    effort_weight : array_like, shape (P,)
        R of each set (dimensionless), > 0.
    conditions : tuple of str
        Upper-case conditions of :data:`~soie.experiments.human_data.CONDITIONS`.
    wrist : WristParams
        The human SOIE agent.
    cost : CostParams
        The cost (Q, horizon).
    reading : {"paper", "plant"}
        The one-agent reading of the model (:func:`soie.sim.human.soie_lambda`).

    Returns
    -------
    lam, error_deg : ndarray, shape (P, C)
        lambda* (dimensionless) and the RMS error over the horizon
        (:func:`soie.sim.human.predicted_error_deg`), deg.
    """
    own_n, par_n = _masks(conditions)
    s = np.asarray(sharp_bias_deg, dtype=float)[:, None]
    n = np.asarray(noisy_bias_deg, dtype=float)[:, None]
    own = s + (n - s) * own_n
    partner = s + (n - s) * par_n
    r = np.broadcast_to(np.asarray(effort_weight, dtype=float)[:, None], own.shape)
    lam = soie_lambda(own, partner, r, wrist=wrist, cost=cost, reading=reading)
    err = predicted_error_deg(own, partner, lam, wrist=wrist, cost=cost, reading=reading)
    return lam, err


def predict_human_human(
    hyper: HumanHyper | None = None,
    *,
    wrist: WristParams | None = None,
    cost: CostParams | None = None,
    conditions: tuple[str, ...] = CONDITIONS,
    reading: str = "paper",
) -> pd.DataFrame:
    """SOIE's cocontraction and tracking error in each human-human condition.

    Parameters
    ----------
    hyper : HumanHyper, optional
        Sensing biases and effort weight (Table I: 2.56, 3.67 deg, 4.02).
    wrist : WristParams, optional
        The human SOIE agent and the cocontraction gain kappa.
    cost : CostParams, optional
        Paper defaults.
    conditions : tuple of str
        A subset of :data:`~soie.experiments.human_data.CONDITIONS`.
    reading : {"paper", "plant"}
        The one-agent reading of the model (:func:`soie.sim.human.soie_lambda`).

    Returns
    -------
    pandas.DataFrame
        One row per condition: ``condition``, ``own_bias_deg``, ``partner_bias_deg``,
        ``lambda``, ``stiffness_Nm_per_rad``, ``cocontraction_Nm``, ``error_deg``.
    """
    h = HumanHyper() if hyper is None else hyper
    w = WristParams() if wrist is None else wrist
    c = CostParams() if cost is None else cost
    conds = check_conditions(conditions)
    lam, err = predict_conditions(
        np.array([h.sharp_bias_deg]),
        np.array([h.noisy_bias_deg]),
        np.array([h.effort_weight]),
        conds,
        wrist=w,
        cost=c,
        reading=reading,
    )
    own = [condition_biases(k, h.sharp_bias_deg, h.noisy_bias_deg) for k in conds]
    return pd.DataFrame(
        {
            "condition": list(conds),
            "own_bias_deg": [o for o, _ in own],
            "partner_bias_deg": [p for _, p in own],
            "lambda": lam[0],
            "stiffness_Nm_per_rad": lam[0] * DEG_PER_RAD,
            "cocontraction_Nm": cocontraction_from_lambda(
                lam[0], gain_per_rad=w.stiffness_gain_per_rad
            ),
            "error_deg": err[0],
        }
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
        Columns :data:`~soie.experiments.human_data.DATA_COLUMNS`, ``n`` and ``source``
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
    own_n, par_n = _masks(CONDITIONS)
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
        The fitted sensing biases and effort weight.
    objective : float
        Mean squared scaled residual at the fit (dimensionless).
    prediction : pandas.DataFrame
        :func:`predict_human_human` at the fit, for the data's conditions.
    data : pandas.DataFrame
        The validated data.
    scales : dict
        The residual scale of each measure (``cocontraction_Nm``, ``error_deg``).
    swarm : SwarmResult
        The particle swarm run (its best point is in ``to_dict()["swarm_best"]``).
    seed : int
    polished : bool
        Whether the least-squares polish improved on the swarm's best point.
    bounds : FitBounds
        The search box.
    """

    hyper: HumanHyper
    objective: float
    prediction: pd.DataFrame
    data: pd.DataFrame
    scales: dict[str, float]
    swarm: SwarmResult
    seed: int
    polished: bool = False
    bounds: FitBounds = field(default_factory=FitBounds)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary of the fit."""
        return {
            "sharp_bias_deg": self.hyper.sharp_bias_deg,
            "noisy_bias_deg": self.hyper.noisy_bias_deg,
            "effort_weight": self.hyper.effort_weight,
            "objective": self.objective,
            "scales": dict(self.scales),
            "n_iter": self.swarm.n_iter,
            "n_evals": self.swarm.n_evals,
            "converged": self.swarm.converged,
            "swarm_best": dict(
                zip(
                    ("sharp_bias_deg", "noisy_bias_deg", "effort_weight"),
                    (float(v) for v in self.bounds.to_hyper(np.asarray(self.swarm.x))),
                    strict=True,
                ),
                objective=float(self.swarm.fun),
            ),
            "polished": self.polished,
            "seed": self.seed,
            "conditions": list(self.data["condition"]),
        }


def _scale(mean: FloatArray, sd: FloatArray) -> float:
    s = math.sqrt(float(np.mean(sd**2)))
    if s > 0:
        return s
    m = float(np.mean(np.abs(mean)))
    return m if m > 0 else 1.0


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
) -> HumanFit:
    """Fit the three hyper-parameters to condition means by particle swarm optimisation.

    The objective is the mean over conditions and the two measures of the squared
    residual ``(model - data mean) / scale``, the scale of a measure being the RMS of its
    sds over conditions (the typical participant spread; the mean of its means when every
    sd is 0). Every particle's conditions are one batched SOIE optimisation. The swarm, its
    search coordinates and the least-squares polish are :func:`soie.fit.human_human.fit_hyper`'s.

    Parameters
    ----------
    data : pandas.DataFrame
        Columns :data:`~soie.experiments.human_data.DATA_COLUMNS` (see
        :func:`~soie.experiments.human_data.validate_human_data`).
    seed : int
        Seed of the swarm.
    n_particles, n_iter : int
        Swarm size and iterations (:func:`soie.fit.pso.particle_swarm`).
    bounds : FitBounds, optional
        The search box.
    wrist, cost : optional
        The model (defaults as :func:`predict_human_human`).
    polish : bool
        Refine the swarm's best point by least squares; False gives the swarm alone, as in
        the paper.

    Returns
    -------
    HumanFit
    """
    df = validate_human_data(data)
    w = WristParams() if wrist is None else wrist
    c = CostParams() if cost is None else cost
    conds = tuple(df["condition"])
    coc_mean = df["cocontraction_mean_Nm"].to_numpy(dtype=float)
    err_mean = df["error_mean_deg"].to_numpy(dtype=float)
    s_coc = _scale(coc_mean, df["cocontraction_sd_Nm"].to_numpy(dtype=float))
    s_err = _scale(err_mean, df["error_sd_deg"].to_numpy(dtype=float))
    kappa = w.stiffness_gain_per_rad

    def residuals(h: FloatArray) -> FloatArray:
        """Scaled residuals, shape (P, 2 C), for hyper-parameter sets h of shape (P, 3)."""
        lam, err = predict_conditions(h[:, 0], h[:, 1], h[:, 2], conds, wrist=w, cost=c)
        coc = cocontraction_from_lambda(lam, gain_per_rad=kappa)
        return np.concatenate([(coc - coc_mean) / s_coc, (err - err_mean) / s_err], axis=1)

    found = fit_hyper(
        residuals,
        bounds=bounds,
        seed=seed,
        n_particles=n_particles,
        n_iter=n_iter,
        polish=polish,
    )
    pred = predict_human_human(found.hyper, wrist=w, cost=c, conditions=conds)
    return HumanFit(
        hyper=found.hyper,
        objective=found.objective,
        prediction=pred,
        data=df,
        scales={"cocontraction_Nm": s_coc, "error_deg": s_err},
        swarm=found.swarm,
        seed=int(seed),
        polished=found.polished,
        bounds=found.bounds,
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
        """The content of ``summary.json``."""
        out: dict[str, Any] = {
            "data": self.data_label,
            "synthetic_data": self.synthetic,
            "conditions": list(CONDITIONS),
            "cocontraction_unit": (
                "Nm: c = lambda (180/pi) / kappa with kappa = "
                f"{WristParams().stiffness_gain_per_rad:g} Nm/rad of stiffness "
                "per Nm of cocontraction"
            ),
            "hyper": {
                "sharp_bias_deg": self.hyper.sharp_bias_deg,
                "noisy_bias_deg": self.hyper.noisy_bias_deg,
                "effort_weight": self.hyper.effort_weight,
            },
            "prediction": _table_dict(self.prediction),
            "pattern": noise_pattern(self.prediction, "cocontraction_Nm"),
            "error_pattern": noise_pattern(self.prediction, "error_deg"),
            "fit": self.fit.to_dict(),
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
    dyad: bool = True,
    pairs: int | None = None,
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
    dyad : bool
        Also run the time-domain experiment, two sensing humans per pair on the simulated
        Hi5 (:func:`soie.experiments.human_human_dyad.simulate_human_human`, seeded by
        ``seed``); its table is the summary's ``dyad``.
    pairs : int, optional
        Its simulated pairs: 22 by default (Börner et al.); ``quick`` runs 4 pairs of
        6 trials per block (:func:`dyad_settings`).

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
    fit = fit_human(df, seed=seed, n_particles=n_particles, n_iter=n_iter, wrist=wrist, cost=cost)
    sim = None
    if dyad:
        sim = simulate_human_human(seed=seed, settings=dyad_settings(quick, pairs))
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


def dyad_settings(quick: bool = False, pairs: int | None = None) -> DyadSettings:
    """The time-domain experiment's set-up: 22 pairs, or the quick 4 pairs x 6 trials.

    Parameters
    ----------
    quick : bool
        4 pairs, 6 trials per block of which the last 3 are measured (same code path).
    pairs : int, optional
        Overrides the number of pairs.

    Returns
    -------
    DyadSettings
    """
    s = DyadSettings(pairs=4, trials_per_block=6, last_trials=3) if quick else DyadSettings()
    return s if pairs is None else replace(s, pairs=pairs)


def dyad_summary(dyad: HumanHumanDyad, prediction: pd.DataFrame) -> dict[str, Any]:
    """The time-domain experiment's entries of ``summary.json``, beside the closed form.

    Parameters
    ----------
    dyad : HumanHumanDyad
        The simulated pairs.
    prediction : pandas.DataFrame
        The closed-form prediction (:func:`predict_human_human`).

    Returns
    -------
    dict
        ``dyad`` (per condition ``error_deg`` and ``cocontraction_Nm``, each ``mean`` and
        ``se`` over pairs, and ``pairs``), ``dyad_pattern`` and ``dyad_error_pattern`` (the
        Fig. 3 effects of :func:`~soie.experiments.human_data.noise_pattern` on the means,
        with the per-pair standard errors and t-test p values of
        :func:`~soie.experiments.human_human_dyad.pair_effects`), ``dyad_vs_closed_form``
        (per condition both values and their ratio) and ``dyad_settings``.
    """
    table = dyad.table.rename(
        columns={"error_mean_deg": "error_deg", "cocontraction_mean_Nm": "cocontraction_Nm"}
    )
    effects = pair_effects(dyad.trials, dyad.settings.last_trials)
    coc_pat = {**noise_pattern(table, "cocontraction_Nm"), **effects["cocontraction_Nm"]}
    err_pat = {**noise_pattern(table, "error_deg"), **effects["error_deg"]}
    closed = prediction.set_index("condition")
    comparison: dict[str, Any] = {}
    for row in table.to_dict(orient="records"):
        c = str(row["condition"])
        if c not in closed.index:
            continue
        comparison[c] = {
            "error_deg": {
                "dyad": float(row["error_deg"]),
                "closed_form": float(closed.loc[c, "error_deg"]),
                "ratio": float(row["error_deg"]) / float(closed.loc[c, "error_deg"]),
            },
            "cocontraction_Nm": {
                "dyad": float(row["cocontraction_Nm"]),
                "closed_form": float(closed.loc[c, "cocontraction_Nm"]),
                "ratio": float(row["cocontraction_Nm"]) / float(closed.loc[c, "cocontraction_Nm"]),
            },
        }
    s = dyad.settings
    return {
        "dyad": dyad.to_dict(),
        "dyad_pattern": coc_pat,
        "dyad_error_pattern": err_pat,
        "dyad_vs_closed_form": comparison,
        "dyad_settings": {
            "pairs": s.pairs,
            "trials_per_block": s.trials_per_block,
            "last_trials": s.last_trials,
            "seed": dyad.seed,
        },
    }
