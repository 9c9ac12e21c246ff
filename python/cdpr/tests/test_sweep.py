"""Sweeps: the same results in turn, on a process pool and on a local Ray; the optimisers
compared are seeded and hold their budget."""

import multiprocessing
import os
import shutil
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import cdpr
from cdpr import compare, sweep

PAPER = cdpr.Config.paper().to_toml()


def small_tasks():
    # Eight tunings of the sliding slope on the paper's setup: two optimisers of the project's
    # and two of the others', two seeds each, 40 candidates in batches of 10.
    return sweep.grid(PAPER, optimisers=["da", "de", "optuna-cmaes", "ng-cma"], seeds=[1, 2], budget=40, batch=10, phase=2)


def same(a, b):
    assert [r["task"] for r in a] == [r["task"] for r in b]
    assert [r["best"] for r in a] == [r["best"] for r in b]
    assert [r["x"] for r in a] == [r["x"] for r in b]
    assert [r["curve"] for r in a] == [r["curve"] for r in b]


@pytest.fixture(scope="module")
def in_turn():
    return sweep.run(small_tasks(), progress=False)


def test_every_optimiser_is_seeded_holds_its_budget_and_keeps_its_best():
    objective = cdpr.Objective(cdpr.Config.paper(), 2, threads=1)
    for name in compare.OPTIMISERS:
        a = compare.minimise(objective, name, budget=30, batch=10, seed=4)
        b = compare.minimise(objective, name, budget=30, batch=10, seed=4)
        assert a["best"] == b["best"] and a["x"] == b["x"], name
        assert a["evaluations"] == 30 and len(a["curve"]) == 3, name
        assert a["best"] == min(a["curve"]) == a["curve"][-1], name
        assert a["best"] == objective.score(np.array(a["x"])), name
        other = compare.minimise(objective, name, budget=30, batch=10, seed=5)
        assert other["x"] != a["x"], f"{name}: seeds 4 and 5 ran the same"


def test_a_sweep_on_a_process_pool_gives_the_results_in_turn(in_turn):
    assert len(in_turn) == 8
    # Spawned, not forked: a fork copies the parent's worker threads' locks, not the threads.
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        # Given in the other order, they come back in that order.
        same(sweep.run(small_tasks()[::-1], executor=pool, progress=False)[::-1], in_turn)


def test_a_sweep_on_a_local_ray_gives_the_results_in_turn(in_turn):
    import ray

    # Its session (logs, sockets) in a directory of its own, removed after: nothing left behind.
    # (Processes of this one's from before, such as multiprocessing's resource tracker, stay.)
    before = set(children())
    temp = tempfile.mkdtemp(prefix="cdpr-ray-", dir="/tmp")
    ray.init(
        _temp_dir=temp,
        num_cpus=2,
        include_dashboard=False,
        _node_ip_address="127.0.0.1",
        object_store_memory=100 * 1024 * 1024,
        log_to_driver=False,
        configure_logging=False,
    )
    try:
        same(sweep.run(small_tasks(), executor=sweep.RayExecutor(), progress=False), in_turn)
    finally:
        ray.shutdown()
        shutil.rmtree(temp)
    # Nothing left behind: Ray's processes (its raylet, workers, GCS) end with the shutdown.
    deadline = time.monotonic() + 30
    while set(children()) - before and time.monotonic() < deadline:
        time.sleep(0.2)
    assert set(children()) - before == set()
    assert not os.path.exists(temp)


def children():
    """The processes whose parent is this one (from /proc)."""
    mine = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == os.getpid() and fields[0] != "Z":
                mine.append(int(entry))
    return mine
