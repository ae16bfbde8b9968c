"""The impedance map: lambda* over a grid of own x partner biases (Fig. 2A).

It is the data a gain schedule looks up at run time (:mod:`soie.control`), saved as CSV
and Parquet with a JSON side file of the parameters that made it.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from soie import cost_kernel
from soie._errors import InputError
from soie._io import atomic_write_json, pyplot, write_figure, write_frame
from soie.equilibrium import fixed_points
from soie.methods import CostMethod, Exact
from soie.model import DEG_PER_RAD, LinearAgent, NoiseModel
from soie.parallel import check_executor, parallel_map
from soie.params import CostParams, SOIEParams
from soie.ranges import parse_range as parse_range  # the command line's ranges
from soie.readings import check_reading, dyad_of, one_agent_noise
from soie.sampled import SampledModel
from soie.sampled_equilibrium import sampled_equilibria
from soie.search import optimize_conditions

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["ImpedanceMap", "impedance_map"]

#: Conditions per task of a map (see :func:`impedance_map`).
_CHUNK = 8

_COLUMNS = [
    "own_bias_deg",
    "partner_bias_deg",
    "lambda",
    "stiffness_Nm_per_rad",
    "damping_Nms_per_rad",
    "cost",
    "cost_se",
    "at_bound",
]


@dataclass(frozen=True, eq=False)
class ImpedanceMap:
    """lambda* on a rectangular grid of noise conditions.

    Attributes
    ----------
    own_bias_deg : ndarray, shape (A,)
        Own sensing biases delta_nu, deg, increasing.
    partner_bias_deg : ndarray, shape (P,)
        Partner (haptic) biases delta_mu, deg, increasing.
    lambda_ : ndarray, shape (A, P)
        lambda*[i, j] for own bias i and partner bias j, dimensionless.
    cost, cost_se : ndarray, shape (A, P)
        Jbar at lambda* and its standard error (0 for the exact method), dimensionless.
    at_bound : ndarray of bool, shape (A, P)
        True where lambda* lies on a bound of the lambda search.
    rho_s : float
        Viscosity/stiffness ratio used (damping = rho stiffness), s.
    method : str
        The cost method that made the map.
    params : SOIEParams or None
        The parameters (the biases of ``params.noise`` are overridden by the grid).
    reading : str
        The reading of the model that made the map (:mod:`soie.readings`); "paper" by
        default. For "dyad", entry (own b1, partner b2) is the own robot's lambda at the
        two-agent fixed point of the pair (b1, b2); for "sampled" likewise under the
        sampled model (:mod:`soie.sampled`).
    period_s : float or None
        "sampled": the model's control period, s; else None.
    other_equilibria : int or None
        "sampled": how many conditions have another fixed point from a corner start
        (:func:`soie.sampled_equilibrium.sampled_equilibria`); else None.
    """

    own_bias_deg: NDArray[np.float64]
    partner_bias_deg: NDArray[np.float64]
    lambda_: NDArray[np.float64]
    cost: NDArray[np.float64]
    cost_se: NDArray[np.float64]
    at_bound: NDArray[np.bool_]
    rho_s: float = 0.01
    method: str = "exact"
    params: SOIEParams | None = None
    reading: str = "paper"
    period_s: float | None = None
    other_equilibria: int | None = None

    def __post_init__(self) -> None:
        check_reading(self.reading)
        a, p = self.own_bias_deg, self.partner_bias_deg
        if a.ndim != 1 or p.ndim != 1 or self.lambda_.shape != (a.size, p.size):
            raise InputError(
                f"impedance map shapes disagree: {a.shape} own x {p.shape} partner biases "
                f"but lambda is {self.lambda_.shape}"
            )
        if np.any(np.diff(a) <= 0) or np.any(np.diff(p) <= 0):
            raise InputError("impedance map biases must be strictly increasing")

    @property
    def stiffness_Nm_per_rad(self) -> NDArray[np.float64]:
        """Control stiffness lambda* 180/pi, Nm/rad; shape (A, P)."""
        return self.lambda_ * DEG_PER_RAD

    @property
    def damping_Nms_per_rad(self) -> NDArray[np.float64]:
        """Control viscosity rho lambda* 180/pi, Nm s/rad; shape (A, P)."""
        return self.rho_s * self.stiffness_Nm_per_rad

    @property
    def lambda_min(self) -> float:
        """Smallest lambda* of the map: the robot-robot "constant low" of this reading."""
        return float(np.min(self.lambda_))

    @property
    def lambda_max(self) -> float:
        """Largest lambda* of the map: the robot-robot "constant high" (HIC) of this reading."""
        return float(np.max(self.lambda_))

    def lookup(self, own_bias_deg: ArrayLike, partner_bias_deg: ArrayLike) -> NDArray[np.float64]:
        """lambda for a noise condition by bilinear interpolation, clipped to the grid.

        A grid with one point along an axis is constant along it.

        Parameters
        ----------
        own_bias_deg, partner_bias_deg : array_like
            Broadcastable arrays of biases, deg.

        Returns
        -------
        ndarray
            lambda, of the broadcast shape.
        """
        x = np.asarray(own_bias_deg, dtype=float)
        y = np.asarray(partner_bias_deg, dtype=float)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise InputError("noise biases for the gain lookup must be finite")
        x, y = np.broadcast_arrays(x, y)

        def locate(grid: NDArray[np.float64], v: NDArray[np.float64]) -> tuple[Any, Any]:
            if grid.size == 1:
                return np.zeros(v.shape, dtype=int), np.zeros(v.shape)
            vc = np.clip(v, grid[0], grid[-1])
            i = np.clip(np.searchsorted(grid, vc, side="right") - 1, 0, grid.size - 2)
            w = (vc - grid[i]) / (grid[i + 1] - grid[i])
            return i, w

        i, wx = locate(self.own_bias_deg, x)
        j, wy = locate(self.partner_bias_deg, y)
        L = self.lambda_
        i1 = np.minimum(i + 1, L.shape[0] - 1)
        j1 = np.minimum(j + 1, L.shape[1] - 1)
        return np.asarray(
            (1 - wx) * (1 - wy) * L[i, j]
            + wx * (1 - wy) * L[i1, j]
            + (1 - wx) * wy * L[i, j1]
            + wx * wy * L[i1, j1]
        )

    def to_frame(self) -> pd.DataFrame:
        """One row per condition: the columns of ``impedance_map.csv``."""
        import pandas as pd  # here: a process that only looks lambda up needs no pandas

        A, P = np.meshgrid(self.own_bias_deg, self.partner_bias_deg, indexing="ij")
        return pd.DataFrame(
            {
                "own_bias_deg": A.ravel(),
                "partner_bias_deg": P.ravel(),
                "lambda": self.lambda_.ravel(),
                "stiffness_Nm_per_rad": self.stiffness_Nm_per_rad.ravel(),
                "damping_Nms_per_rad": self.damping_Nms_per_rad.ravel(),
                "cost": self.cost.ravel(),
                "cost_se": self.cost_se.ravel(),
                "at_bound": self.at_bound.ravel(),
            }
        )

    def effect_sizes(self) -> dict[str, float]:
        """How much stiffness changes across the map with each noise (Nm/rad).

        ``own_effect`` is the mean over partner biases of stiffness(own max) -
        stiffness(own min); ``partner_effect`` likewise along the partner axis.
        """
        k = self.stiffness_Nm_per_rad
        return {
            "own_effect_Nm_per_rad": float(np.mean(k[-1, :] - k[0, :])),
            "partner_effect_Nm_per_rad": float(np.mean(k[:, -1] - k[:, 0])),
        }

    def _sampled_keys(self) -> dict[str, Any]:
        if self.period_s is None:
            return {}
        return {"period_s": self.period_s, "other_equilibria": self.other_equilibria}

    def to_dict(self) -> dict[str, Any]:
        """JSON form: grid axes, the table rows and the effect sizes."""
        return {
            **self._sampled_keys(),
            "method": self.method,
            "reading": self.reading,
            "rho_s": self.rho_s,
            "own_bias_deg": self.own_bias_deg.tolist(),
            "partner_bias_deg": self.partner_bias_deg.tolist(),
            "rows": self.to_frame().to_dict(orient="records"),
            **self.effect_sizes(),
        }

    def save(self, out_dir: str | Path) -> dict[str, Path]:
        """Write ``impedance_map.csv``, ``.parquet``, ``.json`` (parameters) and ``.png``.

        Parameters
        ----------
        out_dir : str or Path
            The folder to write into.

        Returns
        -------
        dict of str to Path
            The files written, by kind: ``"csv"``, ``"parquet"``, ``"json"``, ``"png"``.
        """
        out = Path(out_dir)
        df = self.to_frame()
        meta = {
            **self._sampled_keys(),
            "method": self.method,
            "reading": self.reading,
            "rho_s": self.rho_s,
            "own_bias_deg": self.own_bias_deg.tolist(),
            "partner_bias_deg": self.partner_bias_deg.tolist(),
            "params": None if self.params is None else asdict(self.params),
            **self.effect_sizes(),
        }
        paths = {
            "csv": write_frame(df, out / "impedance_map.csv"),
            "parquet": write_frame(df, out / "impedance_map.parquet"),
            "json": atomic_write_json(out / "impedance_map.json", meta),
        }
        paths["png"] = write_figure(self.plot(), out / "impedance_map.png")
        return paths

    @classmethod
    def load(cls, path: str | Path) -> ImpedanceMap:
        """Read a map saved by :meth:`save` (a folder, or its CSV or Parquet file).

        Parameters
        ----------
        path : str or Path
            A folder holding ``impedance_map.parquet`` (preferred) or
            ``impedance_map.csv``, or one of those files.

        Returns
        -------
        ImpedanceMap
            The map, with ``rho_s``, ``method`` and ``reading`` from the JSON side file when
            present
            and ``params`` None. A missing, unreadable or incomplete file raises
            :class:`~soie.InputError`.
        """
        p = Path(path)
        if p.is_dir():
            p = (
                p / "impedance_map.parquet"
                if (p / "impedance_map.parquet").exists()
                else p / "impedance_map.csv"
            )
        if not p.exists():
            raise InputError(f"no impedance map at {path}: run `soie map --out DIR` first")
        import pandas as pd

        try:
            df = pd.read_parquet(p) if p.suffix == ".parquet" else pd.read_csv(p)
        except Exception as exc:  # a corrupt file of any kind
            raise InputError(
                f"cannot read impedance map {p}: {exc.__class__.__name__}; regenerate it"
            ) from None
        missing = [c for c in ("own_bias_deg", "partner_bias_deg", "lambda") if c not in df.columns]
        if missing:
            raise InputError(f"impedance map {p} lacks column(s) {', '.join(missing)}")
        a = np.unique(df["own_bias_deg"].to_numpy(float))
        b = np.unique(df["partner_bias_deg"].to_numpy(float))
        if len(df) != a.size * b.size:
            raise InputError(f"impedance map {p} is not a full grid of own x partner biases")
        df = df.sort_values(["own_bias_deg", "partner_bias_deg"])
        shape = (a.size, b.size)

        def col(name: str, default: float) -> NDArray[np.float64]:
            if name in df.columns:
                return df[name].to_numpy(float).reshape(shape)
            return np.full(shape, default)

        lam = col("lambda", math.nan)
        if not np.all(np.isfinite(lam)):
            raise InputError(f"impedance map {p} has missing lambda values")
        rho = 0.01
        method = "exact"
        reading = "paper"
        period: float | None = None
        meta = p.with_suffix(".json")
        if meta.exists():
            try:
                m = json.loads(meta.read_text())
                rho = float(m.get("rho_s", rho))
                method = str(m.get("method", method))
                reading = str(m.get("reading", reading))
                period = None if m.get("period_s") is None else float(m["period_s"])
            except (ValueError, OSError, TypeError):
                pass
        return cls(
            own_bias_deg=a,
            partner_bias_deg=b,
            lambda_=lam,
            cost=col("cost", math.nan),
            cost_se=col("cost_se", 0.0),
            at_bound=col("at_bound", 0.0).astype(bool),
            rho_s=rho,
            method=method,
            reading=check_reading(reading),
            period_s=period,
        )

    def plot(self, ax: Any = None) -> Any:
        """Heatmap of stiffness over own x partner bias (Fig. 2A); returns the figure.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw into; a new figure is made when None.

        Returns
        -------
        matplotlib.figure.Figure
            The figure holding the heatmap (stiffness in Nm/rad, biases in deg).
        """
        plt = pyplot()
        if ax is None:
            fig, ax = plt.subplots(figsize=(5.2, 4.2))
        else:
            fig = ax.figure
        k = self.stiffness_Nm_per_rad

        def edges(c: NDArray[np.float64]) -> NDArray[np.float64]:
            if c.size == 1:
                return np.array([c[0] - 0.5, c[0] + 0.5])
            mid = 0.5 * (c[1:] + c[:-1])
            return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])

        mesh = ax.pcolormesh(
            edges(self.partner_bias_deg), edges(self.own_bias_deg), k, cmap="viridis"
        )
        fig.colorbar(mesh, ax=ax, label="stiffness (Nm/rad)")
        ax.set_xlabel("partner noise bias δμ (deg)")
        ax.set_ylabel("own noise bias δν (deg)")
        ax.set_title(f"SOIE optimal stiffness ({self.reading} reading, {self.method})")
        return fig


def impedance_map(
    own_bias_deg: ArrayLike,
    partner_bias_deg: ArrayLike,
    params: SOIEParams | None = None,
    *,
    reading: str = "paper",
    method: CostMethod | None = None,
    grid_points: int = 101,
    workers: int = 1,
    scheduler: str | None = None,
    period_s: float = 0.001,
    sampled: SampledModel | None = None,
) -> ImpedanceMap:
    """lambda* for every own x partner bias of a grid, in one batched optimisation.

    Parameters
    ----------
    own_bias_deg : array_like, shape (A,)
        Own sensing biases, deg (paper: 0, 1, ..., 7).
    partner_bias_deg : array_like, shape (P,)
        Partner biases, deg.
    params : SOIEParams, optional
        Everything else (stds, plant, cost); :func:`~soie.params.paper_defaults` if None.
    reading : {"paper", "plant", "dyad", "sampled"}
        Which model picks lambda (:mod:`soie.readings`); "paper" (default) is today's map
        bit for bit. "dyad": entry (own b1, partner b2) is the own robot's lambda at the
        two-agent fixed point of (b1, b2), all fixed points iterated in lock step in this
        process (exact method only; each unordered pair is solved once). "sampled": the
        same under the sampled model (:mod:`soie.sampled`).
    method : CostMethod, optional
        Exact (default) or Monte Carlo.
    grid_points : int
        Grid points of the lambda search.
    workers, scheduler : int, str or None
        Split the conditions over local processes or a dask scheduler
        (:func:`soie.parallel.parallel_map`); the map is the same bits either way.
    period_s : float
        "sampled": the control period, s (0.001; the model is
        :meth:`soie.sampled.SampledModel.robot_robot` of ``params``).
    sampled : SampledModel, optional
        "sampled": the model itself, in place of the robot-robot one.

    Returns
    -------
    ImpedanceMap
        lambda*, cost and bound flags, each of shape (A, P).

    Examples
    --------
    >>> import numpy as np
    >>> m = impedance_map(np.arange(8.0), np.arange(8.0))
    >>> m.lambda_.shape
    (8, 8)
    """
    params = SOIEParams() if params is None else params
    name = check_reading(reading)
    cost_method: CostMethod = Exact() if method is None else method
    a = np.atleast_1d(np.asarray(own_bias_deg, dtype=float))
    p = np.atleast_1d(np.asarray(partner_bias_deg, dtype=float))
    if a.ndim != 1 or p.ndim != 1 or a.size == 0 or p.size == 0:
        raise InputError("the map needs 1-D, non-empty own and partner bias grids")
    if name == "dyad":
        check_executor(workers, scheduler)
        return _dyad_map(a, p, params, cost_method, grid_points)
    if name == "sampled":
        check_executor(workers, scheduler)
        model = SampledModel.robot_robot(params, period_s=period_s) if sampled is None else sampled
        return _sampled_map(a, p, params, model, cost_method, grid_points)
    agent = LinearAgent.from_params(params.agent)
    A, P = np.meshgrid(a, p, indexing="ij")
    nz = params.noise
    noise = one_agent_noise(
        NoiseModel.create(
            own_bias_deg=A.reshape(-1, 1),
            own_std_deg=nz.own_std_deg,
            partner_bias_deg=P.reshape(-1, 1),
            partner_std_deg=nz.partner_std_deg,
            motor_std_Nm=nz.motor_std_Nm,
        ),
        name,
    )
    check_executor(workers, scheduler)
    # Fixed chunks of conditions, whatever the executor: numpy's stacked kernels may round
    # differently for different batch sizes, so the chunking is part of the computation.
    # The closed form of one joint is computed item by item (soie.cost_kernel), so its
    # chunks change no bit: in one process it takes the whole map in one chunk.
    n_cond = A.size
    size = _CHUNK
    one_by_one = (
        isinstance(cost_method, Exact)
        and cost_method.solver == "closed"
        and agent.n == 1
        and cost_kernel.AVAILABLE
    )
    if one_by_one and workers == 1 and scheduler is None:
        size = max(n_cond, 1)
    chunks = [np.arange(i, min(i + size, n_cond)) for i in range(0, n_cond, size)]
    tasks = [(agent, _take(noise, idx), params.cost, cost_method, grid_points) for idx in chunks]
    parts = parallel_map(_optimize_task, tasks, workers=workers, scheduler=scheduler)
    lam, cost, se, bound = (
        np.concatenate([getattr(r, k) for r in parts]) for k in ("lam", "cost", "se", "at_bound")
    )
    shape = (a.size, p.size)
    return ImpedanceMap(
        own_bias_deg=a,
        partner_bias_deg=p,
        lambda_=lam.reshape(shape),
        cost=cost.reshape(shape),
        cost_se=se.reshape(shape),
        at_bound=bound.reshape(shape),
        rho_s=params.agent.rho_s,
        method=cost_method.name,
        params=params,
        reading=name,
    )


def _dyad_map(
    a: NDArray[np.float64],
    p: NDArray[np.float64],
    params: SOIEParams,
    method: CostMethod,
    grid_points: int,
) -> ImpedanceMap:
    """The ``dyad`` reading's map: the own lambda at each pair's fixed point."""
    if not isinstance(method, Exact):
        raise InputError("the dyad reading is computed from exact moments: use method=Exact()")
    A, P = np.meshgrid(a, p, indexing="ij")
    fp = fixed_points(dyad_of(params), A.ravel(), P.ravel(), grid_points=grid_points)
    return _two_agent_map(a, p, params, method, "dyad", fp.lam, fp.cost, fp.status)


def _sampled_map(
    a: NDArray[np.float64],
    p: NDArray[np.float64],
    params: SOIEParams,
    model: SampledModel,
    method: CostMethod,
    grid_points: int,
) -> ImpedanceMap:
    """The ``sampled`` reading's map: the own lambda at each pair's sampled fixed point."""
    if not isinstance(method, Exact):
        raise InputError("the sampled reading is computed from exact moments: use method=Exact()")
    A, P = np.meshgrid(a, p, indexing="ij")
    eq = sampled_equilibria(model, A.ravel(), P.ravel(), grid_points=grid_points)
    m = _two_agent_map(
        a, p, params, method, "sampled", eq.lam, eq.cost, eq.status, model.dyad.own.cost
    )
    return replace(
        m,
        rho_s=model.dyad.own.agent.rho_s,
        period_s=model.period_s,
        other_equilibria=int(np.count_nonzero(eq.several)),
    )


def _two_agent_map(
    a: NDArray[np.float64],
    p: NDArray[np.float64],
    params: SOIEParams,
    method: CostMethod,
    reading: str,
    lam2: NDArray[np.float64],
    cost2: NDArray[np.float64],
    status: NDArray[np.str_],
    c: CostParams | None = None,
) -> ImpedanceMap:
    """A map of the own lambdas (column 0) of fixed points, warning of unconverged ones."""
    bad = int(np.count_nonzero(status != "converged"))
    if bad:
        warnings.warn(
            f"{bad} of {status.size} two-agent fixed points did not converge "
            "(the map keeps the last iterate)",
            RuntimeWarning,
            stacklevel=4,
        )
    lam = lam2[:, 0]
    c = params.cost if c is None else c
    span = c.lambda_max - c.lambda_min
    bound = (lam <= c.lambda_min + 1e-9 * span) | (lam >= c.lambda_max - 1e-9 * span)
    shape = (a.size, p.size)
    return ImpedanceMap(
        own_bias_deg=a,
        partner_bias_deg=p,
        lambda_=lam.reshape(shape),
        cost=cost2[:, 0].reshape(shape),
        cost_se=np.zeros(shape),
        at_bound=bound.reshape(shape),
        rho_s=params.agent.rho_s,
        method=method.name,
        params=params,
        reading=reading,
    )


def _take(noise: NoiseModel, idx: NDArray[np.intp]) -> NoiseModel:
    """The conditions ``idx`` of a batch of shape (C, n) (scalars broadcast)."""

    def pick(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return x[idx] if x.ndim == 2 and x.shape[0] > 1 else x

    return NoiseModel(
        own_bias_deg=pick(noise.own_bias_deg),
        own_std_deg=pick(noise.own_std_deg),
        partner_bias_deg=pick(noise.partner_bias_deg),
        partner_std_deg=pick(noise.partner_std_deg),
        motor_std_Nm=pick(noise.motor_std_Nm),
    )


def _optimize_task(task: tuple[LinearAgent, NoiseModel, CostParams, CostMethod, int]) -> Any:
    agent, noise, cost, method, grid_points = task
    return optimize_conditions(agent, noise, cost, method=method, grid_points=grid_points)
