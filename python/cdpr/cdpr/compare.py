"""The optimisers people use beside the project's: Optuna (TPE, CMA-ES) and Nevergrad (NGOpt,
CMA) driven by ask/tell in batches, each batch scored in the SIMD lanes
(``Objective.score_batch``), next to the Dragonfly Algorithm, particle swarm and differential
evolution (``cdpr.optimise``). Budgets are counted in candidates (a candidate's score is
``Objective.episodes_per_candidate`` episodes), the same for every optimiser.

    from cdpr import Config, Objective, compare
    run = compare.minimise(Objective(Config.paper(), 1, threads=1), "optuna-tpe", budget=1200, batch=30, seed=3)
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from . import Objective, optimise

#: The optimisers ``minimise`` knows: the project's own, then Optuna's and Nevergrad's.
OPTIMISERS = ("da", "pso", "de", "optuna-tpe", "optuna-cmaes", "ng-ngopt", "ng-cma")


def minimise(objective: Objective, optimiser: str, *, budget: int, batch: int, seed: int) -> dict[str, Any]:
    """Runs ``optimiser`` on ``objective`` for ``budget`` candidates asked ``batch`` at a time
    (the project's optimisers: ``batch`` agents for ``budget // batch`` iterations), seeded with
    ``seed``: ``{"optimiser", "seed", "best", "x", "evaluations", "curve", "seconds"}``, ``curve``
    the best score after each batch."""
    if optimiser not in OPTIMISERS:
        raise ValueError(f"optimiser = {optimiser!r}: must be one of {', '.join(OPTIMISERS)}")
    if budget < batch or batch < 1:
        raise ValueError(f"budget = {budget}, batch = {batch}: the budget must hold at least one batch")
    start = time.perf_counter()
    if optimiser in ("da", "pso", "de"):
        run = optimise(objective, optimiser, agents=batch, iterations=budget // batch, seed=seed)
        best, x, evaluations, curve = run["best"], np.asarray(run["x"]), run["evaluations"], list(run["curve"])
    else:
        ask_tell = _optuna if optimiser.startswith("optuna") else _nevergrad
        best, x, evaluations, curve = ask_tell(objective, optimiser, budget, batch, seed)
    return {
        "optimiser": optimiser,
        "seed": seed,
        "best": float(best),
        "x": [float(v) for v in x],
        "evaluations": int(evaluations),
        "curve": [float(c) for c in curve],
        "seconds": time.perf_counter() - start,
    }


def _optuna(objective, optimiser, budget, batch, seed):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = (
        optuna.samplers.TPESampler(seed=seed)
        if optimiser == "optuna-tpe"
        else optuna.samplers.CmaEsSampler(seed=seed)
    )
    study = optuna.create_study(sampler=sampler)
    names, lower, upper = objective.names, objective.lower, objective.upper

    def ask(n):
        trials = [study.ask() for _ in range(n)]
        return trials, [[t.suggest_float(k, lo, hi) for k, lo, hi in zip(names, lower, upper)] for t in trials]

    return _in_batches(objective, budget, batch, ask, study.tell)


def _nevergrad(objective, optimiser, budget, batch, seed):
    import nevergrad as ng

    param = ng.p.Array(shape=(objective.dim,), lower=objective.lower, upper=objective.upper)
    param.random_state = np.random.RandomState(seed)
    family = ng.optimizers.NGOpt if optimiser == "ng-ngopt" else ng.optimizers.CMA
    opt = family(parametrization=param, budget=budget, num_workers=batch)

    def ask(n):
        asked = [opt.ask() for _ in range(n)]
        return asked, [a.value for a in asked]

    return _in_batches(objective, budget, batch, ask, opt.tell)


def _in_batches(objective, budget, batch, ask, tell):
    """Ask/tell for ``budget`` candidates, ``batch`` at a time, each batch scored in the lanes:
    ``ask(n) -> (handles, candidates)``, ``tell(handle, score)``. The best seen, its candidate,
    the candidates told and the best after each batch."""
    curve, best, best_x, told = [], np.inf, None, 0
    while told + batch <= budget:
        handles, candidates = ask(batch)
        xs = np.array(candidates, dtype=np.float64)
        scores = objective.score_batch(xs)
        for handle, score in zip(handles, scores):
            tell(handle, float(score))
        told += batch
        i = int(np.argmin(scores))
        if scores[i] < best:
            best, best_x = float(scores[i]), xs[i]
        curve.append(best)
    return best, best_x, told, curve
