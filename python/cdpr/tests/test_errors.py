"""Bad input raises ConfigError (a ValueError) naming the key or the value."""

import numpy as np
import pytest

import cdpr


def test_an_unknown_key_is_named():
    with pytest.raises(cdpr.ConfigError, match="mass-kgg"):
        cdpr.evaluate("[plant]\nmass-kgg = 1.0\n")
    with pytest.raises(cdpr.ConfigError, match="mass-kgg"):
        cdpr.Config.paper().with_setting("plant.mass-kgg", "1.0")


def test_a_bad_value_is_named_with_its_key():
    with pytest.raises(cdpr.ConfigError, match=r"plant\.mass-kg = -1: must be positive"):
        cdpr.evaluate("[plant]\nmass-kg = -1\n")
    with pytest.raises(cdpr.ConfigError, match=r"kp\[0\] = -1"):
        cdpr.Config.paper().with_gains({"kp": [-1.0, 1.0, 1.0]})
    with pytest.raises(cdpr.ConfigError, match="gains.kq"):
        cdpr.Config.paper().with_gains({"kq": [1.0, 1.0, 1.0]})
    with pytest.raises(cdpr.ConfigError, match="gains.kp"):
        cdpr.Config.paper().with_gains({"kp": [1.0, 1.0]})


def test_a_missing_file_is_named(tmp_path):
    missing = tmp_path / "nowhere.toml"
    with pytest.raises(cdpr.ConfigError, match="nowhere.toml"):
        cdpr.evaluate(missing)
    with pytest.raises(cdpr.ConfigError, match="nowhere.toml"):
        cdpr.evaluate(str(missing))


def test_a_config_of_another_type_is_refused():
    with pytest.raises(cdpr.ConfigError, match="config = 42"):
        cdpr.evaluate(42)


def test_objective_settings_are_checked_by_name():
    paper = cdpr.Config.paper()
    with pytest.raises(cdpr.ConfigError, match="phase = 3"):
        cdpr.Objective(paper, 3)
    with pytest.raises(cdpr.ConfigError, match='metric = "itea"'):
        cdpr.Objective(paper, 1, metric="itea")
    with pytest.raises(cdpr.ConfigError, match="activity_penalty = -1"):
        cdpr.Objective(paper, 1, activity_penalty=-1.0)
    with pytest.raises(cdpr.ConfigError, match="threads = 0"):
        cdpr.Objective(paper, 1, threads=0)
    objective = cdpr.Objective(paper, 2)
    with pytest.raises(cdpr.ConfigError, match='optimiser = "cma"'):
        cdpr.optimise(objective, "cma", agents=2, iterations=1)
    with pytest.raises(cdpr.ConfigError, match="agents = 0"):
        cdpr.optimise(objective, agents=0, iterations=1)
    # DE/rand/1 needs three other agents for each.
    with pytest.raises(cdpr.ConfigError, match="agents = 3: de needs at least 4"):
        cdpr.optimise(objective, "de", agents=3, iterations=2)
    with pytest.raises(cdpr.ConfigError, match="at most"):
        cdpr.optimise(objective, "pso", agents=1, iterations=2**61)
    with pytest.raises(cdpr.ConfigError, match="seed = -1"):
        cdpr.optimise(objective, agents=2, iterations=1, seed=-1)
    with pytest.raises(cdpr.ConfigError, match="phase = 256"):
        cdpr.Objective(paper, 256)
    with pytest.raises(cdpr.ConfigError, match="realisations = -1"):
        cdpr.Objective(paper, 1, realisations=-1)
    with pytest.raises(cdpr.ConfigError, match="gains.kq"):
        cdpr.Objective(paper, 2, fixed={"kq": [1.0, 1.0, 1.0]})


def test_candidates_of_the_wrong_shape_are_refused_with_the_shape_wanted():
    objective = cdpr.Objective(cdpr.Config.paper(), 1)
    with pytest.raises(ValueError, match=r"has 12 values .*not 3"):
        objective.score([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"shape \[4, 3\]: phase 1 takes \(n, 12\)"):
        objective.score_batch(np.ones((4, 3)))
    with pytest.raises(ValueError, match="float64"):
        objective.score_batch(np.ones((4, 12), dtype=np.float32))
