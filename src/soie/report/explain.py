"""``soie explain``: what the paper's four printed stiffnesses imply about its unstated settings.

Per reading: the default free set (:func:`soie.experiments.explain.choose_free`) or the one
given, the fit (:func:`soie.experiments.explain.fit_settings`: residuals, ``exact_fit``,
identifiability and profiles), what the model fixes whatever the settings (the closed
forms :func:`~soie.experiments.explain_limits.sharp_ratio` and
:func:`~soie.experiments.explain_limits.noisy_cap`, the sweeps
:func:`~soie.experiments.explain_limits.ratio_sweeps`, and without ``quick`` a fit with four free
settings), and the paper's other claims under the fitted settings beside the Table I run
(:func:`soie.report.explain_heldout.held_out`).

The fitted settings are the labelled parameter set ``fitted-paper`` (:data:`LABEL`), one
per reading: settings chosen to match four printed numbers, never a default of soie, shown
with their held-out score.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from soie._errors import InputError
from soie._io import atomic_write_json, atomic_write_text, jsonable

__all__ = [
    "FITTED_NAME",
    "LABEL",
    "ExplainResult",
    "evaluate_fitted",
    "explain_reading",
    "read_fitted",
    "run_explain",
]

#: The name of the fitted parameter set.
FITTED_NAME = "fitted-paper"
#: What the fitted set is, said wherever it is shown.
LABEL = (
    "fitted-paper: settings chosen to match the four printed human-robot stiffnesses "
    "(Fig. 4A: SN 40.93, SS 29.12, NS 8.74, NN 11.20 Nm/rad); not stated by the paper and "
    "never a default of soie; judge it by its held-out score"
)


#: The identifiability check's outcome (computed by soie.fit.identifiability) as a cell.
_IDENTIFIED = {True: "yes", False: "no"}


def explain_reading(
    reading: str,
    *,
    free: Sequence[str] | None = None,
    fixed: Mapping[str, float] | None = None,
    quick: bool = False,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Fit, impossibility and held-out claims under one reading.

    Parameters
    ----------
    reading : str
        The model reading (:mod:`soie.readings`).
    free : sequence of str, optional
        The free settings; :func:`~soie.experiments.explain.choose_free` when None.
    fixed : mapping of str to float, optional
        Settings held at other values than Table I's (e.g. the commented haptic means),
        each in its setting's unit (``Setting.unit``, :mod:`soie.experiments.explain_model`),
        in the fit, the sweeps and the held-out claims alike.
    quick : bool
        :meth:`FitOptions.quick <soie.experiments.explain.FitOptions.quick>`, no four-setting
        fit, the robot-robot run on biases 0, 3, 7 deg.
    seed : int
        Seed of the swarm and of the robot-robot run.
    progress : callable, optional
        Called with a short label before each step.

    Returns
    -------
    dict
        ``choice``, ``fit`` (:meth:`SettingsFit.to_dict
        <soie.experiments.explain.SettingsFit.to_dict>`), ``in_sample``, ``impossibility``,
        ``held_out`` and ``fitted_paper`` (the labelled set: ``name``, ``label``,
        ``reading``, ``settings``, ``held_out_score``).
    """
    from soie.experiments.explain import (
        FitOptions,
        choose_free,
        fit_settings,
    )
    from soie.experiments.explain_limits import noisy_cap, ratio_sweeps, sharp_ratio
    from soie.experiments.explain_model import CONDITIONS, TARGETS, check_free
    from soie.readings import check_reading
    from soie.report.explain_heldout import held_out, in_sample

    say = progress or (lambda _label: None)
    name = check_reading(reading)
    opts = FitOptions.quick(seed) if quick else FitOptions(seed=seed)
    say(f"{name}: choosing the free settings")
    choice = choose_free(name)
    names = check_free(choice["free"] if free is None else free)
    choice["given"] = free is not None
    say(f"{name}: fitting {', '.join(names)}")
    held = {k: float(v) for k, v in (fixed or {}).items()}
    clash = sorted(set(held) & set(names))
    if clash:
        raise InputError(f"{', '.join(clash)} cannot be both free and fixed")
    fit = fit_settings(names, reading=name, fixed=held, options=opts)
    model = dict(zip(CONDITIONS, fit.model.tolist(), strict=True))
    vals = fit.values
    h = vals["coupling_Nm_per_rad"]
    haptic = (vals["haptic_sharp_deg"], vals["haptic_noisy_deg"])
    table_h = (2.56, 3.67)
    impossibility: dict[str, Any] = {
        "needed": not fit.exact_fit,
        "sharp_closed_form": {
            "printed": sharp_ratio(float(TARGETS[0]), float(TARGETS[1]), h, table_h),
            "F_table_i_haptic": (table_h[1] / table_h[0]) ** 2,
            "F_commented_haptic": (8.63 / 6.62) ** 2,
            "F_fitted_haptic": (haptic[1] / haptic[0]) ** 2,
            "model_at_fit": sharp_ratio(model["SN"], model["SS"], h, haptic)
            if model["SS"] > 0
            else None,
        },
    }
    if name == "paper":  # the zero of the mean error exists with the paper's signs only
        impossibility["noisy_closed_form"] = noisy_cap(
            float(TARGETS[2]), float(TARGETS[3]), h, haptic=table_h
        )
    say(f"{name}: ratio sweeps")
    impossibility["sweeps"] = ratio_sweeps(vals, name, opts.sweep_points)
    if not quick and len(names) < 4:
        four = [*names, *(x["add"] for x in choice["fourth"] if x["add"] not in names)][:4]
        say(f"{name}: four free settings {', '.join(four)}")
        wide = fit_settings(four, reading=name, fixed=held, options=opts, profiles=False)
        impossibility["four_free"] = {
            k: wide.to_dict()[k]
            for k in ("free", "fitted", "residuals", "exact_fit", "identified", "curvature")
        }
    say(f"{name}: held-out claims")
    ho = held_out({**held, **fit.fitted}, name, seed=seed, quick=quick)
    score = ho["score"]
    return {
        "choice": choice,
        "fit": fit.to_dict(),
        "in_sample": {
            "table_i": in_sample(
                dict(zip(CONDITIONS, fit.model_table_i.tolist(), strict=True)),
                table_i=name,
                quick=quick,
            ),
            "fitted": in_sample(model),
        },
        "impossibility": impossibility,
        "held_out": ho,
        "fitted_paper": {
            "name": FITTED_NAME,
            "label": LABEL,
            "reading": name,
            "free": list(names),
            "fixed": held,
            "settings": vals,
            "held_out_score": (
                f"{score['fitted']['held']}/{score['fitted']['judged']} held under the fitted "
                f"settings, {score['table_i']['held']}/{score['table_i']['judged']} at Table I"
            ),
        },
    }


@dataclass(frozen=True, eq=False)
class ExplainResult:
    """``soie explain`` for one or more readings.

    Attributes
    ----------
    readings : dict of str to dict
        :func:`explain_reading` per reading.
    settings : dict
        ``quick``, ``seed``, ``free`` (as given, or None).
    """

    readings: dict[str, dict[str, Any]]
    settings: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        """The JSON of ``soie explain --json``: the contract keys, each by reading."""
        r = self.readings
        return jsonable(
            {
                "label": LABEL,
                "readings": list(r),
                "free": {k: v["fit"]["free"] for k, v in r.items()},
                "fitted": {k: v["fit"]["fitted"] for k, v in r.items()},
                "residuals": {k: v["fit"]["residuals"] for k, v in r.items()},
                "exact_fit": {k: v["fit"]["exact_fit"] for k, v in r.items()},
                "profiles": {k: v["fit"]["profiles"] for k, v in r.items()},
                "held_out": {k: v["held_out"] for k, v in r.items()},
                "identified": {k: v["fit"]["identified"] for k, v in r.items()},
                "fitted_paper": {k: v["fitted_paper"] for k, v in r.items()},
                "details": r,
                "settings": self.settings,
            }
        )

    def save(self, out_dir: str | Path) -> dict[str, Path]:
        """Write ``explain.json``, ``explain.md`` (tables) and ``fitted_paper.json``.

        ``fitted_paper.json`` holds the labelled sets by reading; ``soie explain --settings``
        reads it back (:func:`read_fitted`).

        Parameters
        ----------
        out_dir : str or pathlib.Path
            Output folder (created if missing).

        Returns
        -------
        dict of str to pathlib.Path
            ``markdown``, ``fitted_paper`` and ``json``.
        """
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise InputError(f"--out {out} exists and is not a folder: give a folder path")
        out.mkdir(parents=True, exist_ok=True)
        payload = self.to_json()
        md = atomic_write_text(out / "explain.md", markdown(payload))
        sets = atomic_write_json(out / "fitted_paper.json", payload["fitted_paper"])
        return {
            "markdown": md,
            "fitted_paper": sets,
            "json": atomic_write_json(out / "explain.json", payload),
        }


def _g(x: Any) -> str:
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.4g}"


def markdown(payload: dict[str, Any]) -> str:
    """The summary of :meth:`ExplainResult.to_json` as Markdown tables (``explain.md``).

    Parameters
    ----------
    payload : dict
        :meth:`ExplainResult.to_json`.

    Returns
    -------
    str
        Per reading: the fit, the residuals, the identification, the closed forms and the
        held-out claims beside Table I.
    """
    lines = [f"_{payload['label']}_", ""]
    for name, d in payload["details"].items():
        f = d["fit"]
        lines += [f"## Reading `{name}`", "", f"Free: {', '.join(f['free'])}"]
        if f["fixed"]:
            lines.append("Fixed: " + ", ".join(f"{k} = {_g(v)}" for k, v in f["fixed"].items()))
        lines += [
            f"(choice: {d['choice']['criterion']})" if not d["choice"]["given"] else "(given)",
            "",
        ]
        lines += [
            "| setting | fitted | box | identified | profile rise (rms) |",
            "|---|---|---|---|---|",
        ]
        for s in f["free"]:
            p = f["profiles"].get(s, {})
            lo, hi = f["bounds"][s]
            lines.append(
                f"| {s} | {_g(f['fitted'][s])} {f['units'][s]} | [{_g(lo)}, {_g(hi)}] | "
                f"{_IDENTIFIED[bool(f['identified'][s])]} | {_g(p.get('rise_rms'))} |"
            )
        lines += [
            "",
            "| condition | printed | Table I | fitted | residual |",
            "|---|---|---|---|---|",
        ]
        for c, t in f["targets_Nm_per_rad"].items():
            lines.append(
                f"| {c} | {_g(t)} | {_g(f['table_i_Nm_per_rad'][c])} | "
                f"{_g(f['model_Nm_per_rad'][c])} | {_g(f['residuals']['Nm_per_rad'][c])} |"
            )
        lines += ["", f"Exact fit: {f['exact_fit']} ({f['exact_fit_criterion']})."]
        imp = d["impossibility"]
        s = imp["sharp_closed_form"]
        lines.append(
            f"Sharp robot: printed F = f(SN)/f(SS) = {_g(s['printed']['F'])} with f(k) = "
            f"k (H + k)^3; the closed form gives F = (mu_N/mu_S)^2 = "
            f"{_g(s['F_table_i_haptic'])} (2.56/3.67), {_g(s['F_commented_haptic'])} "
            f"(6.62/8.63), {_g(s['F_fitted_haptic'])} (fitted); the printed F needs "
            f"mu_N/mu_S = {_g(s['printed']['implied_haptic_ratio'])}, or H = "
            f"{_g(s['printed']['implied_coupling_Nm_per_rad'])} Nm/rad at 2.56/3.67."
        )
        if s["model_at_fit"] is not None:
            lines.append(f"The model at the fit: F = {_g(s['model_at_fit']['F'])}.")
        if "noisy_closed_form" in imp:
            n = imp["noisy_closed_form"]
            lines.append(
                f"Noisy robot (paper's signs): lambda* stays below H mu/nu: NS "
                f"{_g(n['cap_NS_Nm_per_rad'])}, NN {_g(n['cap_NN_Nm_per_rad'])} Nm/rad at "
                f"2.56/3.67; the printed values need mu >= {_g(n['needed_sharp_deg'])} / "
                f"{_g(n['needed_noisy_deg'])} deg; printed NN/NS {_g(n['ratio'])}."
            )
        sw = imp["sweeps"]
        lines += ["", "| swept setting | SN/SS range | NN/NS range |", "|---|---|---|"]
        lines.append(f"| printed | {_g(sw['printed']['SN/SS'])} | {_g(sw['printed']['NN/NS'])} |")
        for k, v in sw.items():
            if k == "printed":
                continue
            a, b = v["SN/SS_range"], v["NN/NS_range"]
            ra = f"{_g(a[0])}-{_g(a[1])}" if a else "—"
            rb = f"{_g(b[0])}-{_g(b[1])}" if b else "— (NS = 0)"
            lines.append(f"| {k} | {ra} | {rb} |")
        if "four_free" in imp:
            w = imp["four_free"]
            lines.append(
                f"Four free ({', '.join(w['free'])}): exact fit {w['exact_fit']}, max |residual| "
                f"{_g(w['residuals']['max_abs_Nm_per_rad'])} Nm/rad."
            )
        ho = d["held_out"]
        sc = ho["score"]
        lines += [
            "",
            f"Held out: {sc['fitted']['held']}/{sc['fitted']['judged']} held (fitted) vs "
            f"{sc['table_i']['held']}/{sc['table_i']['judged']} (Table I).",
            "",
            "| claim | Table I | fitted |",
            "|---|---|---|",
        ]
        for r in ho["claims"]:
            t = r["table_i"]["verdict"] if r["table_i"] else "not modelled"
            v = r["fitted"]["verdict"] if r["fitted"] else "not modelled"
            lines.append(f"| {r['claim']} | {t} | {v} |")
        lines.append("")
    return "\n".join(lines) + "\n"


def run_explain(
    *,
    reading_names: Sequence[str] | None = None,
    free: Sequence[str] | None = None,
    fixed: Mapping[str, float] | None = None,
    quick: bool = False,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> ExplainResult:
    """:func:`explain_reading` for each reading.

    Parameters
    ----------
    reading_names : sequence of str, optional
        Readings; all of :data:`soie.readings.TEN_MS_READINGS` by default (the paper's
        10 ms model; the sampled reading has no settings of the paper to fit).
    free : sequence of str, optional
        Free settings (the same for every reading); chosen per reading when None.
    fixed : mapping of str to float, optional
        Settings held at other values than Table I's, each in its setting's unit
        (:func:`explain_reading`).
    quick : bool
        See :func:`explain_reading`.
    seed : int
        Seed, >= 0.
    progress : callable, optional
        Progress labels.

    Returns
    -------
    ExplainResult
    """
    from soie.readings import TEN_MS_READINGS as READINGS
    from soie.readings import check_reading

    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    names = [check_reading(r) for r in (reading_names or READINGS)]
    out = {
        r: explain_reading(r, free=free, fixed=fixed, quick=quick, seed=seed, progress=progress)
        for r in names
    }
    return ExplainResult(
        readings=out,
        settings={
            "quick": bool(quick),
            "seed": int(seed),
            "free": None if free is None else list(free),
            "fixed": dict(fixed or {}),
        },
    )


def read_fitted(path: str | Path) -> dict[str, dict[str, Any]]:
    """The ``fitted-paper`` sets of a ``fitted_paper.json``, checked.

    Parameters
    ----------
    path : str or pathlib.Path
        A file :meth:`ExplainResult.save` wrote.

    Returns
    -------
    dict
        By reading: the set (``name``, ``label``, ``reading``, ``free``, ``settings``).
        Anything else raises :class:`~soie.InputError`.
    """
    import json

    from soie.experiments.explain_model import check_free, settings_vector
    from soie.readings import check_reading

    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{p} is not JSON ({exc.msg}): give a fitted_paper.json") from None
    if not isinstance(data, dict) or not data:
        raise InputError(f"{p}: expected fitted-paper sets by reading")
    out = {}
    for reading, entry in data.items():
        check_reading(reading)
        if not isinstance(entry, dict) or entry.get("name") != FITTED_NAME:
            raise InputError(f"{p}: the {reading!r} entry is not a {FITTED_NAME} set")
        free = check_free(entry.get("free") or [])
        values = entry.get("settings")
        if not isinstance(values, dict):
            raise InputError(f"{p}: the {reading!r} entry has no settings")
        fixed = entry.get("fixed") or {}
        if not isinstance(fixed, dict):
            raise InputError(f"{p}: the {reading!r} entry's fixed settings are not a mapping")
        settings_vector({**values, **fixed})  # names checked
        out[reading] = {**entry, "free": list(free), "settings": dict(values), "fixed": fixed}
    return out


def evaluate_fitted(
    sets: dict[str, dict[str, Any]], *, quick: bool = False, seed: int = 0
) -> dict[str, Any]:
    """Residuals and held-out claims of saved ``fitted-paper`` sets, with no refit.

    Parameters
    ----------
    sets : dict
        :func:`read_fitted`.
    quick : bool
        Robot-robot biases 0, 3, 7 deg.
    seed : int
        Seed of the robot-robot run.

    Returns
    -------
    dict
        ``label``, ``readings``, and by reading ``free``, ``fitted``, ``residuals``,
        ``exact_fit``, ``profiles`` (empty: not recomputed) and ``held_out``.
    """
    from soie.experiments.explain_model import CONDITIONS, PRINT_TOLERANCE, TARGETS, stiffness
    from soie.report.explain_heldout import held_out

    keys = ("free", "fitted", "residuals", "exact_fit", "profiles", "held_out")
    out: dict[str, Any] = {"label": LABEL, "readings": list(sets), **{k: {} for k in keys}}
    for reading, entry in sets.items():
        fitted = {k: float(entry["settings"][k]) for k in entry["free"]}
        held = {k: float(v) for k, v in (entry.get("fixed") or {}).items()}
        res = stiffness(entry["settings"], reading) - TARGETS
        out["free"][reading] = list(entry["free"])
        out["fitted"][reading] = fitted
        out["residuals"][reading] = {
            "Nm_per_rad": dict(zip(CONDITIONS, res.tolist(), strict=True)),
            "max_abs_Nm_per_rad": float(abs(res).max()),
        }
        out["exact_fit"][reading] = bool(abs(res).max() <= PRINT_TOLERANCE)
        out["profiles"][reading] = {}
        out["held_out"][reading] = held_out({**held, **fitted}, reading, seed=seed, quick=quick)
    return jsonable(out)
