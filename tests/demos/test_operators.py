"""Synthetic operators, piece by piece: motion, noise, keypoint synthesis, rehearsed grasps, the
feedback channel, the inverse arm mapping, closing by touch and by sight, determinism."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import vihateleop_envs
from vihateleop_envs.demos.operators import OPERATOR_SESSION, OPERATORS, HapticFeedback, OperatorConfig, make_operator
from vihateleop_envs.demos.operators.grasps import GraspShape, GraspSpec
from vihateleop_envs.demos.operators.motion import OrnsteinUhlenbeck, Tremor, fitts_duration_s, min_jerk, slerp
from vihateleop_envs.demos.operators.skeleton import BONES_M, CHAIN_ROOT, keypoints_for_robot_points
from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.arm import ArmMappingConfig, ArmTeleop
from vihateleop_envs.teleop.errors import ProtocolError
from vihateleop_envs.teleop.frames import Pose, TrackerCalibration, axis_angle_to_quat
from vihateleop_envs.teleop.hand_model import LeapHandModel
from vihateleop_envs.teleop.keypoints import to_hand_frame
from vihateleop_envs.teleop.retargeting import Retargeter, RetargetingConfig
from vihateleop_envs.teleop.session import SessionConfig

QUIET = OperatorConfig(tremor_rms_m=0.0, tremor_rms_rad=0.0, drift_sigma_m=0.0, tracking_noise_m=0.0, tracking_noise_rad=0.0,
                       hand_jitter_m=0.0, hand_jitter_rad=0.0, keypoint_noise_m=0.0)  # fmt: skip
"""No motion or tracking noise: outputs are then exact functions of the operator's intent."""
QUIET_EYES = OperatorConfig(gap_bias_m=0.0, gap_look_noise_m=0.0, object_bias_m=0.0, look_noise_m=0.0)
"""Perfect sight."""
EGG = GraspSpec(0.044, 0.004, fragile=True)


@pytest.fixture(scope="module")
def egg_env():
    env = gym.make(vihateleop_envs.env_id("EggTransfer")).unwrapped
    yield env
    env.close()


# ----------------------------------------------------------------------------- motion
def test_minimum_jerk_profile_and_fitts_durations():
    tau = np.linspace(0, 1, 2001)
    s = min_jerk(tau)
    assert s[0] == 0 and s[-1] == 1 and np.all(np.diff(s) >= 0)
    np.testing.assert_allclose(s + s[::-1], 1.0, atol=1e-12)  # symmetric about mid-time
    assert np.max(np.gradient(s, tau)) == pytest.approx(1.875, rel=1e-3)
    assert min_jerk(-1.0) == 0.0 and min_jerk(2.0) == 1.0
    short, long = fitts_duration_s(0.05, 0.01, 0.25, 0.15), fitts_duration_s(0.4, 0.01, 0.25, 0.15)
    assert 0.25 < short < long
    assert fitts_duration_s(0.4, 0.01, 0.25, 0.15, speed_factor=1.2) == pytest.approx(1.2 * long)
    capped = fitts_duration_s(0.4, 0.01, 0.25, 0.15, max_speed_m_s=0.1)
    assert 1.875 * 0.4 / capped == pytest.approx(0.1)
    with pytest.raises(ConfigError):
        fitts_duration_s(0.1, 0.0, 0.25, 0.15)
    R1 = Pose(np.zeros(3), axis_angle_to_quat([0, 0, 1], 1.0)).rotation
    half = slerp(np.eye(3), R1, 0.5)
    np.testing.assert_allclose(half, Pose(np.zeros(3), axis_angle_to_quat([0, 0, 1], 0.5)).rotation, atol=1e-9)


def test_noise_processes_have_the_stated_size():
    rng = np.random.default_rng(0)
    ou = OrnsteinUhlenbeck(rng, sigma=0.5e-3, tau_s=0.1, dt_s=0.05, shape=(3,))
    samples = np.array([ou.step() for _ in range(20000)])
    assert samples.std() == pytest.approx(0.5e-3, rel=0.05)
    lag1 = np.corrcoef(samples[:-1, 0], samples[1:, 0])[0, 1]
    assert lag1 == pytest.approx(np.exp(-0.5), abs=0.03)  # correlation time 0.1 s at 20 Hz
    tremor = Tremor(np.random.default_rng(1), rms=0.2e-3)
    t = np.arange(0, 200, 0.05)
    values = np.array([tremor.sample(x) for x in t])
    assert values.std(axis=0) == pytest.approx(np.full(3, 0.2e-3), rel=0.15)
    assert np.all((8 <= tremor.freq_hz) & (tremor.freq_hz <= 12))


def test_config_validation_names_the_field():
    with pytest.raises(ConfigError, match="close_slow_m_s"):
        OperatorConfig(close_slow_m_s=0.0)
    with pytest.raises(ConfigError, match="speed_factor"):
        OperatorConfig(speed_factor=(1.2, 0.8))
    with pytest.raises(ConfigError, match="grasp_attempts"):
        OperatorConfig(grasp_attempts=0)
    with pytest.raises(ConfigError, match="grasp_miss_share"):
        OperatorConfig(grasp_miss_share=1.2)
    with pytest.raises(ConfigError, match="squeeze"):
        GraspSpec(0.05, -0.01)


# ----------------------------------------------------------------------------- keypoints
@pytest.mark.parametrize("side", ["right", "left"])
def test_synthesised_keypoints_ask_the_retargeter_for_the_wanted_pads(side):
    """The operator's hand keeps the frame H it is built in, its bones keep human lengths, and
    the retargeter's targets for it are the wanted robot vectors: the pinching thumb-finger
    lengths exactly (the DexPilot projection undone), their directions and the wrist-tip vectors
    to the few millimetres the thumb and fingers were moved to undo it."""
    hand = LeapHandModel(side)
    config = RetargetingConfig()
    shape = GraspShape.get(EGG, side, config, True)
    retargeter = Retargeter(hand, config)
    for aperture in (0.03, 0.04, 0.05, 0.07):
        q = shape._plan_q(aperture)
        points = hand.kinematics(q, jacobians=False).positions_m
        kp = keypoints_for_robot_points(points, side, config)
        np.testing.assert_allclose(to_hand_frame(kp), kp, atol=1e-12)
        for finger in ("if", "mf", "rf", "lf"):
            root = CHAIN_ROOT[finger]
            lengths = np.linalg.norm(np.diff(kp[root : root + 4], axis=0), axis=1)
            assert np.all(lengths > 0.6 * np.asarray(BONES_M[finger])) and np.all(lengths < 1.6 * np.asarray(BONES_M[finger]))
        targets = retargeter.targets(kp)
        robot_vectors = np.array([points[b] - points[a] for a, b in [(1, 2), (1, 3)]])  # th-if, th-mf (in the band)
        np.testing.assert_allclose(np.linalg.norm(targets.targets_m[:2], axis=1), np.linalg.norm(robot_vectors, axis=1), atol=1e-9)
        np.testing.assert_allclose(targets.targets_m[:2], robot_vectors, atol=0.004)
        wrist_tips = points[1:] - points[0]
        assert np.max(np.linalg.norm(targets.targets_m[6:] - wrist_tips, axis=1)) < 0.02


def test_rehearsed_pinch_is_opposed_and_symmetric_with_the_parallelism_term():
    shape = GraspShape.get(EGG, "right", RetargetingConfig(), True)
    t = shape.closing
    working = (t.aperture_plan_m >= EGG.lowest_m) & (t.aperture_plan_m <= EGG.width_m + 0.02)
    assert np.max(np.abs(t.aperture_robot_m - t.aperture_plan_m)[working]) < 0.003
    assert np.max(np.abs(np.diff(t.finger_apertures_m[working], axis=1))) < 0.003  # index and middle alike
    assert shape.hysteresis_m < 0.003
    # the look-ups invert the table
    for wanted in (0.035, 0.04, 0.045):
        assert shape.robot_aperture_m(shape.shape_for_aperture(wanted)) == pytest.approx(wanted, abs=2e-4)
    R = shape.flange_rotation((0.0, 1.0, 0.0))
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)


def test_without_the_parallelism_term_the_retargeted_pinch_is_lopsided():
    """The reason `OPERATOR_SESSION` keeps the term on for the fruit and the container: the
    fingertip positions are still met, but the thumb pad rolls off the finger pads."""
    lime = GraspSpec(0.048, 0.015)
    shape = GraspShape.get(lime, "right", RetargetingConfig(), False)
    i = int(np.argmin(np.abs(shape.closing.aperture_plan_m - lime.closed_m)))
    index, middle = shape.closing.finger_apertures_m[i]
    assert middle - index > 0.01
    assert OPERATOR_SESSION.parallel is True


# ----------------------------------------------------------------------------- feedback
def test_feedback_channel_is_felt_late_and_validated():
    feedback = HapticFeedback(("right", "left"))
    sink = feedback.sink("right")
    assert np.all(feedback.felt("right") == 0)
    for k in range(5):
        assert sink.send(np.array([10.0 * k, 0.0, 255.0]))
    np.testing.assert_array_equal(feedback.felt("right"), [40.0, 0.0, 255.0])
    np.testing.assert_array_equal(feedback.felt("right", delay_steps=2), [20.0, 0.0, 255.0])
    assert np.all(feedback.felt("left") == 0)
    with pytest.raises(ProtocolError):
        sink.send(np.array([np.nan, 0.0, 0.0]))
    feedback.clear()
    assert np.all(feedback.felt("right") == 0)
    with pytest.raises(ConfigError, match="available"):
        feedback.sink("middle")


# ----------------------------------------------------------------------------- operator
def test_operator_wrist_stream_maps_back_to_its_intended_flange_pose(egg_env):
    """The operator inverts the arm mapping, whatever the calibration and scale: the flange
    target `ArmTeleop` makes of its wrist stream is the pose it intends."""
    calibration = TrackerCalibration(Pose([0.3, -0.1, 0.8], axis_angle_to_quat([0.2, 0.1, 1.0], 0.7)))
    arm_config = ArmMappingConfig(translation_scale=1.5, calibration=calibration, workspace=OPERATOR_SESSION.arm.workspace)
    session_config = SessionConfig(arm=arm_config, parallel=True)
    egg_env.reset(seed=3)
    operator = make_operator("EggTransfer", egg_env, seed=3, session_config=session_config, config=QUIET)
    operator.reset()
    arm = ArmTeleop("right", config=arm_config)
    first = operator.read(0.0)
    arm.engage(first.hand("right").wrist)
    hand = operator.hands["right"]
    moves = [([0.05, -0.03, -0.1], [0.0, 0.0, 1.0], 0.3), ([-0.02, 0.08, 0.05], [1.0, 0.0, 0.0], -0.2)]
    for k, (shift, axis, angle) in enumerate(moves, start=1):
        hand.centre_m = hand.centre_m + shift
        hand.R_flange = Pose(np.zeros(3), axis_angle_to_quat(axis, angle)).rotation @ hand.R_flange
        frame = operator.read(0.05 * k)
        target, _ = arm.target_pose(frame.hand("right").wrist)
        p_f, R_f = operator.flange_target("right")
        np.testing.assert_allclose(target.pos_m, p_f, atol=1e-9)
        np.testing.assert_allclose(target.rotation, R_f, atol=1e-9)
        # the keypoints ride on the wrist: the hand frame they span is the wrist's orientation
        kp = frame.hand("right").keypoints_m
        np.testing.assert_allclose(kp[0], frame.hand("right").wrist.pos_m, atol=1e-12)


def _drive(generator, feedback, touch_from_step: int | None, duty: float = 120.0) -> int:
    steps = 0
    for steps, _ in enumerate(generator, start=1):
        if feedback is not None:
            touching = touch_from_step is not None and steps >= touch_from_step
            feedback.sink("right").send(np.array([duty, duty, duty]) if touching else np.zeros(3))
    return steps


def test_closing_stops_at_felt_contact_with_haptics(egg_env):
    egg_env.reset(seed=0)
    feedback = HapticFeedback(("right",))
    felt = make_operator("EggTransfer", egg_env, seed=0, feedback=feedback)
    felt.reset()
    hand = felt.hands["right"]
    hand.preshape, hand.aperture_m = 1.0, 0.07
    _drive(felt.close_on("right", "egg", seen_width_m=0.044), feedback, touch_from_step=20)
    contact = felt.last_close["contact_at_m"]
    assert felt.last_close["sense"] == "felt" and contact is not None and contact > 0.03
    assert hand.aperture_m == pytest.approx(contact - EGG.squeeze_m)
    assert any(e["event"] == "contact_felt" for e in felt.events)
    # with haptics but nothing felt, it closes on to the bottom of the rehearsed family
    quiet = make_operator("EggTransfer", egg_env, seed=0, feedback=feedback)
    quiet.reset()
    quiet.hands["right"].preshape, quiet.hands["right"].aperture_m = 1.0, 0.07
    _drive(quiet.close_on("right", "egg", seen_width_m=0.044), feedback, touch_from_step=None)
    assert quiet.hands["right"].aperture_m == pytest.approx(np.min(quiet.hands["right"].shape.closing.aperture_robot_m))
    assert any(e["event"] == "no_contact_felt" for e in quiet.events)


def _pinch_the_egg(env, operator, aperture_m: float) -> None:
    """Put the robot hand in the rehearsed pinch posture (teleported) and the egg at its pinch centre."""
    shape = operator.shapes["egg"]
    robot = env.robots[0]
    robot.set_joint_positions(env.model, env.data, np.concatenate([robot.home()[:7], shape._plan_q(aperture_m)]))
    mujoco.mj_forward(env.model, env.data)
    env.set_object_pose("egg", env.pinch_point(0), (1.0, 0.0, 0.0, 0.0))
    for _ in range(operator.view.delay_steps + 1):  # looks are late: let the new scene reach the eyes
        operator.view.capture()


def test_without_haptics_the_operator_closes_when_it_sees_contact(egg_env):
    """Haptics off: the same closing, stopped by fingertip gaps that look closed (real geometry:
    `mj_geomDistance` between the distal links and the egg)."""
    egg_env.reset(seed=0)
    sight = make_operator("EggTransfer", egg_env, seed=0, config=QUIET_EYES)
    sight.reset()
    far = sight.view.gaps("right", "egg")
    assert np.all(far > 0.02) and not sight.sees_contact("right", "egg")
    hand = sight.hands["right"]
    hand.preshape, hand.aperture_m = 1.0, 0.07
    _drive(sight.close_on("right", "egg", seen_width_m=0.044), None, touch_from_step=None)
    assert sight.last_close == pytest.approx({"sense": "seen", "contact_at_m": None, "aperture_m": sight.last_close["aperture_m"],
                                              "seen_width_m": 0.044})  # fmt: skip
    assert hand.aperture_m == pytest.approx(np.min(hand.shape.closing.aperture_robot_m))
    # the egg between thumb and fingers: contact is seen at once, and the hand squeezes by 4 mm
    _pinch_the_egg(egg_env, sight, 0.036)
    gaps = sight.view.gaps("right", "egg")
    assert gaps[0] < 0.001 and gaps[1:].min() < 0.001
    assert sight.sees_contact("right", "egg")
    hand.aperture_m = 0.05
    _drive(sight.close_on("right", "egg", seen_width_m=0.044), None, touch_from_step=None)
    assert sight.last_close["contact_at_m"] == pytest.approx(0.05)
    assert hand.aperture_m == pytest.approx(0.05 - EGG.squeeze_m)
    assert any(e["event"] == "contact_seen" for e in sight.events)
    # open wide and it is not seen any more
    _pinch_the_egg(egg_env, sight, 0.075)
    assert np.all(sight.view.gaps("right", "egg")[:2] > 0.005) and not sight.sees_contact("right", "egg")


def test_operator_is_reproducible_from_its_seed_and_varies_across_seeds(egg_env):
    def stream(seed: int, n: int = 40):
        egg_env.reset(seed=seed)
        operator = make_operator("EggTransfer", egg_env, seed=seed)
        operator.reset()
        frames = [operator.read(0.05 * k) for k in range(n)]
        return np.array([np.concatenate([f.hand("right").wrist.to_list(), f.hand("right").keypoints_m.ravel()]) for f in frames])

    a, b, c = stream(5), stream(5), stream(6)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-4
    assert np.all(np.isfinite(a))


def test_every_task_has_an_operator_with_its_env(egg_env):
    assert set(OPERATORS) == set(vihateleop_envs.TASKS)
    with pytest.raises(ConfigError, match="available"):
        make_operator("Juggling", egg_env, seed=0)
    with pytest.raises(ConfigError, match="feedback"):
        make_operator("EggTransfer", egg_env, seed=0, feedback=HapticFeedback(("left",)))


def test_the_operator_and_the_expert_pinch_with_the_tasks_grasp_table(egg_env):
    from vihateleop_envs.demos.skills import ArmSkills
    from vihateleop_envs.tasks import task_class

    assert all(task_class(task).grasps for task in vihateleop_envs.TASKS)
    grasp = egg_env.grasps["egg"]
    operator = make_operator("EggTransfer", egg_env, seed=0)
    assert operator.first_grasp("right") == "egg"
    spec = operator.shapes["egg"].spec
    assert (spec.width_m, spec.squeeze_m, spec.fingers, spec.fragile) == (grasp.width_m, grasp.squeeze_m, grasp.fingers, True)
    egg_env.reset(seed=3)
    pinch = ArmSkills(egg_env).pinch_for(grasp)
    # the expert's planned pinch axis, in the world, is the table's (across the egg, along y), to
    # within the degree or two that the weighted fit against the approach direction leaves
    axis = pinch.R_world_flange @ pinch.open.axis_flange
    assert np.degrees(np.arccos(axis @ np.array(grasp.axis_world))) < 2.0
    assert pinch.open.q_hand.shape == (16,)


def test_a_box_is_pinched_across_the_faces_nearest_the_left_right_axis():
    from vihateleop_envs.grasping import PinchGrasp, box_face_axis

    yaw = np.radians(100.0)  # face normals at 100, 190, 280 and 10 degrees: 100 points most along +y
    R = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    assert box_face_axis(R) == pytest.approx([np.cos(yaw), np.sin(yaw), 0.0])
    assert PinchGrasp(0.05, 0.015, axis_world=None).axis(R) == pytest.approx(box_face_axis(R))
    with pytest.raises(ConfigError, match="width_m"):
        PinchGrasp(0.0, 0.01)
    with pytest.raises(ConfigError, match="side"):
        PinchGrasp(0.05, 0.01, side="middle")
