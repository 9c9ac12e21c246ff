"""cdpr.evaluate and cdpr.Episode against tuner-proc's pinned output, bit for bit."""

import json
import math
import struct

import numpy as np
import pytest

import cdpr


def bits(value):
    """Every float of a JSON value as its 64 bits, for a comparison without tolerance."""
    if isinstance(value, float):
        return ("f", struct.pack("<d", value))
    if isinstance(value, dict):
        return {k: bits(v) for k, v in value.items()}
    if isinstance(value, list):
        return [bits(v) for v in value]
    return value


@pytest.mark.parametrize(
    "name, config",
    [("evaluate-paper.json", cdpr.Config.paper), ("evaluate-defaults.json", cdpr.Config.default)],
)
def test_evaluate_equals_tuner_proc_evaluate_json_to_the_last_bit(golden, name, config):
    pinned = json.loads((golden / name).read_text())
    got = cdpr.evaluate(config())
    assert bits(got) == bits(pinned)


def test_a_config_given_as_toml_text_or_a_path_is_the_same_config(tmp_path):
    text = cdpr.Config.paper().to_toml()
    path = tmp_path / "paper.toml"
    path.write_text(text)
    by_object = cdpr.evaluate(cdpr.Config.paper())
    assert bits(cdpr.evaluate(text)) == bits(by_object)
    assert bits(cdpr.evaluate(str(path))) == bits(by_object)
    assert bits(cdpr.evaluate(path)) == bits(by_object)


def test_a_stepped_episode_ends_where_evaluate_ends_and_its_traces_are_its_steps():
    config = cdpr.Config.paper().with_setting("simulation.duration-s", "2.0")
    whole = cdpr.evaluate(config)
    episode = cdpr.Episode(config)
    assert episode.steps == 2000 and episode.steps_run == 0 and not episode.done
    ran = [episode.step(n) for n in (1, 10, 489, 700)]
    assert ran == [1, 10, 489, 700] and episode.steps_run == 1200
    mid = episode.outcome()
    assert mid["steps"] == 1200
    assert bits(episode.run()) == bits(whole)
    assert episode.done and episode.step(5) == 0
    t = episode.traces()
    assert t["t_s"].shape == (2000,)
    assert t["position_m"].shape == (2000, 3) and t["tensions_n"].shape == (2000, 4)
    np.testing.assert_array_equal(t["t_s"], np.arange(2000) * 0.001)
    # The error is the path's position less the platform's.
    np.testing.assert_array_equal(t["error_m"], t["desired_m"] - t["position_m"])
    # The largest error the traces hold is the run's MAE.
    assert np.linalg.norm(t["error_m"], axis=1).max() == whole["mae_m"]


def test_an_episode_without_a_record_keeps_no_traces():
    episode = cdpr.Episode(cdpr.Config.paper(), record=False)
    episode.step(10)
    with pytest.raises(RuntimeError, match="record=True"):
        episode.traces()


def test_a_diverging_run_says_why():
    config = cdpr.Config.paper().with_setting("simulation.divergence-limit-m", "0.001")
    out = cdpr.evaluate(config)
    assert out["diverged"].startswith("error ") and "divergence limit" in out["diverged"]
    assert out["steps"] < config.steps
    assert math.isfinite(out["itae"])
