"""Benchmarks of the module (figures, not tests): what `cdpr.evaluate` costs beyond the episode,
`score_batch`'s candidates per second against the tuner's own call on the same core, and two
Python threads scoring at once.

    PY=$(scripts/python-module.sh) && "$PY" python/cdpr/benchmarks/module.py [--repeats 30] [--json FILE]

Medians of repeated runs in one process (the machine is shared: ratios measured in one run mean
more than absolute times).
"""

import argparse
import json
import statistics
import threading
import time

import numpy as np

import cdpr
from cdpr import _cdpr


def median_time(f, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        f()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=30, help="runs per median (default 30)")
    ap.add_argument("--candidates", type=int, default=1024, help="candidates per batch (default 1024)")
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args()
    out = {}

    # 1. evaluate against the episode alone (Rust's own clock): the paper's 20 s episode, and a
    # 0.1 s one where what evaluate adds is not lost in the episode's own spread.
    for label, config in (("20 s", cdpr.Config.paper()), ("0.1 s", cdpr.Config.paper().with_setting("simulation.duration-s", "0.1"))):
        cdpr.evaluate(config)
        episodes, evaluations = [], []
        for _ in range(args.repeats):
            # Alternated, so that the host's drift falls on both alike.
            episodes.append(_cdpr.bench_episode_s(config, 1)[0])
            start = time.perf_counter()
            cdpr.evaluate(config)
            evaluations.append(time.perf_counter() - start)
        episode_s, evaluate_s = statistics.median(episodes), statistics.median(evaluations)
        key = label.replace(" ", "").replace(".", "_")
        out[f"episode_{key}_us"] = episode_s * 1e6
        out[f"evaluate_{key}_us"] = evaluate_s * 1e6
        out[f"evaluate_{key}_overhead_us"] = (evaluate_s - episode_s) * 1e6
        print(
            f"evaluate, a {label} episode: {evaluate_s * 1e6:.1f} us, the episode alone {episode_s * 1e6:.1f} us: "
            f"{(evaluate_s - episode_s) * 1e6:.1f} us more (medians of {args.repeats})"
        )
    paper = cdpr.Config.paper()

    # 2. score_batch against the tuner's own call, one thread, the same candidates.
    objective = cdpr.Objective(paper, 1, threads=1)
    rng = np.random.default_rng(1)
    xs = rng.uniform(objective.lower, objective.upper, size=(args.candidates, objective.dim))
    rounds = max(3, args.repeats // 6)
    python_s, rust_s = [], []
    for _ in range(rounds):
        # Alternated, so that the host's drift falls on both alike.
        start = time.perf_counter()
        objective.score_batch(xs)
        python_s.append(time.perf_counter() - start)
        rust_s.append(objective.bench_score_all_s(xs))
    py_rate = args.candidates / statistics.median(python_s)
    rust_rate = args.candidates / statistics.median(rust_s)
    out["python_candidates_per_s"] = py_rate
    out["tuner_candidates_per_s"] = rust_rate
    out["python_share_of_tuner_rate"] = py_rate / rust_rate
    print(
        f"{args.candidates} candidates, one thread: score_batch {py_rate:.0f}/s, the tuner's "
        f"score_all {rust_rate:.0f}/s: {100 * py_rate / rust_rate:.1f} % (median of {rounds})"
    )

    # 3. Two Python threads scoring at once, each its own one-thread objective.
    objectives = [cdpr.Objective(paper, 1, threads=1) for _ in range(2)]
    half = xs[: args.candidates // 4]

    def both():
        threads = [threading.Thread(target=o.score_batch, args=(half,)) for o in objectives]
        for t in threads:
            t.start()
        for t in threads:
            t.join()

    alone_s, together_s = [], []
    for _ in range(rounds):
        alone_s.append(median_time(lambda: objectives[0].score_batch(half), 1))
        together_s.append(median_time(both, 1))
    alone, together = statistics.median(alone_s), statistics.median(together_s)
    out["two_threads_wall_over_one"] = together / alone
    print(
        f"two Python threads, {len(half)} candidates each: {together:.3f} s against {alone:.3f} s "
        f"for one alone ({together / alone:.2f}x; 2.0x would mean the GIL was held)"
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
