"""scripts/cube_failures.py's classification on a real CubeStack operator episode (full teleop
stack): the demonstration sets blue on red; cut short it is still held or never lifted; with
destinations its whole carry anchors to red."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from vihateleop_envs.demos.collect import collect
from vihateleop_envs.demos.convert import convert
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
    script = _script()
    classify = script.classify
    whole = classify(states, 0.05)
    assert whole["outcome"] == "set_on_red" and whole["first_lifted"] == "blue"
    assert whole["blue_final_offset_mm"] < 8 and whole["closest_low_mm"] < 8
    assert whole["in_hand_offset_mm"] < 5  # the operator takes hold at the faces' centre
    start_to_red_mm = np.linalg.norm(states[0, 3:5] - states[0, 10:12]) * 1e3  # red's and blue's starts
    assert whole["release_offset_mm"] < 8 and abs(whole["release_height_mm"]) < 5  # set down on red
    assert whole["carry_mm"] == pytest.approx(start_to_red_mm, abs=8)
    p = script.positions(states)
    carry_steps = int(script.carried(p["pinch"], p["blue"]).sum())
    anchors = ["yellow"] * 10 + ["red"] * (len(states) - 10)  # yellow before the lift only
    assert carry_steps > 20 and classify(states, 0.05, anchors)["carry_anchor"] == {"red": carry_steps}
    convert(tmp_path / "raw", tmp_path / "data", progress=False)
    summary = script.demo_carry_anchors(tmp_path / "data")
    demos = summary["carry_anchor"]  # from the point clouds, as at training
    assert sum(demos["nearest"].values()) == sum(demos["place_on"].values()) == carry_steps
    assert demos["place_on"] == {"red": carry_steps}
    over_red = script.demo_in_hand_offsets(tmp_path / "data")["over_red_height_mm"]["max"]
    assert 50 < over_red < 75  # the operator brings blue 6 cm over its target, then lowers it
    error = summary["release_anchor_error"]  # blue over red hides most of it
    assert error["episodes"] == 1 and error["red_points_release"]["median"] < 0.5 * error["red_points_start"]["median"]
    knocked = states.copy()
    knocked[-5:, 10] += 0.05  # blue pushed 5 cm off red after it was set down
    assert classify(knocked, 0.05)["outcome"] == "knocked_off"
    assert classify(states[:40], 0.05)["outcome"] == "never_lifted"
    carried = (states[:, 12] > 0.045).nonzero()[0]
    assert classify(states[: carried[5]], 0.05)["outcome"] == "still_held"


def test_the_operator_touches_blue_at_the_pinch_centre_and_a_shift_across_the_axis_reads_as_one():
    import gymnasium as gym

    import vihateleop_envs

    script = _script()
    env = gym.make(vihateleop_envs.env_id("CubeStack"))
    frames, success = script.operator_episode(env, 0)
    dt_s = float(env.unwrapped.control_dt_s)
    env.close()
    assert success
    taken = script.grasp(frames, dt_s)
    assert taken["touched"] and 1.0 < taken["touch_s"] < 15.0
    assert abs(taken["touch_along_mm"]) < 4 and abs(taken["touch_across_mm"]) < 4
    assert abs(taken["lift_across_mm"]) < 4 and taken["touch_aperture_mm"] > 40  # open hand at first touch

    t = round(taken["touch_s"] / dt_s) - 1
    axis = (frames[t, 3:5] - frames[t, 0:2]) / np.linalg.norm(frames[t, 3:5] - frames[t, 0:2])
    shifted = frames.copy()
    shifted[:, 6:8] += 0.010 * np.array([-axis[1], axis[0]])  # blue 10 mm across the pinch axis
    moved = script.grasp(shifted, dt_s)
    assert moved["touch_across_mm"] == pytest.approx(taken["touch_across_mm"] + 10.0, abs=0.15)
    assert moved["touch_along_mm"] == pytest.approx(taken["touch_along_mm"], abs=0.15)
    assert not script.grasp(np.zeros((5, 10)), dt_s)["touched"]
    assert taken["descent_mm"]["80"] > taken["descent_mm"]["25"]  # the operator corrects on the way down
    assert taken["descent_mm"]["25"] < 4
