"""The optimisers side by side on the two objectives that matter, through the sweep runner:

- the paper's: phase 1 (the twelve fuzzy PID gains) on the paper's ideal plant, undisturbed
  ITAE; the tuned gains are then tried on the disturbed run (the paper's robustness case);
- a user's: phase 1 on the realistic plant (encoders, Kalman filter, winches, delay), disturbed,
  ITAE averaged over `--realisations` realisations (noise seeds, payloads within +-20%); the
  tuned gains are then tried on `--held-out` realisations of another seed, never tuned on.

Every optimiser gets the same budget in candidates, asked `--batch` at a time. Medians over the
seeds with bootstrap 95% confidence intervals, as a Markdown table, the raw results as JSON and
the convergence as a PNG:

    PY=$(scripts/python-module.sh) && "$PY" python/cdpr/examples/compare_optimisers.py --out runs/optimisers
    ... [--seeds-paper 20] [--seeds-realistic 5] [--budget-paper 1200] [--budget-realistic 1200]
        [--realisations 5] [--held-out 10] [--workers 2] [--ray | --ray-address auto] [--from results.json]
"""

import argparse
import json
import multiprocessing
import os
import pathlib
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import cdpr
from cdpr import compare, sweep


def bootstrap_median(values, rng, resamples=4000):
    """The median and its bootstrap 95% interval."""
    v = np.asarray(values, dtype=float)
    medians = np.median(rng.choice(v, size=(resamples, len(v)), replace=True), axis=1)
    return float(np.median(v)), float(np.percentile(medians, 2.5)), float(np.percentile(medians, 97.5))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/optimisers"))
    ap.add_argument("--seeds-paper", type=int, default=20)
    ap.add_argument("--seeds-realistic", type=int, default=5)
    ap.add_argument("--budget-paper", type=int, default=1200, help="candidates per tuning (default 1200)")
    ap.add_argument("--budget-realistic", type=int, default=1200)
    ap.add_argument("--batch", type=int, default=30, help="candidates per ask (the project's: agents)")
    ap.add_argument("--realisations", type=int, default=5)
    ap.add_argument("--held-out", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2, help="tunings at a time (each one thread)")
    ap.add_argument("--ray", action="store_true", help="run the tunings on a Ray started here, bound to this machine (--workers CPUs)")
    ap.add_argument("--ray-address", help="run the tunings on the Ray cluster at this address ('auto': the one this node is in)")
    ap.add_argument("--from", dest="from_json", type=pathlib.Path, help="no tunings: the table and plots of this results.json")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.from_json:
        saved = json.loads(args.from_json.read_text())
        report(saved["results"], saved["seconds"], argparse.Namespace(**saved["args"]), args.out)
        return

    paper = cdpr.Config.paper()
    realistic = cdpr.Config.default()
    tasks = sweep.grid(
        paper.to_toml(),
        optimisers=compare.OPTIMISERS,
        seeds=range(1, args.seeds_paper + 1),
        budget=args.budget_paper,
        batch=args.batch,
        name="paper",
    ) + sweep.grid(
        realistic.to_toml(),
        optimisers=compare.OPTIMISERS,
        seeds=range(1, args.seeds_realistic + 1),
        budget=args.budget_realistic,
        batch=args.batch,
        settings=[{"disturbed": True, "realisations": args.realisations}],
        name="realistic",
    )
    started = time.perf_counter()
    if args.ray or args.ray_address:
        import ray

        if args.ray_address:
            ray.init(address=args.ray_address)
        else:
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            ray.init(num_cpus=args.workers, include_dashboard=False, _node_ip_address="127.0.0.1")
        try:
            results = sweep.run(tasks, executor=sweep.RayExecutor())
        finally:
            ray.shutdown()
    else:
        with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            results = sweep.run(tasks, executor=pool)
    seconds = time.perf_counter() - started

    # The tuned gains where they were not tuned: the paper's disturbed run; held-out realisations.
    paper_disturbed = cdpr.Objective(paper, 1, disturbed=True)
    held_out_config = realistic.with_setting("realism.seed", "1000")
    held_out = cdpr.Objective(held_out_config, 1, disturbed=True, realisations=args.held_out)
    for r in results:
        x = np.array(r["x"])
        r["check"] = float(
            paper_disturbed.score(x) if r["task"]["name"] == "paper" else held_out.score_batch(x[None, :])[0]
        )
    saved_args = {k: v for k, v in vars(args).items() if k not in ("out", "from_json", "ray_address")}
    (args.out / "results.json").write_text(json.dumps({"seconds": seconds, "args": saved_args, "results": results}, indent=1))
    report(results, seconds, args, args.out)


def report(results, seconds, args, out):
    """The table (Markdown), the convergence and the best gains' responses (PNG) into ``out``."""
    paper, realistic = cdpr.Config.paper(), cdpr.Config.default()
    paper_disturbed = cdpr.Objective(paper, 1, disturbed=True)
    held_out = cdpr.Objective(realistic.with_setting("realism.seed", "1000"), 1, disturbed=True, realisations=args.held_out)
    rng = np.random.default_rng(0)
    paper_gains_score = {
        "paper": (cdpr.Objective(paper, 1).score(cdpr.Objective(paper, 1).start()), paper_disturbed.score(paper_disturbed.start())),
        "realistic": (
            cdpr.Objective(realistic, 1, disturbed=True, realisations=args.realisations).score(held_out.start()),
            held_out.score(held_out.start()),
        ),
    }
    lines = []
    for study, check_name in (("paper", "disturbed ITAE"), ("realistic", f"held-out ITAE ({args.held_out} realisations)")):
        rows = [r for r in results if r["task"]["name"] == study]
        n = len({r["seed"] for r in rows})
        budget = rows[0]["task"]["budget"]
        lines.append(f"### {study}: {n} seeds, {budget} candidates each ({rows[0]['episodes']} episodes)\n")
        lines.append(f"| optimiser | best score, median [95% CI] | {check_name}, median [95% CI] | seconds per tuning, median |")
        lines.append("|---|---|---|---|")
        for name in compare.OPTIMISERS:
            mine = [r for r in rows if r["optimiser"] == name]
            b = bootstrap_median([r["best"] for r in mine], rng)
            c = bootstrap_median([r["check"] for r in mine], rng)
            s = float(np.median([r["seconds"] for r in mine]))
            lines.append(f"| {name} | {b[0]:.5g} [{b[1]:.5g}, {b[2]:.5g}] | {c[0]:.5g} [{c[1]:.5g}, {c[2]:.5g}] | {s:.1f} |")
        g = paper_gains_score[study]
        lines.append(f"| (the paper's gains) | {g[0]:.5g} | {g[1]:.5g} | |\n")
    table = "\n".join(lines)
    (out / "table.md").write_text(table + f"\nAll {len(results)} tunings in {seconds:.0f} s.\n")
    print(table)
    print(f"{len(results)} tunings in {seconds:.0f} s; {out}/results.json, table.md, convergence.png, responses.png")
    plot(results, out / "convergence.png")
    responses(results, out / "responses.png", {"paper": paper, "realistic": realistic})


def responses(results, path, configs):
    """The tracking error over time of each optimiser's best gains (by the check: the disturbed
    run, or the held-out realisations), on the disturbed run of its study's plant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=False)
    for ax, study in zip(axes, ("paper", "realistic")):
        rows = [r for r in results if r["task"]["name"] == study]
        objective = cdpr.Objective(configs[study], 1, disturbed=True)
        for name in ["paper's gains", *compare.OPTIMISERS]:
            if name == "paper's gains":
                config = configs[study]
            else:
                best = min((r for r in rows if r["optimiser"] == name), key=lambda r: r["check"])
                config = objective.config_for(np.array(best["x"]))
            # Phase 1 tunes the fuzzy PID: its disturbed run.
            episode = cdpr.Episode(config.with_setting("controller.kind", "fuzzy-pid"))
            episode.run()
            t = episode.traces()
            ax.plot(t["t_s"], 1e3 * np.linalg.norm(t["error_m"], axis=1), lw=0.7, label=name)
        ax.set_ylim(bottom=0)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("tracking error |e| (mm)")
        ax.set_title(f"{study}: each optimiser's best gains, disturbed run")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def plot(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, study in zip(axes, ("paper", "realistic")):
        rows = [r for r in results if r["task"]["name"] == study]
        for name in compare.OPTIMISERS:
            curves = np.array([r["curve"] for r in rows if r["optimiser"] == name])
            batch = rows[0]["task"]["batch"]
            x = np.arange(1, curves.shape[1] + 1) * batch
            med = np.median(curves, axis=0)
            ax.plot(x, med, label=name)
            ax.fill_between(x, np.percentile(curves, 25, axis=0), np.percentile(curves, 75, axis=0), alpha=0.15)
        ax.set_yscale("log")
        ax.set_xlabel("candidates scored")
        ax.set_ylabel("best score so far (median, quartiles shaded)")
        ax.set_title({"paper": "paper's plant, undisturbed ITAE", "realistic": "realistic plant, disturbed ITAE"}[study])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
