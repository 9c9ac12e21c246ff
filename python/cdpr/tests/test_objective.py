"""Objective: the lanes equal the scalar path; the GIL is released while they run; the
paper's tuning from Python writes tuner-proc's pinned gains."""

import threading

import numpy as np

import cdpr


def candidates(objective, n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(objective.lower, objective.upper, size=(n, objective.dim))


def test_a_batch_in_lanes_scores_each_candidate_as_the_scalar_path_does():
    # Realistic: encoders, the Kalman filter, winches and delay, two realisations each.
    short = cdpr.Config.default().with_setting("simulation.duration-s", "3.0")
    for objective in (cdpr.Objective(cdpr.Config.paper(), 1), cdpr.Objective(short, 1, realisations=2)):
        xs = candidates(objective, 40, seed=3)
        batch = objective.score_batch(xs)
        scalar = np.array([objective.score(x) for x in xs])
        np.testing.assert_array_equal(batch, scalar)
        # Fortran order, or a view with strides: the same candidates, the same scores.
        np.testing.assert_array_equal(objective.score_batch(np.asfortranarray(xs)), batch)


def test_the_scores_do_not_depend_on_the_threads():
    xs = candidates(cdpr.Objective(cdpr.Config.paper(), 2), 24, seed=5)
    one = cdpr.Objective(cdpr.Config.paper(), 2, threads=1).score_batch(xs)
    two = cdpr.Objective(cdpr.Config.paper(), 2, threads=2).score_batch(xs)
    np.testing.assert_array_equal(one, two)


def test_the_candidate_s_gains_and_config_are_the_ones_scored():
    # Disturbed: the phase's case is then the configuration's own run.
    objective = cdpr.Objective(cdpr.Config.paper(), 2, disturbed=True)
    x = np.array([1.5, 2.5, 3.5])
    assert objective.gains(x)["c"] == [1.5, 2.5, 3.5]
    config = objective.config_for(x)
    assert dict(config.gains())["c"] == [1.5, 2.5, 3.5]
    assert cdpr.evaluate(config)["itae"] == objective.score(x)
    # Undisturbed (the paper's tuning), the same gains score the run without the disturbance.
    calm = config.with_setting("disturbance.kind", "none")
    assert cdpr.Objective(cdpr.Config.paper(), 2).score(x) == cdpr.evaluate(calm)["itae"] != objective.score(x)


def test_python_threads_run_while_a_batch_is_scored():
    objective = cdpr.Objective(cdpr.Config.paper(), 1, threads=1)
    xs = candidates(objective, 64, seed=9)
    count = 0
    done = threading.Event()

    def spin():
        nonlocal count
        while not done.is_set():
            count += 1

    other = threading.Thread(target=spin)
    other.start()
    try:
        before = count
        objective.score_batch(xs)
        during = count - before
    finally:
        done.set()
        other.join()
    # With the GIL held for the whole batch the other thread could not count at all.
    assert during > 1000, during


def test_the_paper_s_tuning_of_seed_7_writes_tuner_proc_s_pinned_gains(golden):
    result = cdpr.tune(cdpr.Config.paper(), seed=7)
    pinned = {}
    for line in (golden / "tune-paper-seed-7.toml").read_text().splitlines():
        if "=" in line and not line.lstrip().startswith("#"):
            key, value = line.split("=", 1)
            pinned[key.strip()] = [float(v) for v in value.strip().strip("[]").split(",")]
    assert result["gains"] == pinned
    assert [p["phase"] for p in result["phases"]] == [1, 2]
    assert result["phases"][0]["evaluations"] == 120 * 250


def test_a_progress_callback_sees_every_iteration_and_can_end_the_run():
    objective = cdpr.Objective(cdpr.Config.paper(), 2)
    seen = []
    run = cdpr.optimise(objective, "pso", agents=8, iterations=5, progress=lambda *p: seen.append(p))
    assert [p[0] for p in seen] == [1, 2, 3, 4, 5]
    assert seen[-1][2] == run["best"] and run["evaluations"] == 40
    assert list(run["curve"]) == [p[2] for p in seen]

    class Stop(Exception):
        pass

    calls = []

    def stop(iteration, *_):
        calls.append(iteration)
        if iteration == 2:
            raise Stop

    try:
        cdpr.optimise(objective, "de", agents=8, iterations=50, progress=stop)
    except Stop:
        pass
    else:
        raise AssertionError("the callback's exception was not raised")
    # The run ended there: the callback was not called again.
    assert calls == [1, 2]


def test_a_tuning_of_a_controller_without_fuzzy_gains_carries_phase_1_s_gains_into_phase_2():
    # The PID baseline has no fuzzy gains: tuner-proc tune then starts from the paper's and
    # holds phase 1's result through phase 2, and so does cdpr.tune.
    pid = cdpr.Config.paper().with_setting("controller.kind", "pid")
    result = cdpr.tune(pid, seed=5, agents=4, iterations=2)
    one, two = result["phases"]
    np.testing.assert_array_equal(result["gains"]["c"], two["x"])
    tuned = cdpr.Objective(pid, 1).gains(one["x"])
    for name in ("kp", "ki", "kd", "ko"):
        assert result["gains"][name] == tuned[name]
    # Phase 2's score is of phase 1's gains with its slope.
    phase2 = cdpr.Objective(pid, 2, fixed=tuned)
    assert phase2.score(two["x"]) == two["best"]
    assert result["gains"]["kp"] != cdpr.Config.paper().gains()["kp"]
