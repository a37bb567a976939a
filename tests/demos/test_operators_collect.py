"""Operator collection through the full teleoperation stack (real physics, real files): valid
episodes carrying the operator inputs and the haptic duties, replayable, with and without haptics."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import vihateleop_envs
from vihateleop_envs.demos import collect as collect_mod
from vihateleop_envs.demos import recording
from vihateleop_envs.demos.collect import collect
from vihateleop_envs.demos.format import episode_path, read_episode
from vihateleop_envs.demos.operators import session_config
from vihateleop_envs.demos.perturbation import PerturbationConfig
from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.frames import Pose
from vihateleop_envs.teleop.inputs import HandInput, OperatorFrame, ReplayInput
from vihateleop_envs.teleop.keypoints import to_hand_frame
from vihateleop_envs.teleop.session import TeleopSession

CAP = {"steps": 40}


@pytest.fixture(scope="module")
def capped():
    """Episodes capped at CAP["steps"] control steps; envs and sessions private to this module."""
    patch = pytest.MonkeyPatch()
    patch.setattr(recording, "_worker_envs", {})
    patch.setattr(recording, "_worker_sessions", {})
    original = recording.worker_env

    def capped_env(task, render):
        env = original(task, render)
        env.max_episode_steps = CAP["steps"]
        return env

    patch.setattr(recording, "worker_env", capped_env)
    yield CAP
    patch.undo()


@pytest.mark.slow
@pytest.mark.parametrize("task", sorted(vihateleop_envs.TASKS))
def test_a_short_operator_collection_records_valid_teleop_episodes(tmp_path, capped, task):
    capped["steps"] = 40
    summary = collect(task, 1, tmp_path, seed=0, source="operator", haptics=True, progress=False)
    assert summary["haptics"] is True and summary["parallel"] == "on" and summary["failure_reasons"] == {"time_limit": 1}
    episode = read_episode(episode_path(tmp_path, 0))
    meta, arrays = episode.meta, episode.arrays
    n_arms = 2 if task == "BimanualHandover" else 1
    T = episode.n_steps
    assert T == 40 and meta["source"] == "operator" and meta["truncation_reason"] == "time_limit"
    config = meta["source_config"]
    assert config["operator"].endswith("Operator") and config["haptics"] is True and config["parallel"] is True
    assert config["config"]["visual_delay_s"] == pytest.approx(0.15) and "speed_factor" in config["draws"]
    # the operator's inputs, as a tracker and a hand camera would have sent them
    wrist = arrays["operator.wrist_pose"]
    assert wrist.shape == (T, n_arms, 7)
    np.testing.assert_allclose(np.linalg.norm(wrist[..., 3:], axis=-1), 1.0, atol=1e-5)
    keypoints = arrays["operator.keypoints"]
    assert keypoints.shape == (T, n_arms, 21, 3) and arrays["operator.engaged"].shape == (T, n_arms)
    assert arrays["operator.engaged"].all()
    np.testing.assert_allclose(keypoints[:, :, 0], wrist[..., :3], atol=6e-3)  # the wrist keypoint rides on the tracker (1 mm hand jitter)
    for k in (0, T - 1):
        for arm in range(n_arms):
            H = to_hand_frame(keypoints[k, arm])
            assert 0.09 < H[9, 2] < 0.11  # an adult palm: wrist to middle MCP about 97 mm
    # the operator moved the robot within these 2 s: the right wrist and the right arm moved
    assert np.linalg.norm(wrist[-1, 0, :3] - wrist[0, 0, :3]) > 0.01
    assert np.abs(arrays["observation.agent_pos"][-1, :7] - arrays["observation.agent_pos"][0, :7]).max() > 0.01
    duty = arrays["haptics.duty"]
    assert duty.shape == (T, n_arms, 3) and duty.min() >= 0 and duty.max() <= 255
    assert meta["teleop_stats"]["steps"] == T * n_arms and meta["teleop_stats"]["retarget_failed"] == 0
    assert json.loads((tmp_path / "collection.json").read_text())["haptics"] is True


@pytest.mark.slow
def test_recorded_operator_inputs_replay_to_the_recorded_actions(tmp_path, capped):
    """What is recorded is what drove the robot: the stored wrist poses and keypoints, played
    back through a fresh session on the same seed, give the stored joint targets again."""
    capped["steps"] = 40
    collect("PegInHole", 1, tmp_path, seed=3, source="operator", haptics=True, progress=False)
    episode = read_episode(episode_path(tmp_path, 0))
    wrist, keypoints = episode.arrays["operator.wrist_pose"], episode.arrays["operator.keypoints"]
    frames = [OperatorFrame(k * 0.05, {"right": HandInput(Pose.from_list(wrist[k, 0].astype(float)), keypoints[k, 0].astype(float), True)})
              for k in range(episode.n_steps)]  # fmt: skip
    env = gym.make(vihateleop_envs.env_id("PegInHole"))
    actions = []
    session = TeleopSession(env, ReplayInput(frames, fps=20.0), session_config(True),
                            recorder=lambda observation, action, frame, duties, info: actions.append(np.array(action)))  # fmt: skip
    session.reset(seed=3)
    for _ in range(episode.n_steps):
        session.step()
    env.close()
    np.testing.assert_allclose(np.array(actions), episode.arrays["action"], atol=2e-3)


def _contact_events(meta) -> set[str]:
    return {e["event"] for e in meta["operator_events"] if e["event"].startswith(("contact", "no_contact"))}


@pytest.mark.slow
def test_haptics_on_the_operator_feels_contact_off_it_sees_it(tmp_path, capped):
    """One operator, two conditions: with haptics it stops closing on a felt contact, without
    it on a seen one; the session computes and records the duties either way, and until the
    hand closes the two operators act the same."""
    capped["steps"] = 170  # past the closing on the egg
    on = collect("EggTransfer", 1, tmp_path / "on", seed=0, source="operator", haptics=True, progress=False)
    off = collect("EggTransfer", 1, tmp_path / "off", seed=0, source="operator", haptics=False, progress=False)
    assert on["haptics"] is True and off["haptics"] is False
    a, b = read_episode(episode_path(tmp_path / "on", 0)), read_episode(episode_path(tmp_path / "off", 0))
    assert _contact_events(a.meta) == {"contact_felt"} and _contact_events(b.meta) == {"contact_seen"}
    assert a.meta["source_config"]["haptics"] is True and b.meta["source_config"]["haptics"] is False
    assert a.meta["source_config"]["config"] == b.meta["source_config"]["config"]
    assert a.meta["source_config"]["draws"] == b.meta["source_config"]["draws"]
    for episode in (a, b):
        assert episode.arrays["haptics.duty"].max() > 25  # the egg was touched, and the duties recorded
    np.testing.assert_array_equal(a.arrays["operator.wrist_pose"][:60], b.arrays["operator.wrist_pose"][:60])
    np.testing.assert_array_equal(a.arrays["action"][:60], b.arrays["action"][:60])


@pytest.mark.slow
def test_operator_demos_convert_to_a_lerobot_dataset_with_their_inputs(tmp_path, capped):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from vihateleop_envs.demos.convert import convert
    from vihateleop_envs.demos.dataset_check import check

    collect("EggTransfer", 2, tmp_path / "raw", source="operator", progress=False)
    convert(tmp_path / "raw", tmp_path / "data", progress=False)
    assert check(tmp_path / "data")["ok"]
    dataset = LeRobotDataset("local/egg", root=tmp_path / "data", video_backend="pyav")
    assert dataset.meta.features["operator.engaged"]["shape"] == (1,)
    columns = dataset.hf_dataset.with_format("numpy")[:]
    for e in range(2):
        raw = read_episode(episode_path(tmp_path / "raw", e)).arrays
        rows = columns["episode_index"] == e
        np.testing.assert_array_equal(np.ravel(columns["operator.engaged"][rows]), raw["operator.engaged"].ravel())
        np.testing.assert_array_equal(columns["operator.keypoints"][rows], raw["operator.keypoints"])
        np.testing.assert_array_equal(columns["operator.wrist_pose"][rows], raw["operator.wrist_pose"])
        np.testing.assert_array_equal(columns["haptics.duty"][rows], raw["haptics.duty"])


@pytest.mark.slow
def test_cli_operator_source_and_its_settings(tmp_path, capped, capsys):
    capped["steps"] = 20
    code = collect_mod.main(["--task", "ChipGrasp", "--episodes", "1", "--out", str(tmp_path / "x"), "--source", "operator",
                             "--haptics", "off", "--parallel", "task", "--workers", "1"])  # fmt: skip
    assert code == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["source"] == "operator" and printed["haptics"] is False and printed["parallel"] == "task"
    meta = read_episode(episode_path(tmp_path / "x", 0)).meta
    assert meta["source_config"]["parallel_rule"] == "task" and meta["source_config"]["parallel"] is True  # ChipGrasp pinches
    # resuming with another condition is refused; expert collections take no operator settings
    with pytest.raises(ConfigError, match="haptics: False -> True"):
        collect("ChipGrasp", 1, tmp_path / "x", seed=0, source="operator", haptics=True, parallel="task", progress=False)
    assert collect_mod.main(["--task", "ChipGrasp", "--episodes", "1", "--out", str(tmp_path / "y"), "--haptics", "on"]) == 2
    with pytest.raises(ConfigError, match="parallel must be one of"):
        collect("ChipGrasp", 1, tmp_path / "z", source="operator", parallel="sometimes", progress=False)


@pytest.mark.slow
def test_a_perturbed_collection_keeps_the_commanded_labels(tmp_path, capped):
    capped["steps"] = 60  # 3 s: the reach, before the operator's first look-and-correct (about 4 s in)
    sigma = 0.003
    plain = collect("CubeStack", 1, tmp_path / "plain", seed=0, source="operator", progress=False)
    noisy = collect("CubeStack", 1, tmp_path / "noisy", seed=0, source="operator", progress=False,
                    perturbation=PerturbationConfig(sigma, 0.5))  # fmt: skip
    assert "perturbation" not in plain and noisy["perturbation"] == {"sigma_rad": sigma, "tau_s": 0.5}
    a, b = read_episode(episode_path(tmp_path / "plain", 0)), read_episode(episode_path(tmp_path / "noisy", 0))
    assert "action.executed" not in a.arrays and "perturbation" not in a.meta["source_config"]
    assert b.meta["source_config"]["perturbation"] == {"sigma_rad": sigma, "tau_s": 0.5}
    # the labels are what the operator commanded, and until it looks and corrects it commands the same
    np.testing.assert_array_equal(a.arrays["action"], b.arrays["action"])
    np.testing.assert_array_equal(a.arrays["operator.wrist_pose"], b.arrays["operator.wrist_pose"])
    offset = b.arrays["action.executed"] - b.arrays["action"]
    assert np.all(offset[:, 7:] == 0.0)
    assert 0.3 * sigma < np.sqrt(np.mean(offset[:, :7] ** 2)) < 1.5 * sigma
    # the robot went where it was sent: its arm joints left the unperturbed path
    arm_gap = np.abs(a.arrays["observation.agent_pos"][-1, :7] - b.arrays["observation.agent_pos"][-1, :7]).max()
    assert arm_gap > 0.3 * sigma
    # resuming with other noise is refused; the expert takes none; the CLI passes it on
    with pytest.raises(ConfigError, match="perturbation"):
        collect("CubeStack", 1, tmp_path / "noisy", seed=0, source="operator", progress=False,
                perturbation=PerturbationConfig(2 * sigma, 0.5))  # fmt: skip
    with pytest.raises(ConfigError, match="settings of the operator source"):
        collect("CubeStack", 1, tmp_path / "expert", source="expert", progress=False, perturbation=PerturbationConfig(sigma))
    assert collect_mod.main(["--task", "CubeStack", "--episodes", "1", "--out", str(tmp_path / "noisy"), "--source", "operator",
                             "--perturb-mrad", "3", "--workers", "1"]) == 0  # fmt: skip
    assert json.loads((tmp_path / "noisy" / "collection.json").read_text())["perturbation"]["sigma_rad"] == sigma


@pytest.mark.slow
def test_a_grasp_spread_puts_the_held_cube_off_the_pinch_centre(tmp_path, capped):
    capped["steps"] = 240  # 12 s: the blue cube picked and lifted
    summary = collect("CubeStack", 1, tmp_path / "spread", seed=0, source="operator", progress=False, grasp_spread_m=0.01)
    assert summary["grasp_spread_m"] == 0.01
    episode = read_episode(episode_path(tmp_path / "spread", 0))
    assert episode.meta["source_config"]["config"]["grasp_spread_m"] == 0.01
    [event] = [e for e in episode.meta["operator_events"] if e["event"] == "grasp_spread"][-1:]
    assert event["obj"] == "blue_cube" and abs(event["shift_m"]) <= 0.01
    state = episode.arrays["observation.privileged_state"]
    pinch, blue = state[:, 0:3], state[:, 10:13]
    carried = (blue[:, 2] > 0.045) & (np.linalg.norm(pinch - blue, axis=1) < 0.04)
    assert carried.sum() > 10
    # the cube sits where the operator took hold: its centre is off the pinch point by the drawn shift
    offset_across = (blue[carried] - pinch[carried]) @ np.asarray(event["across"])
    assert np.median(offset_across) == pytest.approx(-event["shift_m"], abs=0.003)
    with pytest.raises(ConfigError, match="grasp-spread-mm must lie in"):
        collect("CubeStack", 1, tmp_path / "wide", source="operator", progress=False, grasp_spread_m=0.03)
    with pytest.raises(ConfigError, match="settings of the operator source"):
        collect("CubeStack", 1, tmp_path / "expert", source="expert", progress=False, grasp_spread_m=0.01)


@pytest.mark.slow
def test_a_missed_grasp_is_seen_on_the_lift_and_taken_again(tmp_path, capped):
    capped["steps"] = 340  # 17 s: blue missed, taken again and lifted
    summary = collect("CubeStack", 1, tmp_path / "miss", seed=0, source="operator", progress=False, grasp_miss_share=1.0)
    assert summary["grasp_miss_share"] == 1.0
    episode = read_episode(episode_path(tmp_path / "miss", 0))
    events = [e for e in episode.meta["operator_events"] if e["event"] in ("grasp_miss", "grasp_failed", "picked")]
    assert [(e["event"], e["obj"], e.get("attempt")) for e in events][:3] == [
        ("grasp_miss", "blue_cube", None), ("grasp_failed", "blue_cube", 1), ("picked", "blue_cube", 2)]  # fmt: skip
    state = episode.arrays["observation.privileged_state"]
    pinch, blue = state[:, 0:3], state[:, 10:13]
    dt_s = episode.meta["control_dt_s"]
    failed, picked = (int(round(e["t_s"] / dt_s)) for e in events[1:3])
    # the first pinch closed over the cube and rose without it; the second carried it up
    assert blue[:failed, 2].max() < 0.03 and pinch[failed, 2] > blue[failed, 2] + 0.1
    assert blue[picked, 2] > 0.1 and np.linalg.norm(pinch[picked] - blue[picked]) < 0.02
    # converted, the dataset names the mistake: from the misjudged attempt's start to the hand closed over the cube
    from vihateleop_envs.demos.convert import convert
    from vihateleop_envs.demos.dataset_check import dataset_provenance

    convert(tmp_path / "miss", tmp_path / "data", progress=False)
    [[first, last]] = dataset_provenance(tmp_path / "data")["operator_mistakes"]["0"]
    [closed] = [e for e in episode.meta["operator_events"] if e["event"] == "closed" and events[0]["t_s"] <= e["t_s"] <= events[1]["t_s"]]
    assert (first, last) == (int(round(events[0]["t_s"] / dt_s)), int(round(closed["t_s"] / dt_s)))
    assert last < failed and (pinch[first:failed, 2] - blue[first:failed, 2]).min() > 0.035  # closed 40 mm over it, lifted
    assert (pinch[failed:picked, 2] - blue[failed:picked, 2]).min() < 0.01  # the recovery takes hold at its centre
    with pytest.raises(ConfigError, match="grasp-miss-share must lie in"):
        collect("CubeStack", 1, tmp_path / "many", source="operator", progress=False, grasp_miss_share=1.5)
    with pytest.raises(ConfigError, match="settings of the operator source"):
        collect("CubeStack", 1, tmp_path / "expert", source="expert", progress=False, grasp_miss_share=0.2)


@pytest.mark.slow
def test_a_place_height_spread_brings_the_cube_in_higher_over_its_target(tmp_path, capped):
    capped["steps"] = 220  # 11 s: blue carried over red, not yet lowered
    from vihateleop_envs.tasks.cube_stack import CUBE_HALF_M

    def highest_over_red(out: Path) -> float:
        """Blue's highest point above its stacked height while within 1 cm of red's axis, m."""
        state = read_episode(episode_path(out, 0)).arrays["observation.privileged_state"]
        red, blue = state[:, 3:6], state[:, 10:13]
        over = np.linalg.norm((blue - red)[:, :2], axis=1) < 0.01
        return float(np.max(blue[over, 2] - red[over, 2] - 2 * CUBE_HALF_M))

    summary = collect("CubeStack", 1, tmp_path / "high", seed=0, source="operator", progress=False, place_height_spread_m=0.06)
    assert summary["place_height_spread_m"] == 0.06
    episode = read_episode(episode_path(tmp_path / "high", 0))
    assert episode.meta["source_config"]["config"]["place_height_spread_m"] == 0.06
    [event] = [e for e in episode.meta["operator_events"] if e["event"] == "place_height"]
    assert event["obj"] == "blue_cube" and 0.06 <= event["above_m"] <= 0.12
    collect("CubeStack", 1, tmp_path / "default", seed=0, source="operator", progress=False)
    # the place aims blue's centre 3 mm into red's top (a firm set-down) from above_m over that
    assert highest_over_red(tmp_path / "default") == pytest.approx(0.06 - 0.003, abs=0.005)
    assert highest_over_red(tmp_path / "high") == pytest.approx(event["above_m"] - 0.003, abs=0.005)
    with pytest.raises(ConfigError, match="place-height-spread-mm must lie in"):
        collect("CubeStack", 1, tmp_path / "far", source="operator", progress=False, place_height_spread_m=0.2)
    with pytest.raises(ConfigError, match="settings of the operator source"):
        collect("CubeStack", 1, tmp_path / "expert", source="expert", progress=False, place_height_spread_m=0.06)


def test_with_no_approach_offset_the_operator_hovers_over_the_grasp_point(tmp_path, capped):
    capped["steps"] = 160  # 8 s: the blue cube reached and taken hold of

    def lateral_at(out: Path, height_m: float) -> float:
        """The pinch point's horizontal distance from blue's axis when it first comes within height_m above blue."""
        state = read_episode(episode_path(out, 0)).arrays["observation.privileged_state"]
        pinch, blue = state[:, 0:3], state[:, 10:13]
        first = np.flatnonzero(pinch[:, 2] - blue[:, 2] < height_m)[0]
        return float(np.linalg.norm((pinch - blue)[first, :2]))

    summary = collect("CubeStack", 1, tmp_path / "direct", seed=3, source="operator", progress=False, approach_offset_m=0.0)
    assert summary["approach_offset_m"] == 0.0
    assert read_episode(episode_path(tmp_path / "direct", 0)).meta["source_config"]["config"]["approach_offset_m"] == 0.0
    collect("CubeStack", 1, tmp_path / "default", seed=3, source="operator", progress=False)
    # without the drawn offset only the operator's seeing and moving errors are left to correct
    assert lateral_at(tmp_path / "direct", 0.08) < 0.01 < lateral_at(tmp_path / "default", 0.08)
    with pytest.raises(ConfigError, match="approach-offset-mm must lie in"):
        collect("CubeStack", 1, tmp_path / "far", source="operator", progress=False, approach_offset_m=0.05)
    with pytest.raises(ConfigError, match="settings of the operator source"):
        collect("CubeStack", 1, tmp_path / "expert", source="expert", progress=False, approach_offset_m=0.0)


@pytest.mark.slow
def test_with_haptic_events_the_operator_sets_the_cube_down_by_feel(tmp_path, capped):
    capped["steps"] = 300  # 15 s: blue carried over red, lowered and let go
    from vihateleop_envs.tasks.cube_stack import CUBE_HALF_M

    def touchdown_s(episode) -> float:
        """When blue first comes within 2 mm of resting on red after being lifted, s."""
        state = episode.arrays["observation.privileged_state"]
        gap = state[:, 12] - state[:, 5] - 2 * CUBE_HALF_M
        lifted = np.flatnonzero(gap > 2 * CUBE_HALF_M)[0]
        return float(np.flatnonzero((np.arange(len(gap)) > lifted) & (gap < 0.002))[0] * episode.meta["control_dt_s"])

    felt = collect("CubeStack", 1, tmp_path / "on", seed=0, source="operator", progress=False, haptic_events=0.3)
    blind = collect("CubeStack", 1, tmp_path / "off", seed=0, source="operator", haptics=False, progress=False, haptic_events=0.3)
    assert felt["haptic_events"] == blind["haptic_events"] == 0.3
    on, off = read_episode(episode_path(tmp_path / "on", 0)), read_episode(episode_path(tmp_path / "off", 0))
    for episode in (on, off):
        assert episode.meta["source_config"]["session"]["haptics"]["transient_share"] == 0.3
        assert episode.meta["progress"]["stacked"] >= 1.0  # blue set on red either way
    # haptics on: the release waits for the landing, felt within the haptic delay and the comparison window
    [landing] = [e for e in on.meta["operator_events"] if e["event"] == "landing_felt"]
    assert 0.0 <= landing["t_s"] - touchdown_s(on) <= 0.35
    assert landing["above_seen_rest_mm"] < 10.0
    # haptics off: the duties are computed and recorded, nobody feels them; the cube goes down by sight
    assert not [e for e in off.meta["operator_events"] if "landing" in e["event"]]
    assert off.arrays["haptics.duty"].max() > 0
    with pytest.raises(ConfigError, match="haptic-events must lie in"):
        collect("CubeStack", 1, tmp_path / "loud", source="operator", progress=False, haptic_events=0.8)
    with pytest.raises(ConfigError, match="settings of the operator source"):
        collect("CubeStack", 1, tmp_path / "expert", source="expert", progress=False, haptic_events=0.3)
    with pytest.raises(ConfigError, match="haptic_events"):
        collect("CubeStack", 1, tmp_path / "on", seed=0, source="operator", progress=False)


@pytest.mark.slow
def test_a_coarser_align_tolerance_pushes_the_tube_in_sooner(tmp_path, capped):
    capped["steps"] = 800  # whole episodes
    from vihateleop_envs.tasks.peg_in_hole import HOLE_DEPTH_M, HOLE_FLOOR_M, TUBE_HALF_LENGTH_M

    def entry_s(folder) -> float:
        """When the tube, once lifted, first goes below the rim, s."""
        episode = read_episode(episode_path(folder, 0))
        bottom_m = episode.arrays["observation.privileged_state"][:, 5] - TUBE_HALF_LENGTH_M
        rim_m = HOLE_FLOOR_M + HOLE_DEPTH_M
        lifted = np.flatnonzero(bottom_m > rim_m + 0.02)[0]
        return float(np.flatnonzero((np.arange(len(bottom_m)) > lifted) & (bottom_m < rim_m - 0.001))[0] * episode.meta["control_dt_s"])

    fine = collect("PegInHole", 1, tmp_path / "fine", seed=0, source="operator", progress=False)
    coarse = collect("PegInHole", 1, tmp_path / "coarse", seed=0, source="operator", progress=False,
                     hole_align_tolerance_m=0.0025)  # fmt: skip
    assert fine["successes"] == coarse["successes"] == 1  # the pinch's compliance takes the tube in from a few mm off
    assert coarse["hole_align_tolerance_m"] == 0.0025 and "hole_align_tolerance_m" not in fine
    assert read_episode(episode_path(tmp_path / "coarse", 0)).meta["source_config"]["config"]["hole_align_tolerance_m"] == 0.0025
    assert entry_s(tmp_path / "coarse") < entry_s(tmp_path / "fine") - 3.0  # fewer, quicker corrective moves over the hole
    with pytest.raises(ConfigError, match="align-tolerance-mm must lie in"):
        collect("PegInHole", 1, tmp_path / "x", source="operator", progress=False, hole_align_tolerance_m=0.05)
    with pytest.raises(ConfigError, match="settings of the operator source"):
        collect("PegInHole", 1, tmp_path / "y", source="expert", progress=False, hole_align_tolerance_m=0.0025)
    with pytest.raises(ConfigError, match="hole_align_tolerance_m"):
        collect("PegInHole", 1, tmp_path / "fine", seed=0, source="operator", progress=False, hole_align_tolerance_m=0.0025)


@pytest.mark.slow
def test_an_operator_that_feels_the_tube_slip_stops_the_jammed_push(tmp_path, capped):
    capped["steps"] = 380  # past the jam of seed 3 at a 4 mm line-up (the push starts about 14 s in)
    from vihateleop_envs.tasks.peg_in_hole import HOLE_DEPTH_M, HOLE_FLOOR_M, TUBE_HALF_LENGTH_M

    rim_m = HOLE_FLOOR_M + HOLE_DEPTH_M

    def events(folder, name):
        return [e for e in read_episode(episode_path(folder, 0)).meta["operator_events"] if e["event"] == name]

    kwargs = dict(seed=3, source="operator", progress=False, hole_align_tolerance_m=0.004)
    felt = collect("PegInHole", 1, tmp_path / "felt", push_slip_drop=0.25, **kwargs)
    looked = collect("PegInHole", 1, tmp_path / "looked", **kwargs)
    blind = collect("PegInHole", 1, tmp_path / "blind", haptics=False, push_slip_drop=0.25, **kwargs)
    assert felt["push_slip_drop"] == blind["push_slip_drop"] == 0.25 and "push_slip_drop" not in looked
    [slip] = events(tmp_path / "felt", "slip_felt")
    [stuck] = events(tmp_path / "looked", "insertion_stuck")
    assert slip["t_s"] < stuck["t_s"] - 0.3  # felt during the push, before the look that follows it
    assert slip["bottom_above_rim_mm"] > -12.5  # short of half the set depth: jammed, not going in
    episode = read_episode(episode_path(tmp_path / "felt", 0))
    state = episode.arrays["observation.privileged_state"]  # pinch point (3), tube position (3), ...
    pinch_above_tube_m = state[:, 2] - state[:, 5]
    k = int(round(slip["t_s"] / episode.meta["control_dt_s"]))
    carried = int(round((slip["t_s"] - 3.0) / episode.meta["control_dt_s"]))
    assert pinch_above_tube_m[carried] - pinch_above_tube_m[k] > 0.005  # the fingers did slide down the stuck tube
    assert abs(state[k, 5] - TUBE_HALF_LENGTH_M - rim_m) < 0.012
    assert not events(tmp_path / "blind", "slip_felt")  # haptics off: nothing is felt, the look decides

    # after a jam, a line-up to 0.8 mm (retry_align_tolerance_m) takes longer than another 5 mm one
    capped["steps"] = 440

    def back_in_s(folder) -> float:
        """From the felt slip to the tube's bottom going below the rim again, once lifted above it, s."""
        episode = read_episode(episode_path(folder, 0))
        [slip] = [e for e in episode.meta["operator_events"] if e["event"] == "slip_felt"]
        bottom_m = episode.arrays["observation.privileged_state"][:, 5] - TUBE_HALF_LENGTH_M
        k = int(round(slip["t_s"] / episode.meta["control_dt_s"]))
        up = k + np.flatnonzero(bottom_m[k:] > rim_m + 0.0005)[0]
        return float((up + np.flatnonzero(bottom_m[up:] < rim_m - 0.001)[0] - k) * episode.meta["control_dt_s"])

    kwargs = dict(source="operator", progress=False, hole_align_tolerance_m=0.005, push_slip_drop=0.25)
    for seed in range(6):  # the first episode with one jammed push (which one depends on the CPU's floating point)
        coarse = collect("PegInHole", 1, tmp_path / f"coarse{seed}", seed=seed, **kwargs)
        if coarse["successes"] == 1 and len(events(tmp_path / f"coarse{seed}", "slip_felt")) == 1:
            break
    else:
        pytest.fail("no episode of 0-5 jammed once at a 5 mm line-up and went in")
    careful = collect("PegInHole", 1, tmp_path / "careful", seed=seed, retry_align_tolerance_m=0.0008, **kwargs)
    assert careful["retry_align_tolerance_m"] == 0.0008 and "retry_align_tolerance_m" not in coarse
    assert careful["successes"] == 1
    assert back_in_s(tmp_path / "careful") > back_in_s(tmp_path / f"coarse{seed}") + 0.5  # the same episode up to the jam
    with pytest.raises(ConfigError, match="push-slip-drop must lie in"):
        collect("PegInHole", 1, tmp_path / "x", source="operator", progress=False, push_slip_drop=1.5)
    with pytest.raises(ConfigError, match="retry-align-tolerance-mm must lie in"):
        collect("PegInHole", 1, tmp_path / "x", source="operator", progress=False, retry_align_tolerance_m=0.05)
    with pytest.raises(ConfigError, match="settings of the operator source"):
        collect("PegInHole", 1, tmp_path / "y", source="expert", progress=False, push_slip_drop=0.25)
