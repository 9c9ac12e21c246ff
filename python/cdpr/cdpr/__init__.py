"""cdpr-rig's model and tuner from Python.

The same Rust code as ``tuner-proc`` (the extension ``cdpr._cdpr``), so the same bits:

- ``Config``: a configuration (``Config.default()``, ``Config.paper()``, ``Config.load(path)``,
  ``Config.from_toml(text)``, ``.with_setting("plant.mass-kg", "1.2")``, ``.with_gains({...})``);
- ``evaluate(config)``: one episode, the dict ``tuner-proc evaluate --json`` prints;
- ``Episode(config)``: an episode stepped from Python, its traces as NumPy arrays;
- ``Objective(config, phase)``: a tuning phase's bounds and scores, a batch of candidates
  (an (n, dim) NumPy array) scored in SIMD lanes with the GIL released;
- ``optimise(objective, "da" | "pso" | "de", ...)`` and ``tune(config, seed=...)``: the
  project's optimisers, and the paper's two-phase tuning as ``tuner-proc tune`` runs it.

``cdpr.compare`` puts Optuna and Nevergrad beside them; ``cdpr.sweep`` runs studies on any
executor (Ray for a cluster). A bad key or value raises ``ConfigError`` (a ``ValueError``)
naming it.
"""

from __future__ import annotations

import os
from typing import Any, Callable

from . import _cdpr
from ._cdpr import LANES, Config, ConfigError, Objective, phase_seed

__all__ = [
    "LANES",
    "Config",
    "ConfigError",
    "Episode",
    "Objective",
    "evaluate",
    "optimise",
    "phase_seed",
    "tune",
]

ConfigLike = Config | str | os.PathLike | None


def _config(config: ConfigLike) -> Config | str | os.PathLike:
    """A ``config`` argument for the extension: ``None`` is the built-in defaults."""
    return Config.default() if config is None else config


def evaluate(config: ConfigLike = None, gains: str | os.PathLike | None = None) -> dict[str, Any]:
    """One episode of ``config`` (a ``Config``, a path, or TOML text; ``None``: the defaults)
    with the gains file ``gains`` over it: the dict that ``tuner-proc evaluate --json`` prints,
    equal to it to the last bit."""
    return _cdpr.evaluate(_config(config), gains)


class Episode:
    """An episode stepped from Python.

    ``step(n)`` runs up to n steps (returns how many ran), ``run()`` the rest and returns the
    outcome dict (``evaluate``'s), ``outcome()`` the books so far, ``traces()`` the time series
    of the steps run as NumPy arrays (``t_s`` (n,), ``desired_m``, ``position_m``, ``error_m``,
    ``force_n`` (n, 3), ``tensions_n`` (n, 4)), with ``record=True`` (the default).
    """

    def __init__(self, config: ConfigLike = None, gains: str | os.PathLike | None = None, record: bool = True):
        self._episode = _cdpr.Episode(_config(config), gains, record)

    def step(self, n: int = 1) -> int:
        return self._episode.step(n)

    def run(self) -> dict[str, Any]:
        return self._episode.run()

    def outcome(self) -> dict[str, Any]:
        return self._episode.outcome()

    def traces(self) -> dict[str, Any]:
        return self._episode.traces()

    @property
    def steps_run(self) -> int:
        return self._episode.steps_run

    @property
    def steps(self) -> int:
        return self._episode.steps

    @property
    def dt_s(self) -> float:
        return self._episode.dt_s

    @property
    def done(self) -> bool:
        return self._episode.done

    def __repr__(self) -> str:
        return f"Episode({self.steps_run}/{self.steps} steps of {self.dt_s} s)"


def optimise(
    objective: Objective,
    optimiser: str = "da",
    *,
    agents: int,
    iterations: int,
    seed: int = 1,
    variant: str = "faithful",
    full_runs: bool = False,
    progress: Callable[[int, int, float, int], None] | bool | None = None,
) -> dict[str, Any]:
    """One of the project's optimisers ("da", "pso", "de") on ``objective``, ``agents`` x
    ``iterations`` candidates: ``{"best", "x", "evaluations", "curve", "cut_short"}``.
    ``progress``: a callable ``(iteration, iterations, best, evaluations)``, or ``True`` for a
    progress bar on standard error."""
    callback = _progress_bar(f"{optimiser} phase {objective.phase}", iterations) if progress is True else progress
    try:
        return _cdpr.optimise(
            objective,
            optimiser,
            agents=agents,
            iterations=iterations,
            seed=seed,
            variant=variant,
            full_runs=full_runs,
            progress=callback or None,
        )
    finally:
        if progress is True and callback is not None:
            callback.close()


# The paper's budget per phase (agents, iterations): 120 x 250 for the twelve gains, 30 x 50 for c.
PAPER_BUDGET = {1: (120, 250), 2: (30, 50)}


def tune(
    config: ConfigLike = None,
    *,
    seed: int = 1,
    phases: tuple[int, ...] = (1, 2),
    agents: int | None = None,
    iterations: int | None = None,
    variant: str = "faithful",
    full_runs: bool = False,
    progress: bool = False,
    **objective_settings: Any,
) -> dict[str, Any]:
    """The paper's tuning as ``tuner-proc tune --seed SEED`` runs it: the Dragonfly Algorithm
    on phase 1 (the twelve fuzzy PID gains), then phase 2 (the slope c) with phase 1's gains
    fixed, each phase's seed derived from ``seed`` (``phase_seed``) and the paper's budget
    unless ``agents``/``iterations`` say otherwise. ``objective_settings`` are ``Objective``'s
    (``disturbed``, ``metric``, ``realisations``, the penalties, ``threads``). Returns
    ``{"gains", "config", "phases": [{"phase", "best", "x", "evaluations", "cut_short", "curve"}]}``;
    ``config`` is the configuration with the tuned gains."""
    current = Config.of(_config(config))
    fixed = None
    runs = []
    for i, phase in enumerate(phases):
        # Each phase holds the gains the last one tuned (tuner-proc tune's `gains`), also where
        # the configuration's controller has no fuzzy gains of its own (the PID baseline).
        objective = Objective(current, phase, fixed=fixed, **objective_settings)
        a, t = PAPER_BUDGET[phase]
        run = optimise(
            objective,
            "da",
            agents=a if agents is None else agents,
            iterations=t if iterations is None else iterations,
            seed=phase_seed(seed, i),
            variant=variant,
            full_runs=full_runs,
            progress=progress,
        )
        fixed = objective.gains(run["x"])
        runs.append({"phase": phase, **{k: run[k] for k in ("best", "x", "evaluations", "cut_short", "curve")}})
    gains = fixed if fixed is not None else current.gains()
    return {"gains": dict(gains), "config": current.with_gains(gains), "phases": runs}


class _progress_bar:
    """A progress callback drawing a bar on standard error (tqdm where installed, else a line
    per tenth)."""

    def __init__(self, label: str, total: int):
        self.label, self.total, self.bar = label, total, None
        try:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=label, unit="it", leave=False)
        except ImportError:
            pass

    def __call__(self, iteration: int, iterations: int, best: float, evaluations: int) -> None:
        if self.bar is not None:
            self.bar.update(iteration - self.bar.n)
            self.bar.set_postfix(best=f"{best:.5g}", evaluations=evaluations)
        elif iteration == iterations or iteration % max(1, iterations // 10) == 0:
            import sys

            print(f"{self.label}: iteration {iteration}/{iterations}, best {best:.6g}", file=sys.stderr)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
