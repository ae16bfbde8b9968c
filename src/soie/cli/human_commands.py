"""``soie fit-human``, ``soie human-human`` and ``soie human-robot``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from soie._errors import InputError
from soie.cli._flags import (
    add_executor_flags,
    add_reading_flag,
    nonneg_int,
    positive_int,
    print_json,
    reading_from_args,
)

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the human experiment subcommands to an argparse subparsers object."""
    p = sub.add_parser(
        "fit-human",
        help="fit the SOIE hyper-parameters (sharp and noisy sensing bias, effort weight) "
        "to human-human data",
        description=(
            "Particle swarm fit of the SOIE hyper-parameters (by default the paper's three; "
            "--free picks any of sharp_bias_deg, noisy_bias_deg, effort_weight, "
            "stiffness_gain_per_rad) to the condition means of a CSV with columns condition, "
            "cocontraction_mean_Nm, cocontraction_sd_Nm, error_mean_deg, error_sd_deg "
            "(docs/human_data.md), then a least-squares polish; the swarm's own result and "
            "the polished one are reported separately. Also runs the swarm alone with seeds "
            "N..N+4 (the seed spread) and the identifiability checks (Hessian in log "
            "parameters, profiles over R and kappa). Cost: 5 swarms of 24 particles x 60 "
            "iterations (--quick: 12 x 25) plus about 50 least-squares re-optimisations for "
            "the profiles: about 1 CPU-minute, 2.4 min wall on a loaded 2-core machine (--quick: "
            "about 25 s CPU). Writes "
            "prediction.csv, fit_prediction.csv, the Fig. 3 figure, profiles.png and "
            "summary.json."
        ),
    )
    p.add_argument(
        "--data", required=True, type=Path, metavar="FILE.csv", help="human-human condition means"
    )
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument(
        "--seed", type=nonneg_int, default=0, metavar="N", help="swarm seed (default %(default)s)"
    )
    p.add_argument(
        "--quick", action="store_true", help="a smaller swarm (12 particles, 25 iterations)"
    )
    p.add_argument(
        "--free",
        default="sharp_bias_deg,noisy_bias_deg,effort_weight",
        metavar="NAMES",
        help="comma list of the fitted parameters among sharp_bias_deg, noisy_bias_deg, "
        "effort_weight, stiffness_gain_per_rad (or kappa); the others stay at Table I and "
        "--kappa (default %(default)s)",
    )
    p.add_argument(
        "--kappa",
        type=float,
        default=None,
        metavar="VALUE",
        help="the fixed cocontraction gain kappa, Nm/rad of stiffness per Nm (default 10; "
        "not allowed when kappa is free)",
    )
    p.add_argument("--json", action="store_true", help="print summary.json as one JSON line")
    p.set_defaults(handler=_fit_human)

    p = sub.add_parser(
        "human-human",
        help="Fig. 3: SOIE's cocontraction and error in SN, SS, NS, NN and its fit to data",
        description=(
            "Predict cocontraction and tracking error of interacting humans with SOIE (Table I "
            "hyper-parameters) and fit the hyper-parameters to data: by default the shipped "
            "SYNTHETIC data set made by the model."
        ),
    )
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument(
        "--seed", type=nonneg_int, default=0, metavar="N", help="swarm seed (default %(default)s)"
    )
    p.add_argument(
        "--data",
        type=Path,
        default=None,
        metavar="FILE.csv",
        help="data to fit instead of the shipped synthetic set",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="a smaller swarm; 4 simulated pairs of 6 trials per block unless --pairs",
    )
    p.add_argument(
        "--pairs",
        type=nonneg_int,
        default=None,
        metavar="N",
        help="pairs of the time-domain experiment, >= 2 (default 22, as in Börner et al.)",
    )
    p.add_argument(
        "--haptic",
        choices=("white", "markov"),
        default="white",
        help="how a simulated human models the felt std of tau/k: white per step, or a "
        "Gauss-Markov disturbance with the felt time scale (default %(default)s)",
    )
    p.add_argument(
        "--no-dyad",
        action="store_true",
        help="skip the time-domain experiment (two sensing humans per pair on the simulated Hi5)",
    )
    p.add_argument("--json", action="store_true", help="print summary.json as one JSON line")
    p.set_defaults(handler=_human_human)

    p = sub.add_parser(
        "recover-human",
        help="fit R and kappa to the time-domain human-human experiment of several seeds",
        description=(
            "Simulate the time-domain human-human experiment (22 pairs of sensing humans on the "
            "1 kHz Hi5) for each seed, fit the effort weight R and the cocontraction gain kappa "
            "of the stimulus model to its condition means (with and without the error means) "
            "and judge the recovery: each within 10 %% of its generating value in every seed "
            "(docs/humans.md). About 40 s per seed on 2 cores."
        ),
    )
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument(
        "--seeds", type=positive_int, default=5, metavar="N", help="seeds 0..N-1 (default 5)"
    )
    p.add_argument(
        "--pairs", type=positive_int, default=22, metavar="N", help="pairs, >= 2 (default 22)"
    )
    p.add_argument("--json", action="store_true", help="print recovery.json as one JSON line")
    p.set_defaults(handler=_recover_human)

    p = sub.add_parser(
        "human-robot",
        help="Fig. 4 and S1: the human-robot protocol with simulated participants",
        description=(
            "Run the human-robot protocol (calibration, 10 solo trials, 8 blocks of 10 trials, "
            "SOIE and HIC by halves) for simulated participants; write trials.parquet, the "
            "figures of Fig. 4 A-D and S1 and summary.json."
        ),
    )
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument(
        "--participants",
        type=nonneg_int,
        default=12,
        metavar="N",
        help="simulated participants, >= 2 (default %(default)s)",
    )
    p.add_argument(
        "--seed", type=nonneg_int, default=0, metavar="N", help="root seed (default %(default)s)"
    )
    p.add_argument("--quick", action="store_true", help="at most 4 participants, same code path")
    p.add_argument(
        "--hic",
        choices=("sn", "map_max"),
        default="sn",
        help="HIC stiffness: SN's SOIE value or the impedance map's maximum (default %(default)s)",
    )
    p.add_argument(
        "--human",
        choices=("senses", "formula"),
        default="senses",
        help="how the simulated human picks its cocontraction: SOIE on what it senses, learnt "
        "over a block, or the former formula for the haptic bias, kept as a labelled "
        "comparison (default %(default)s)",
    )
    p.add_argument(
        "--haptic",
        choices=("white", "markov"),
        default="white",
        help="how the sensing human models the felt std of tau/k: white per step, or a "
        "Gauss-Markov disturbance with the felt time scale (default %(default)s)",
    )
    p.add_argument(
        "--samples",
        choices=("figure", "all", "none"),
        default="figure",
        help="trials whose 100 Hz samples are written (default %(default)s)",
    )
    p.add_argument(
        "--sensing-std",
        type=float,
        default=None,
        metavar="DEG",
        help="the robot's position sensing noise std per control sample, deg (default 0.05, "
        "or the rig's own_std_deg)",
    )
    p.add_argument(
        "--rig",
        type=Path,
        default=None,
        metavar="FILE",
        help="a rig file (soie rig init): the handles, the spring, the robot's sensing "
        "noise std and the SOIE model's plant; flags override it",
    )
    add_reading_flag(p)
    p.add_argument(
        "--sampled-regret",
        action="store_true",
        help="also run the SOIE trials at the sampled reading's lambda* and at constant "
        "lambdas 0..0.6, the same participants and seeds, and write the regret against the "
        "best constant lambda (sampled_regret.json)",
    )
    add_executor_flags(p)
    p.add_argument("--json", action="store_true", help="print summary.json as one JSON line")
    p.set_defaults(handler=_human_robot)


def _fit_human(args: argparse.Namespace) -> int:
    import math

    from soie._io import write_figure
    from soie.experiments.human_human import run_human_human
    from soie.figures.fig3_human_human import profile_figure, result_figure
    from soie.fit.human_human import parse_free

    free = parse_free(args.free)
    if args.kappa is not None:
        if not (math.isfinite(args.kappa) and args.kappa > 0):
            raise InputError(f"--kappa must be a finite number > 0, got {args.kappa}")
        if "stiffness_gain_per_rad" in free:
            raise InputError("--kappa fixes kappa; leave it out when --free includes kappa")
    result = run_human_human(
        seed=args.seed,
        data=args.data,
        quick=args.quick,
        free=free,
        kappa=args.kappa,
        n_seeds=5,
        identify=True,
    )
    result.save(args.out, figure=result_figure(result))
    write_figure(profile_figure(result.summary["identifiability"]), args.out / "profiles.png")
    return _report_human(result.summary, args)


def _human_human(args: argparse.Namespace) -> int:
    from soie.experiments.human_human import run_human_human
    from soie.figures.fig3_human_human import result_figure

    result = run_human_human(
        seed=args.seed,
        data=args.data,
        quick=args.quick,
        dyad=not args.no_dyad,
        pairs=args.pairs,
        haptic=args.haptic,
    )
    result.save(args.out, figure=result_figure(result))
    if not args.json and result.dyad is not None:
        _report_dyad(result.summary)
    return _report_human(result.summary, args)


def _recover_human(args: argparse.Namespace) -> int:
    from soie._io import atomic_write_json
    from soie.experiments.human_human_dyad import DyadSettings
    from soie.experiments.human_recovery import FITS, recover_from_dyad

    if args.pairs < 2:
        raise InputError(f"--pairs must be >= 2, got {args.pairs}")
    rec = recover_from_dyad(range(args.seeds), settings=DyadSettings(pairs=args.pairs))
    d = rec.to_dict()
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "recovery.json", d)
    if args.json:
        print_json(d)
        return 0
    t = d["truth"]
    print(f"generating values: R {t['effort_weight']:g}, kappa {t['stiffness_gain_per_rad']:g}")
    for kind in FITS:
        e = d[kind]
        what = "cocontraction" if kind.endswith("_cocontraction") else "cocontraction + error"
        model = kind.split("_")[0]
        print(f"{model} model, {what} means: {'passed' if e['passed'] else 'failed'}")
        for name, v in e["parameters"].items():
            vals = ", ".join(
                f"{x:.3g}{' (bound)' if b else ''}"
                for x, b in zip(v["polished"], v["at_bound"], strict=True)
            )
            print(f"  {name}: {vals} (relative bias {v['relative_bias']:+.1%}, sd {v['sd']:.3g})")
        obj = ", ".join(f"{x:.3g}" for x in e["objective"])
        print(f"  objective at the fit: {obj}")
        if e["identifiability"]:
            for line in e["identifiability"].get("summary", []):
                print(f"  {line}")
    print(f"recovery ({FITS[0]} model, the stated test): {'passed' if d['passed'] else 'failed'}")
    print(f"wrote {args.out / 'recovery.json'}")
    return 0


def _report_dyad(summary: dict[str, Any]) -> None:
    d = summary["dyad"]
    n = summary["dyad_settings"]["pairs"]
    print(f"time-domain dyad ({n} simulated pairs of sensing humans, mean +- se over pairs):")
    for cond, row in d.items():
        cf = summary["dyad_vs_closed_form"].get(cond, {})
        print(
            f"  {cond}: error {row['error_deg']['mean']:.3f} +- {row['error_deg']['se']:.3f} deg"
            f" (closed form {cf.get('error_deg', {}).get('closed_form', float('nan')):.3f}), "
            f"cocontraction {row['cocontraction_Nm']['mean']:.3f} +- "
            f"{row['cocontraction_Nm']['se']:.3f} Nm"
            f" (closed form {cf.get('cocontraction_Nm', {}).get('closed_form', float('nan')):.3f})"
        )
    for key, what in (("dyad_error_pattern", "error"), ("dyad_pattern", "cocontraction")):
        p = summary[key]
        print(
            f"  {what}: own-noise effect {p['own_noise_effect']:+.3f} "
            f"(se {p['own_noise_effect_se']:.3f}), partner-noise effect "
            f"{p['partner_noise_effect']:+.3f} (se {p['partner_noise_effect_se']:.3f})"
        )


def _report_human(summary: dict[str, Any], args: argparse.Namespace) -> int:
    if args.json:
        print_json(summary)
        return 0
    fit = summary["fit"]
    tag = (
        " (SYNTHETIC data)"
        if summary["synthetic_data"] and "SYNTHETIC" not in summary["data"]
        else ""
    )
    print(f"data: {summary['data']}{tag}")
    sw, po = fit["swarm"], fit["polished"]
    print(f"swarm alone (seed {sw['seed']}, {sw['n_iter']} iterations): {_values(sw)}")
    if po["ran"]:
        moved = "improved on the swarm" if po["improved"] else "did not improve; swarm kept"
        print(f"after least-squares polish ({moved}): {_values(po)}")
    if fit["fixed"]:
        print("fixed: " + ", ".join(f"{_SHORT[k]} {v:.4g}" for k, v in fit["fixed"].items()))
    if "seed_spread" in fit:
        ss = fit["seed_spread"]
        print(f"swarm alone over seeds {ss['seeds'][0]}-{ss['seeds'][-1]} (mean, sd, min-max):")
        for k, st in ss["parameters"].items():
            print(
                f"  {_SHORT[k]}: {st['mean']:.4g}, {st['sd']:.2g}, {st['min']:.4g}-{st['max']:.4g}"
            )
    if "identifiability" in fit:
        idf = fit["identifiability"]
        print(f"identifiability ({idf['criterion']}):")
        for line in idf["summary"]:
            print(f"  {line}")
        for k, pr in idf["profiles"].items():
            held = ", ".join(f"{_SHORT[q]} {v:.4g}" for q, v in pr["held"].items())
            print(
                f"  {pr['kind']} over {_SHORT[k]} ({held} held; re-optimised: "
                f"{', '.join(_SHORT[q] for q in pr['reoptimised']) or 'none'}): minimum at "
                f"{pr['argmin']:.4g}, fit {pr['fit']:.4g}, grid step "
                f"{pr['log10_step']:.3g} decades"
            )
    if "truth" in summary:
        t = summary["truth"]
        print(
            f"known: sharp bias {t['sharp_bias_deg']:g}, noisy bias {t['noisy_bias_deg']:g}, "
            f"effort weight {t['effort_weight']:g}"
        )
    for cond, row in summary["fitted_prediction"].items():
        print(
            f"  {cond}: cocontraction {row['cocontraction_Nm']:.3f} Nm, "
            f"error {row['error_deg']:.3f} deg"
        )
    pat = summary["pattern"]
    print(
        f"pattern (Table I hyper-parameters): cocontraction {pat['ordering']}; own-noise effect "
        f"{pat['own_noise_effect']:+.3f} Nm, "
        f"partner-noise effect {pat['partner_noise_effect']:+.3f} Nm"
    )
    print(f"wrote {args.out}")
    return 0


_SHORT = {
    "sharp_bias_deg": "sharp bias",
    "noisy_bias_deg": "noisy bias",
    "effort_weight": "R",
    "stiffness_gain_per_rad": "kappa",
}


def _values(d: dict[str, Any]) -> str:
    parts = [f"{_SHORT.get(k, k)} {d[k]:.4g}" for k in _SHORT if k in d]
    return ", ".join(parts) + f" (objective {d['objective']:.3g})"


def _human_robot(args: argparse.Namespace) -> int:
    from soie.experiments.human_robot import HumanRobotSettings, run_human_robot
    from soie.figures.fig4_human_robot import figures

    if args.participants < 2:
        raise InputError(
            f"--participants must be >= 2 for the paired tests, got {args.participants}"
        )
    from soie.cli._rig_settings import human_robot_rig_settings

    rig = human_robot_rig_settings(args.rig, sensing_std_deg=args.sensing_std)
    settings = HumanRobotSettings(
        hic=args.hic,
        samples=args.samples,
        human=args.human,
        haptic=args.haptic,
        reading=reading_from_args(args),
        **rig,
    )
    result = run_human_robot(
        participants=args.participants,
        seed=args.seed,
        quick=args.quick,
        settings=settings,
        workers=args.workers,
        scheduler=args.scheduler,
    )
    result.save(args.out, figures=figures(result))
    s = result.summary
    if args.sampled_regret:
        from soie._io import atomic_write_json
        from soie.experiments.human_robot_regret import run_sampled_regret

        n = min(args.participants, 4) if args.quick else args.participants
        reg = run_sampled_regret(participants=n, seed=args.seed, settings=settings)
        atomic_write_json(Path(args.out) / "sampled_regret.json", reg)
        s = {**s, "sampled_regret": reg}
    if args.json:
        print_json(s)
        return 0
    if args.sampled_regret:
        r = s["sampled_regret"]
        print(
            f"sampled lambda* against the best constant lambda (plant Monte Carlo): worst "
            f"regret {r['worst_regret']:+.4f}, median {r['median_regret']:+.4f}"
        )
    paper = s["paper"]
    print(
        f"{s['participants']} simulated participants, {s['trials']} trials, "
        f"{s['wall_time_s']:.1f} s"
    )
    print("SOIE stiffness (Nm/rad)   ours   paper")
    for c, v in s["stiffness_Nm_per_rad"].items():
        print(f"  {c}                    {v:6.2f}  {paper['stiffness_Nm_per_rad'][c]:6.2f}")
    for c in ("NS", "NN"):
        print(
            f"{c}: robot error reduction {s['robot_error_reduction_deg'][c]:+.2f} deg "
            f"(paper {paper['robot_error_reduction_deg'][c]:.2f}), J_h SOIE-HIC "
            f"{s['human_cost_difference'][c]:+.3f} (Holm p {s['wilcoxon']['J_h'][c]:.3g}; "
            f"paper p {paper['human_cost_p'][c]})"
        )
    print(f"wrote {args.out}")
    return 0
