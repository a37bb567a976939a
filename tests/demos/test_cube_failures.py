"""scripts/cube_failures.py's classification on a real CubeStack operator episode (full teleop
stack): the demonstration sets blue on red; cut short it is still held or never lifted."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from vihateleop_envs.demos.collect import collect
from vihateleop_envs.demos.format import episode_path, read_episode

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "cube_failures.py"
pytestmark = pytest.mark.slow


def _script():
    spec = importlib.util.spec_from_file_location("cube_failures", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_demonstration_sets_blue_on_red_and_its_beginning_is_not(tmp_path):
    collect("CubeStack", 1, tmp_path / "raw", seed=0, source="operator", progress=False)
    episode = read_episode(episode_path(tmp_path / "raw", 0))
    assert episode.success
    states = episode.arrays["observation.privileged_state"]
    classify = _script().classify
    whole = classify(states, 0.05)
    assert whole["outcome"] == "set_on_red" and whole["first_lifted"] == "blue"
    assert whole["blue_final_offset_mm"] < 8 and whole["closest_low_mm"] < 8
    assert whole["in_hand_offset_mm"] < 5  # the operator takes hold at the faces' centre
    assert classify(states[:40], 0.05)["outcome"] == "never_lifted"
    carried = (states[:, 12] > 0.045).nonzero()[0]
    assert classify(states[: carried[5]], 0.05)["outcome"] == "still_held"
