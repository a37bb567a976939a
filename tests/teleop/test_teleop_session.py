"""The 20 Hz session loop on real envs: commands, recorder hook, haptics, unplugged devices."""

from __future__ import annotations

import os
import time

import gymnasium as gym
import numpy as np
import pytest

import vihateleop_envs
from vihateleop_envs.teleop.frames import Pose
from vihateleop_envs.teleop.inputs import HandInput, OperatorFrame, ReplayInput
from vihateleop_envs.teleop.keypoints import to_hand_frame
from vihateleop_envs.teleop.retargeting import Retargeter, RetargetingConfig
from vihateleop_envs.teleop.serial_link import FrameParser, SerialSink
from vihateleop_envs.tasks.peg_in_hole import PegInHoleEnv
from vihateleop_envs.teleop.session import SessionConfig, TeleopSession

STEPS = 20
WRIST0 = np.array([0.1, 0.2, 1.0])


class ListRecorder:
    """A minimal `RecorderHook`: keeps every call."""

    def __init__(self) -> None:
        self.calls = []

    def __call__(self, observation, action, frame, duties, info):
        self.calls.append((observation, np.array(action), frame, {k: v.copy() for k, v in duties.items()}, info))


@pytest.fixture(scope="module")
def peg_env():
    env = gym.make(vihateleop_envs.env_id("PegInHole"))
    yield env
    env.close()


def _replay(keypoints: np.ndarray, dx_per_frame_m: float = 0.004, engaged_from: int = 0) -> ReplayInput:
    frames = []
    for k, kp in enumerate(keypoints):
        wrist = Pose(WRIST0 + [dx_per_frame_m * k, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
        frames.append(OperatorFrame(k / 20, {"right": HandInput(wrist, kp, k >= engaged_from)}))
    return ReplayInput(frames, fps=20.0)  # one operator frame per control step


def test_session_loop_drives_the_env_and_calls_the_recorder(peg_env, human_mano):
    keypoints = human_mano[240:240 + STEPS]  # closing into a pinch
    recorder = ListRecorder()
    session = TeleopSession(peg_env, _replay(keypoints), recorder=recorder)
    observation, _ = session.reset(seed=0)
    assert session.parallel is PegInHoleEnv.retarget_parallelism is True
    infos = [session.step()[4] for _ in range(STEPS)]
    assert len(recorder.calls) == STEPS
    first_obs, first_action, first_frame, duties, info = recorder.calls[0]
    np.testing.assert_array_equal(first_obs["agent_pos"], observation["agent_pos"])  # the pre-step observation
    assert first_action.shape == (23,) and first_frame.t_s == 0.0
    assert set(duties) == {"right"} and duties["right"].shape == (3,)
    assert {"teleop", "is_success", "reward", "terminated", "truncated"} <= set(info)
    # hand: exactly what a stand-alone retargeter makes of these frames from the home posture
    reference = Retargeter(session.teleop["right"].hand, RetargetingConfig(parallel=True))
    reference.reset(np.zeros(16))
    for (_, action, _, _, _), kp in zip(recorder.calls, keypoints):
        np.testing.assert_allclose(action[7:], reference.retarget(to_hand_frame(kp)).q, atol=1e-9)
    # arm: the commanded flange follows the wrist's +x motion, 4 mm per step
    arm = session.teleop["right"].arm
    start = arm.flange_pose(recorder.calls[0][1][:7]).pos_m
    end = arm.flange_pose(recorder.calls[-1][1][:7]).pos_m
    np.testing.assert_allclose(end - start, [0.004 * (STEPS - 1), 0.0, 0.0], atol=2e-3)
    assert not any(i["teleop"]["right"]["arm"]["ik_failed"] for i in infos)
    # the robot moved: the measured joints follow the commands
    agent_pos = recorder.calls[-1][0]["agent_pos"]
    assert np.abs(agent_pos[:7] - arm.q_home).max() > 0.01
    # haptics are the mapper applied to each new tactile reading
    mapper = session.teleop["right"].haptics
    mapper.reset()
    for k, (_, _, _, duties, _) in enumerate(recorder.calls):
        tactile = recorder.calls[k + 1][0]["tactile"] if k + 1 < STEPS else session.observation["tactile"]
        np.testing.assert_allclose(duties["right"], mapper.update_from_tactile(tactile), atol=1e-9)
    session.close()


def test_disengaged_operator_leaves_the_robot_at_home(peg_env, human_mano):
    recorder = ListRecorder()
    session = TeleopSession(peg_env, _replay(human_mano[:6], engaged_from=3), recorder=recorder)
    session.reset(seed=1)
    for _ in range(6):
        session.step()
    home = peg_env.unwrapped.home_targets()
    for k in range(3):
        np.testing.assert_array_equal(recorder.calls[k][1], home)
    assert not recorder.calls[2][4]["teleop"]["right"]["hand"]["ran"]
    # on engagement the arm takes the current pose as reference: no jump
    assert np.abs(recorder.calls[3][1][:7] - home[:7]).max() < 0.02
    session.close()


def test_unplugging_the_haptics_device_does_not_stop_the_loop(peg_env, human_mano):
    master, slave = os.openpty()
    os.set_blocking(master, False)
    sink = SerialSink(os.ttyname(slave), reconnect_interval_s=0.05)
    session = TeleopSession(peg_env, _replay(human_mano[:STEPS]), sinks={"right": sink})
    session.reset(seed=2)
    for _ in range(5):
        session.step()
    parser = FrameParser()
    frames, deadline = [], time.monotonic() + 5.0
    while len(frames) < 5 and time.monotonic() < deadline:  # the sink writes from its own thread
        try:
            frames += parser.feed(os.read(master, 4096))
        except BlockingIOError:
            time.sleep(0.01)
    assert len(frames) == 5
    os.close(master)  # unplugged
    os.close(slave)
    loop_times = []
    for _ in range(STEPS - 5):
        info = session.step()[4]
        loop_times.append(info["teleop"]["loop_time_s"])
    assert session.step_index == STEPS
    assert not sink.connected and sink.frames_dropped >= STEPS - 5
    assert max(loop_times) < 1.0
    session.close()


def test_bimanual_session_drives_both_arms(human_mano):
    env = gym.make(vihateleop_envs.env_id("BimanualHandover"))
    try:
        source = ReplayInput.from_keypoints(human_mano[250:256], fps=20.0, wrist=Pose(WRIST0), mirror_to_left=True)
        recorder = ListRecorder()
        session = TeleopSession(env, source, SessionConfig(parallel=True), recorder=recorder)
        summary = session.run(6, seed=0)
        assert summary["steps"] == 6 and summary["ik_failures"] == 0
        action = recorder.calls[-1][1]
        assert action.shape == (46,)
        assert set(recorder.calls[-1][3]) == {"right", "left"}
        # the left hand gets the mirror image: its finger abduction is the right's negated
        right_q, left_q = action[7:23], action[30:46]
        np.testing.assert_allclose(left_q[[1, 5, 9]], -right_q[[1, 5, 9]], atol=0.15)
        session.close()
    finally:
        env.close()
