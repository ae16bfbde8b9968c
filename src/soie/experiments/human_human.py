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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from soie._errors import InputError
from soie._io import atomic_write_json, write_figure, write_frame
from soie.fit import SwarmResult, particle_swarm
from soie.model import DEG_PER_RAD
from soie.params import CostParams
from soie.sim.human import (
    HumanHyper,
    HumanPopulation,
    WristParams,
    cocontraction_from_lambda,
    predicted_error_deg,
    soie_lambda,
)

__all__ = [
    "CONDITIONS",
    "DATA_COLUMNS",
    "FitBounds",
    "HumanFit",
    "HumanHumanResult",
    "condition_biases",
    "fit_human",
    "is_synthetic",
    "make_synthetic_dataset",
    "noise_pattern",
    "predict_human_human",
    "read_human_data",
    "run_human_human",
    "validate_human_data",
]

FloatArray = NDArray[np.float64]

#: The human-human conditions, self-partner: S sharp, N noisy visual feedback.
CONDITIONS: tuple[str, ...] = ("SN", "SS", "NS", "NN")

#: Required columns of a human-human data CSV (units in the names).
DATA_COLUMNS: tuple[str, ...] = (
    "condition",
    "cocontraction_mean_Nm",
    "cocontraction_sd_Nm",
    "error_mean_deg",
    "error_sd_deg",
)

#: The label of the shipped data set; it is in every row's ``source``.
SYNTHETIC_SOURCE = (
    "SYNTHETIC: made by the soie SOIE model (sharp bias 2.56 deg, noisy bias 3.67 deg, "
    "effort weight 4.02); not experimental data"
)


def condition_biases(
    condition: str, sharp_bias_deg: float, noisy_bias_deg: float
) -> tuple[float, float]:
    """(own, partner) bias of a human-human condition, deg.

    Parameters
    ----------
    condition : str
        ``"SN"``, ``"SS"``, ``"NS"`` or ``"NN"`` (self-partner).
    sharp_bias_deg, noisy_bias_deg : float
        The two sensing biases, deg.
    """
    c = str(condition).strip().upper()
    if c not in CONDITIONS:
        raise InputError(f"unknown condition {condition!r}: use one of {', '.join(CONDITIONS)}")
    pick = {"S": sharp_bias_deg, "N": noisy_bias_deg}
    return pick[c[0]], pick[c[1]]


def _masks(conditions: tuple[str, ...]) -> tuple[FloatArray, FloatArray]:
    own_noisy = np.array([c[0] == "N" for c in conditions], dtype=float)
    partner_noisy = np.array([c[1] == "N" for c in conditions], dtype=float)
    return own_noisy, partner_noisy


def _predict_batch(
    sharp: FloatArray,
    noisy: FloatArray,
    effort_weight: FloatArray,
    conditions: tuple[str, ...],
    wrist: WristParams,
    cost: CostParams,
) -> tuple[FloatArray, FloatArray]:
    """lambda* and error for P hyper-parameter sets x C conditions; both (P, C)."""
    own_n, par_n = _masks(conditions)
    s = np.asarray(sharp, dtype=float)[:, None]
    n = np.asarray(noisy, dtype=float)[:, None]
    own = s + (n - s) * own_n
    partner = s + (n - s) * par_n
    r = np.broadcast_to(np.asarray(effort_weight, dtype=float)[:, None], own.shape)
    lam = soie_lambda(own, partner, r, wrist=wrist, cost=cost)
    err = predicted_error_deg(own, partner, lam, wrist=wrist, cost=cost)
    return lam, err


def predict_human_human(
    hyper: HumanHyper | None = None,
    *,
    wrist: WristParams | None = None,
    cost: CostParams | None = None,
    conditions: tuple[str, ...] = CONDITIONS,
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
        A subset of :data:`CONDITIONS`.

    Returns
    -------
    pandas.DataFrame
        One row per condition: ``condition``, ``own_bias_deg``, ``partner_bias_deg``,
        ``lambda``, ``stiffness_Nm_per_rad``, ``cocontraction_Nm``, ``error_deg``.
    """
    h = HumanHyper() if hyper is None else hyper
    w = WristParams() if wrist is None else wrist
    c = CostParams() if cost is None else cost
    conds = _check_conditions(conditions)
    lam, err = _predict_batch(
        np.array([h.sharp_bias_deg]),
        np.array([h.noisy_bias_deg]),
        np.array([h.effort_weight]),
        conds,
        w,
        c,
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


def _check_conditions(conditions: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    out = []
    for c in conditions:
        k = str(c).strip().upper()
        if k not in CONDITIONS:
            raise InputError(f"unknown condition {c!r}: use one of {', '.join(CONDITIONS)}")
        out.append(k)
    if len(set(out)) != len(out):
        raise InputError("each condition may appear only once")
    return tuple(out)


def noise_pattern(table: pd.DataFrame, column: str = "cocontraction_Nm") -> dict[str, Any]:
    """The Fig. 3 pattern of a per-condition table (all four conditions needed).

    Parameters
    ----------
    table : pandas.DataFrame
        With ``condition`` and ``column``.
    column : str
        The measure.

    Returns
    -------
    dict
        ``own_noise_effect`` = mean over own-sharp conditions minus mean over own-noisy
        ones (positive: ``column`` falls with own noise), ``partner_noise_effect`` = mean
        over partner-noisy minus partner-sharp (positive: rises with the partner's noise),
        ``falls_with_own_noise``, ``rises_with_partner_noise``, ``own_effect_larger``
        (|own| > |partner|), and ``ordering`` (conditions from highest to lowest).
    """
    v = dict(zip(table["condition"], table[column], strict=True))
    if set(v) != set(CONDITIONS):
        raise InputError(f"the pattern needs all four conditions {CONDITIONS}")
    own = 0.5 * (v["SN"] + v["SS"]) - 0.5 * (v["NS"] + v["NN"])
    partner = 0.5 * (v["SN"] + v["NN"]) - 0.5 * (v["SS"] + v["NS"])
    return {
        "column": column,
        "own_noise_effect": float(own),
        "partner_noise_effect": float(partner),
        "falls_with_own_noise": bool(own > 0),
        "rises_with_partner_noise": bool(partner > 0),
        "own_effect_larger": bool(abs(own) > abs(partner)),
        "ordering": " > ".join(sorted(v, key=lambda k: -v[k])),
    }


# ------------------------------------------------------------------------------ data


def validate_human_data(data: pd.DataFrame, *, where: str = "the data") -> pd.DataFrame:
    """Check a human-human data table and return it cleaned (conditions upper-case).

    Required columns: :data:`DATA_COLUMNS`; optional ``n`` and ``source``; others are kept
    and ignored. Every condition must be one of SN, SS, NS, NN, at most once; at least two
    conditions; every number finite, means and sds >= 0.

    Parameters
    ----------
    data : pandas.DataFrame
        The table.
    where : str
        How to name it in error messages (a file name).

    Raises
    ------
    InputError
        Naming the file (``where``), the column or the condition to fix.
    """
    if not isinstance(data, pd.DataFrame):
        raise InputError(f"{where} must be a table (pandas DataFrame)")
    cols = {str(c).strip(): c for c in data.columns}
    missing = [c for c in DATA_COLUMNS if c not in cols]
    if missing:
        raise InputError(
            f"{where} lacks column(s) {', '.join(missing)}: it needs "
            f"{', '.join(DATA_COLUMNS)} (see docs/human_data.md)"
        )
    df = data.rename(columns={v: k for k, v in cols.items()}).copy()
    if len(df) == 0:
        raise InputError(f"{where} has no rows: give one row per condition (SN, SS, NS, NN)")
    conds = df["condition"].astype(str).str.strip().str.upper()
    unknown = sorted(set(conds) - set(CONDITIONS))
    if unknown:
        raise InputError(
            f"{where} has unknown condition(s) {', '.join(map(repr, unknown))}: use SN, SS, NS, NN "
            "(self-partner, S sharp, N noisy)"
        )
    dup = sorted(conds[conds.duplicated()].unique())
    if dup:
        raise InputError(
            f"{where} has condition(s) {', '.join(dup)} more than once: give one row each"
        )
    if conds.nunique() < 2:
        raise InputError(
            f"{where} has one condition; the fit of three hyper-parameters needs at least two"
        )
    df["condition"] = conds
    for c in DATA_COLUMNS[1:]:
        v = pd.to_numeric(df[c], errors="coerce")
        bad = v.isna() | ~np.isfinite(v.to_numpy(dtype=float, na_value=np.nan))
        if bad.any():
            row = df.loc[bad, "condition"].iloc[0]
            raise InputError(f"{where}: column {c} of condition {row} is not a finite number")
        if (v < 0).any():
            row = df.loc[v < 0, "condition"].iloc[0]
            raise InputError(
                f"{where}: column {c} of condition {row} is negative; give a value >= 0"
            )
        df[c] = v.astype(float)
    order = {k: i for i, k in enumerate(CONDITIONS)}
    return df.sort_values("condition", key=lambda s: s.map(order)).reset_index(drop=True)


def read_human_data(path: str | Path) -> pd.DataFrame:
    """Read and validate a human-human data CSV (:func:`validate_human_data`).

    Parameters
    ----------
    path : str or Path
        The CSV file.

    Raises
    ------
    InputError
        When the file is missing, not a readable CSV, or fails validation.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"data file {str(p)!r} does not exist: give the path of a CSV")
    try:
        df = pd.read_csv(p)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{p} is not a readable CSV ({first}): see docs/human_data.md") from None
    return validate_human_data(df, where=str(p))


def is_synthetic(data: pd.DataFrame) -> bool:
    """True when a ``source`` column says the data are synthetic.

    Parameters
    ----------
    data : pandas.DataFrame
        A data table.
    """
    if "source" not in data.columns:
        return False
    return bool(data["source"].astype(str).str.contains("synthetic", case=False).any())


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
    of :class:`soie.sim.human.HumanPopulation`), its own bias is ``b_i`` times the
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
        Columns :data:`DATA_COLUMNS`, ``n`` and ``source`` (which says SYNTHETIC).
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


@dataclass(frozen=True)
class FitBounds:
    """Search box of the hyper-parameter fit.

    Attributes
    ----------
    sharp_bias_deg, noisy_bias_deg : (float, float)
        Sensing biases, deg.
    effort_weight : (float, float)
        R; searched on a log10 scale.
    """

    sharp_bias_deg: tuple[float, float] = (0.05, 10.0)
    noisy_bias_deg: tuple[float, float] = (0.05, 10.0)
    effort_weight: tuple[float, float] = (0.1, 100.0)

    def __post_init__(self) -> None:
        for name in ("sharp_bias_deg", "noisy_bias_deg", "effort_weight"):
            lo, hi = (float(v) for v in getattr(self, name))
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
                raise InputError(
                    f"bounds of {name} must be 0 < low < high, got {getattr(self, name)!r}"
                )

    def box(self) -> tuple[FloatArray, FloatArray]:
        """Corners of the search box in the search coordinates of :func:`fit_human`.

        ``(log10(d_s / sqrt(R)), log10(d_n / sqrt(R)), log10 R)`` over every bias and R
        of the bounds.
        """
        r_lo, r_hi = self.effort_weight
        lo = [
            math.log10(self.sharp_bias_deg[0] / math.sqrt(r_hi)),
            math.log10(self.noisy_bias_deg[0] / math.sqrt(r_hi)),
            math.log10(r_lo),
        ]
        hi = [
            math.log10(self.sharp_bias_deg[1] / math.sqrt(r_lo)),
            math.log10(self.noisy_bias_deg[1] / math.sqrt(r_lo)),
            math.log10(r_hi),
        ]
        return np.array(lo), np.array(hi)

    def to_hyper(self, x: FloatArray) -> FloatArray:
        """Search coordinates to (sharp bias, noisy bias, R), clipped to the bounds.

        Parameters
        ----------
        x : ndarray, shape (..., 3)
            Search coordinates.
        """
        r = np.clip(10.0 ** x[..., 2], *self.effort_weight)
        s = np.clip(10.0 ** x[..., 0] * np.sqrt(r), *self.sharp_bias_deg)
        n = np.clip(10.0 ** x[..., 1] * np.sqrt(r), *self.noisy_bias_deg)
        return np.stack([s, n, r], axis=-1)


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
    sd is 0). Every particle's conditions are one batched SOIE optimisation.

    Search coordinates: ``(log10(d_s / sqrt(R)), log10(d_n / sqrt(R)), log10 R)``, mapped
    back and clipped to ``bounds``. lambda* depends on the biases essentially through
    ``d / sqrt(R)`` (exactly so but for the fixed 0.05 deg stds: the scaling identity of
    :func:`soie.sim.human.soie_lambda`), while the error scales with ``d`` itself; these
    coordinates put the two well-determined ratios on two axes and the weakly determined
    overall scale on the third, which a swarm searches far better than the raw
    parameters (where the valley is curved and the swarm stalls).

    With ``polish`` (default) the swarm's best point is refined by bounded least squares
    (:func:`scipy.optimize.least_squares`) and kept if it is better: along the weak
    direction a swarm of a few dozen particles stops a few per cent short; the polish
    reaches the minimum to the precision of lambda*. ``polish=False`` gives the swarm
    alone, as in the paper.

    Parameters
    ----------
    data : pandas.DataFrame
        Columns :data:`DATA_COLUMNS` (see :func:`validate_human_data`).
    seed : int
        Seed of the swarm.
    n_particles, n_iter : int
        Swarm size and iterations (:func:`soie.fit.pso.particle_swarm`).
    bounds : FitBounds, optional
    wrist, cost : optional
        The model (defaults as :func:`predict_human_human`).
    polish : bool
        Refine the swarm's best point by least squares.

    Returns
    -------
    HumanFit
    """
    df = validate_human_data(data)
    w = WristParams() if wrist is None else wrist
    c = CostParams() if cost is None else cost
    b = FitBounds() if bounds is None else bounds
    conds = tuple(df["condition"])
    coc_mean = df["cocontraction_mean_Nm"].to_numpy(dtype=float)
    err_mean = df["error_mean_deg"].to_numpy(dtype=float)
    s_coc = _scale(coc_mean, df["cocontraction_sd_Nm"].to_numpy(dtype=float))
    s_err = _scale(err_mean, df["error_sd_deg"].to_numpy(dtype=float))
    kappa = w.stiffness_gain_per_rad

    def residuals(x: FloatArray) -> FloatArray:
        """Scaled residuals, shape (P, 2 C), for positions x of shape (P, 3)."""
        h = b.to_hyper(x)
        lam, err = _predict_batch(h[:, 0], h[:, 1], h[:, 2], conds, w, c)
        coc = cocontraction_from_lambda(lam, gain_per_rad=kappa)
        return np.concatenate([(coc - coc_mean) / s_coc, (err - err_mean) / s_err], axis=1)

    def objective(x: FloatArray) -> FloatArray:
        return np.asarray(np.mean(residuals(x) ** 2, axis=1))

    lo, hi = b.box()
    res = particle_swarm(
        objective,
        lo,
        hi,
        n_particles=n_particles,
        n_iter=n_iter,
        seed=seed,
        vectorized=True,
        patience=20,
    )
    x_best = np.asarray(res.x, dtype=float)
    f_best = float(res.fun)
    polished = False
    if polish:
        # Bounded least squares from the swarm's best point (trust-region reflective).
        from scipy.optimize import least_squares

        ls = least_squares(
            lambda x: residuals(x[None, :])[0] / math.sqrt(2 * len(conds)),
            np.clip(x_best, lo, hi),
            bounds=(lo, hi),
            diff_step=1e-5,
        )
        f_ls = float(objective(ls.x[None, :])[0])
        if f_ls <= f_best:
            x_best, f_best, polished = np.asarray(ls.x, dtype=float), f_ls, True
    h_best = b.to_hyper(x_best)
    hyper = HumanHyper(
        sharp_bias_deg=float(h_best[0]),
        noisy_bias_deg=float(h_best[1]),
        effort_weight=float(h_best[2]),
    )
    pred = predict_human_human(hyper, wrist=w, cost=c, conditions=conds)
    return HumanFit(
        hyper=hyper,
        objective=f_best,
        prediction=pred,
        data=df,
        scales={"cocontraction_Nm": s_coc, "error_deg": s_err},
        swarm=res,
        seed=int(seed),
        polished=polished,
        bounds=b,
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
    """

    prediction: pd.DataFrame
    hyper: HumanHyper
    fit: HumanFit
    data_label: str
    synthetic: bool
    truth: HumanHyper | None = None
    extra: dict[str, Any] = field(default_factory=dict)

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
        out.update(self.extra)
        return out

    def figure(self) -> Any:
        """Fig. 3: tracking error (A) and cocontraction (B) per condition, model vs data."""
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        data = self.fit.data.set_index("condition")
        fitted = self.fit.prediction.set_index("condition")
        pred = self.prediction.set_index("condition")
        conds = [c for c in CONDITIONS if c in data.index]
        x = np.arange(len(conds))
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
        label = "SYNTHETIC data (made by the model)" if self.synthetic else "data"
        for ax, (mean, sd, model, unit, title) in zip(
            axes,
            (
                ("error_mean_deg", "error_sd_deg", "error_deg", "deg", "A  tracking error"),
                (
                    "cocontraction_mean_Nm",
                    "cocontraction_sd_Nm",
                    "cocontraction_Nm",
                    "Nm",
                    "B  cocontraction",
                ),
            ),
            strict=True,
        ):
            ax.errorbar(
                x,
                data.loc[conds, mean],
                yerr=data.loc[conds, sd],
                fmt="none",
                ecolor="0.4",
                elinewidth=6,
                alpha=0.5,
                label=f"{label}: mean ± sd",
            )
            ax.plot(x, fitted.loc[conds, model], "x", color="C3", ms=9, mew=2, label="SOIE, fitted")
            ax.plot(
                x,
                pred.loc[conds, model],
                "o",
                mfc="none",
                color="C0",
                ms=7,
                label="SOIE, Table I hyper-parameters",
            )
            ax.set_xticks(x, conds)
            ax.set_xlabel("condition (self-partner)")
            ax.set_ylabel(f"{model.split('_')[0]} ({unit})")
            ax.set_title(title, loc="left")
        axes[1].legend(fontsize=7, loc="best")
        suffix = " — fitted to SYNTHETIC data" if self.synthetic else ""
        fig.suptitle(f"Human-human interaction (Fig. 3){suffix}", fontsize=10)
        fig.tight_layout()
        return fig

    def save(self, out_dir: str | Path) -> dict[str, Path]:
        """Write ``prediction.csv``, ``fit_prediction.csv``, the figure, ``summary.json``.

        Parameters
        ----------
        out_dir : str or Path
            Output folder (made if missing).
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        stem = "fig3_synthetic.png" if self.synthetic else "fig3.png"
        paths = {
            "prediction": write_frame(self.prediction, out / "prediction.csv"),
            "fit_prediction": write_frame(self.fit.prediction, out / "fit_prediction.csv"),
            "figure": write_figure(self.figure(), out / stem),
            "summary": atomic_write_json(out / "summary.json", self.summary),
        }
        return paths


def run_human_human(
    *,
    seed: int = 0,
    data: pd.DataFrame | str | Path | None = None,
    hyper: HumanHyper | None = None,
    quick: bool = False,
    wrist: WristParams | None = None,
    cost: CostParams | None = None,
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
    n_particles, n_iter = (12, 25) if quick else (24, 60)
    fit = fit_human(df, seed=seed, n_particles=n_particles, n_iter=n_iter, wrist=wrist, cost=cost)
    pred = predict_human_human(h, wrist=wrist, cost=cost)
    return HumanHumanResult(
        prediction=pred,
        hyper=h,
        fit=fit,
        data_label=label,
        synthetic=is_synthetic(df),
        truth=truth,
    )
