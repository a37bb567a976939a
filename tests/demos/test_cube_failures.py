"""scripts/cube_failures.py's classification on a real CubeStack operator episode (full teleop
stack): the demonstration sets blue on red; cut short it is still held or never lifted; with
destinations its whole carry anchors to red; a run's open-loop error by phase of the place."""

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
    assert whole["blue_approaches"] == 1  # taken at once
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
    yellow_carry = summary["yellow_carry_anchor"]["in_order_held_3d"]  # yellow over the tower: anchored on blue, in 3D
    assert yellow_carry.get("blue", 0) >= 0.95 * int(script.carried(p["pinch"], p["yellow"]).sum())
    between = summary["blue_set_to_yellow_lift_anchor"]
    assert between["in_order_held_3d"].get("yellow", 0) > between["in_order"].get("yellow", 0)  # no longer red while the hand rises
    blue_anchor = summary["yellow_release_anchor_error"]  # blue under yellow as yellow is let go, latched since it was set
    assert blue_anchor["episodes"] == 1 and np.linalg.norm(blue_anchor["latched_mean_mm"]) < 20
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

    yellow = script.classify_yellow
    assert yellow(states[: carried[5]], 0.05) is None  # blue not yet set on red
    stage = yellow(states, 0.05, anchors)
    assert stage["yellow_outcome"] == "yellow_on_blue" and stage["yellow_final_offset_mm"] < 8
    assert abs(stage["yellow_release_height_mm"]) < 5 and stage["yellow_release_offset_mm"] < 8
    assert stage["blue_set_s"] < stage["yellow_lift_s"] and stage["yellow_reach_mm"] < 30
    assert stage["yellow_approaches"] == 1
    assert stage["yellow_anchor"]["carry"] == {"red": int(script.carried(p["pinch"], p["yellow"]).sum())}
    t_lift = round(stage["yellow_lift_s"] / 0.05)
    assert yellow(states[:t_lift], 0.05)["yellow_outcome"] == "yellow_never_lifted"
    assert yellow(states[: t_lift + 5], 0.05)["yellow_outcome"] == "yellow_still_held"
    toppled = states.copy()
    toppled[t_lift - 5:, 10] += 0.05  # blue pushed off red before yellow is taken
    assert yellow(toppled, 0.05)["yellow_outcome"] == "tower_knocked"
    missed = states.copy()
    missed[-5:, 17] += 0.03  # yellow off blue at the end, the tower standing
    assert yellow(missed, 0.05)["yellow_outcome"] == "yellow_off_target"


def test_grasps_tried_again_count_as_more_approaches(tmp_path):
    collect("CubeStack", 1, tmp_path / "raw", seed=0, source="operator", progress=False, grasp_miss_share=1.0)
    episode = read_episode(episode_path(tmp_path / "raw", 0))
    assert episode.success  # both first pinches closed over their cube, the second ones took hold
    states = episode.arrays["observation.privileged_state"]
    script = _script()
    assert script.classify(states, 0.05)["blue_approaches"] == 2
    assert script.classify_yellow(states, 0.05)["yellow_approaches"] == 2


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


def test_the_open_loop_error_by_phase_is_in_metres_with_or_without_the_compander(tmp_path):
    import yaml

    from vihateleop_envs.tasks.cube_stack import COLOURS, CUBES
    from vihateleop_policy.training import TrainConfig, Trainer

    collect("CubeStack", 1, tmp_path / "raw", seed=0, source="operator", progress=False)
    convert(tmp_path / "raw", tmp_path / "data", progress=False)
    tiny = dict(point_encoder_dims=[16], point_feature_dim=16, state_feature_dim=8, down_dims=[16, 32], kernel_size=3, n_groups=4,
                diffusion_step_embed_dim=16, num_visual_points=64, action_space="flange", flange_state_arm_joints=False,
                point_colour=True, scene_context=True, n_obs_steps=1, horizon=8, n_action_steps=4, object_anchor_offsets=True,
                object_anchor_place_on=[-1, 0, 1], object_anchor_colours=[list(COLOURS[name][:3]) for name in CUBES])  # fmt: skip
    script, results = _script(), {}
    for name, extra in (("linear", {}), ("companded", {"object_anchor_compand_m": 0.05})):
        config = tmp_path / f"{name}.yaml"
        config.write_text(yaml.safe_dump({"policy": tiny | extra}))
        Trainer(tmp_path / "data", tmp_path / name, "vision", tiny | extra, TrainConfig(steps=2, batch_size=8, checkpoint_every=2), "cpu").run(
            progress=False)
        results[name] = script.open_loop_by_phase(tmp_path / name, tmp_path / "data", config, frames=40)["open_loop_mm"]
    for name, phases in results.items():
        assert set(phases) == set(script.OPEN_LOOP_PHASES) and all(p["frames"] > 0 for p in phases.values()), name
        assert all(np.isfinite(p["mean_xyz"]).all() for p in phases.values()), name
        still = phases["set_down"]["hold_still_mean_xyz"]
        assert still[2] > 3 * max(still[:2])  # setting down moves the hand down, not sideways
    for phase in script.OPEN_LOOP_PHASES:  # holding still is the data's own motion: the same millimetres either way
        np.testing.assert_allclose(results["companded"][phase]["hold_still_mean_xyz"], results["linear"][phase]["hold_still_mean_xyz"], atol=0.11)
