"""Sweeps: studies of tunings (seeds x realisations x settings x optimisers) run on any executor,
each task one tuning scoring its batches in the SIMD lanes, the results returned in the order
the tasks were given, so a sweep gives the same results on one machine and on a cluster.

    from cdpr import sweep
    tasks = sweep.grid(config_toml, optimisers=["da", "optuna-cmaes"], seeds=range(8), budget=1200, batch=30)
    results = sweep.run(tasks)                                    # in turn, in this process
    results = sweep.run(tasks, executor=ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")))
    results = sweep.run(tasks, executor=sweep.RayExecutor())      # Ray (ray.init first)

A task is plain data (the configuration as TOML text), so it travels to any worker that has the
`cdpr` wheel installed.
"""

from __future__ import annotations

import concurrent.futures
import itertools
import sys
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Iterable

from . import Config, Objective, compare


@dataclass(frozen=True)
class Task:
    """One tuning: ``optimiser`` for ``budget`` candidates (``batch`` at a time) on phase
    ``phase`` of the configuration ``config_toml``, seeded with ``seed``; ``settings`` are the
    objective's (``disturbed``, ``metric``, ``realisations``, the penalties), ``name`` the study
    it belongs to."""

    config_toml: str
    optimiser: str
    seed: int
    budget: int
    batch: int
    phase: int = 1
    settings: tuple[tuple[str, Any], ...] = ()
    name: str = "study"
    threads: int = 1


def grid(
    config_toml: str,
    *,
    optimisers: Iterable[str],
    seeds: Iterable[int],
    budget: int,
    batch: int,
    phase: int = 1,
    settings: Iterable[dict[str, Any]] = ({},),
    name: str = "study",
    threads: int = 1,
) -> list[Task]:
    """Every combination of ``settings`` (objective settings, e.g. ``{"realisations": 5,
    "disturbed": True}``), ``optimisers`` and ``seeds``, as tasks."""
    return [
        Task(
            config_toml=config_toml,
            optimiser=o,
            seed=int(s),
            budget=budget,
            batch=batch,
            phase=phase,
            settings=tuple(sorted(st.items())),
            name=name,
            threads=threads,
        )
        for st, o, s in itertools.product(list(settings), list(optimisers), list(seeds))
    ]


def run_task(task: Task) -> dict[str, Any]:
    """One task, here: ``compare.minimise``'s result with the task beside it."""
    objective = Objective(Config.from_toml(task.config_toml), task.phase, threads=task.threads, **dict(task.settings))
    result = compare.minimise(objective, task.optimiser, budget=task.budget, batch=task.batch, seed=task.seed)
    return {"task": asdict(task), "episodes": result["evaluations"] * objective.episodes_per_candidate, **result}


@dataclass
class RayExecutor:
    """Ray as a ``concurrent.futures``-style executor: ``submit`` runs the function as a Ray task
    of ``num_cpus`` CPUs and returns its future. Start Ray first (``ray.init(...)``: locally, or
    ``ray.init(address="auto")`` on a cluster's node)."""

    num_cpus: float = 1
    _remote: dict = field(default_factory=dict)

    def submit(self, fn, *args):
        import ray

        remote = self._remote.get(fn)
        if remote is None:
            remote = self._remote[fn] = ray.remote(num_cpus=self.num_cpus)(fn)
        return remote.remote(*args).future()


def run(tasks: list[Task], executor=None, progress: bool = True) -> list[dict[str, Any]]:
    """Runs ``tasks`` on ``executor`` (anything with ``submit(fn, *args) -> Future``: a
    ``concurrent.futures`` executor, ``RayExecutor``; ``None``: one after another here) and
    returns their results in the order of ``tasks``, whatever order they finished in.
    ``progress``: a bar (tqdm where installed) or a line per task on standard error."""
    bar = _Bar(len(tasks), progress)
    started = time.perf_counter()
    results: list[dict[str, Any] | None] = [None] * len(tasks)
    if executor is None:
        for i, task in enumerate(tasks):
            results[i] = run_task(task)
            bar.step(results[i], started)
    else:
        futures = {executor.submit(run_task, task): i for i, task in enumerate(tasks)}
        for future in concurrent.futures.as_completed(futures):
            i = futures[future]
            results[i] = future.result()
            bar.step(results[i], started)
    bar.close()
    return results


class _Bar:
    def __init__(self, total: int, show: bool):
        self.total, self.show, self.done, self.bar = total, show, 0, None
        if show:
            try:
                from tqdm import tqdm

                self.bar = tqdm(total=total, unit="tuning", file=sys.stderr)
            except ImportError:
                pass

    def step(self, result: dict[str, Any], started: float) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(last=f"{result['optimiser']} seed {result['seed']}: {result['best']:.5g}")
        elif self.show:
            print(
                f"sweep: {self.done}/{self.total} tunings in {time.perf_counter() - started:.1f} s "
                f"({result['optimiser']} seed {result['seed']}: best {result['best']:.6g})",
                file=sys.stderr,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
