"""Arm teleoperation: relative mapping, calibration, workspace clamp, IK failure holds."""

from __future__ import annotations

import numpy as np
import pytest

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.arm import ArmMappingConfig, ArmTeleop, WorkspaceBox, pose_error
from vihateleop_envs.teleop.frames import Pose, TrackerCalibration, axis_angle_to_quat, quat_to_mat

IK_TOL_M = 1.5e-3
WRIST0 = Pose([0.2, -0.1, 1.1], axis_angle_to_quat([0.3, 1.0, -0.2], 1.2))  # any orientation


@pytest.fixture(scope="module")
def arm() -> ArmTeleop:
    return ArmTeleop("right")


def _moved(pose: Pose, dp=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), angle_rad: float = 0.0) -> Pose:
    """`pose` translated by dp and turned by angle about a base axis (about its own position)."""
    R = quat_to_mat(axis_angle_to_quat(axis, angle_rad)) @ pose.rotation
    return Pose.from_rotation(pose.pos_m + np.asarray(dp), R)


def test_translation_follows_the_base_axes_whatever_the_wrist_orientation(arm):
    arm.reset()
    arm.engage(WRIST0)
    ee0 = arm.nominal_pose
    for dp in ([0.03, 0.0, 0.0], [0.0, -0.04, 0.0], [0.0, 0.0, -0.05], [0.02, 0.02, -0.02]):
        command = arm.step(_moved(WRIST0, dp))
        assert not command.ik_failed and not command.clamped
        reached = arm.flange_pose(command.q_arm)
        np.testing.assert_allclose(reached.pos_m - ee0.pos_m, dp, atol=IK_TOL_M)
        assert pose_error(reached, ee0)[1] < 0.02  # orientation kept


def test_rotation_about_a_base_axis_turns_the_flange_about_that_axis(arm):
    arm.reset()
    arm.engage(WRIST0)
    ee0 = arm.nominal_pose
    for axis, angle in (([0, 0, 1], 0.2), ([1, 0, 0], -0.15), ([0, 1, 0], 0.1)):
        command = arm.step(_moved(WRIST0, axis=axis, angle_rad=angle))
        assert not command.ik_failed
        reached = arm.flange_pose(command.q_arm)
        R_delta = reached.rotation @ ee0.rotation.T
        np.testing.assert_allclose(R_delta, quat_to_mat(axis_angle_to_quat(axis, angle)), atol=0.02)
        np.testing.assert_allclose(reached.pos_m, ee0.pos_m, atol=IK_TOL_M)


def test_translation_scale_and_calibration():
    calibration = TrackerCalibration(Pose([1.0, 2.0, 0.0], axis_angle_to_quat([0, 0, 1], np.pi / 2)))
    arm = ArmTeleop("right", config=ArmMappingConfig(translation_scale=0.5, calibration=calibration))
    arm.engage(WRIST0)
    # +8 cm along the tracker's x is +8 cm along the base's y; halved by the scale
    command = arm.step(_moved(WRIST0, [0.08, 0.0, 0.0]))
    target = command.target.pos_m - arm.nominal_pose.pos_m
    np.testing.assert_allclose(target, [0.0, 0.04, 0.0], atol=1e-9)
    np.testing.assert_allclose(arm.flange_pose(command.q_arm).pos_m - arm.nominal_pose.pos_m, [0.0, 0.04, 0.0], atol=IK_TOL_M)


def test_a_wrist_trajectory_leaving_the_workspace_is_clamped():
    box = WorkspaceBox((0.3, -0.3, 0.3), (0.68, 0.3, 0.7))  # reachable along this path
    arm = ArmTeleop("right", config=ArmMappingConfig(workspace=box))
    arm.engage(WRIST0)
    x_high = box.high_m[0]
    clamped_any = False
    for dx in np.linspace(0.0, 0.6, 31):  # the operator reaches 60 cm forward, far past the box
        command = arm.step(_moved(WRIST0, [dx, 0.0, 0.0]))
        assert box.contains(command.target.pos_m)
        assert not command.ik_failed
        clamped_any |= command.clamped
        assert command.clamped == (arm.nominal_pose.pos_m[0] + dx > x_high)
        assert arm.flange_pose(command.q_arm).pos_m[0] <= x_high + IK_TOL_M
    assert clamped_any
    assert arm.flange_pose(arm.command).pos_m[0] == pytest.approx(x_high, abs=IK_TOL_M)


def test_an_unreachable_pose_holds_the_last_valid_command():
    huge = WorkspaceBox((-3.0, -3.0, -3.0), (3.0, 3.0, 3.0))
    arm = ArmTeleop("right", config=ArmMappingConfig(workspace=huge))
    arm.engage(WRIST0)
    good = arm.step(_moved(WRIST0, [0.05, 0.0, 0.0]))
    assert not good.ik_failed
    for dp in ([1.5, 0.0, 0.0], [0.0, 0.0, 1.2]):  # beyond the FR3's ~0.9 m reach
        held = arm.step(_moved(WRIST0, dp))
        assert held.ik_failed and not held.clamped
        np.testing.assert_array_equal(held.q_arm, good.q_arm)
    # back within reach: the command resumes from where it was held
    resumed = arm.step(_moved(WRIST0, [0.06, 0.0, 0.0]))
    assert not resumed.ik_failed
    assert np.abs(resumed.q_arm - good.q_arm).max() < 0.1


def test_a_joint_limit_violation_holds(arm):
    """Twisting the flange 3 rad one way needs joint 7 past its limit (home -0.785, range +-3.016)."""
    arm.reset()
    arm.engage(WRIST0)
    flange_axis = arm.nominal_pose.rotation[:, 2]
    last = arm.command
    held = None
    for angle in np.linspace(-0.2, -3.0, 15):
        command = arm.step(_moved(WRIST0, axis=flange_axis, angle_rad=angle))
        assert np.all(command.q_arm >= arm.q_low) and np.all(command.q_arm <= arm.q_high)
        assert np.abs(command.q_arm - last).max() <= arm.config.max_joint_step_rad + 1e-12  # no jumps
        if command.ik_failed:
            np.testing.assert_array_equal(command.q_arm, last)
            held = command
        last = command.q_arm
    assert held is not None


def test_far_targets_are_approached_without_jumps():
    arm = ArmTeleop("right", config=ArmMappingConfig(max_joint_step_rad=0.05))
    arm.engage(WRIST0)
    target = _moved(WRIST0, [-0.15, 0.2, -0.2])
    previous = arm.command
    limited = 0
    for _ in range(40):
        command = arm.step(target)
        assert np.abs(command.q_arm - previous).max() <= 0.05 + 1e-12
        limited += command.rate_limited
        previous = command.q_arm
    assert limited > 0
    np.testing.assert_allclose(arm.flange_pose(arm.command).pos_m, command.target.pos_m, atol=IK_TOL_M)


def test_disengage_holds_and_reengaging_does_not_jump(arm):
    arm.reset()
    arm.engage(WRIST0)
    moved = arm.step(_moved(WRIST0, [0.04, 0.0, 0.0])).q_arm
    arm.disengage()
    held = arm.step(_moved(WRIST0, [0.2, 0.2, 0.2]))
    assert held.target is None
    np.testing.assert_array_equal(held.q_arm, moved)
    # the operator re-engages somewhere else: the robot stays, then follows relative motion
    elsewhere = Pose([-0.5, 0.3, 0.9])
    arm.engage(elsewhere)
    first = arm.step(elsewhere)
    assert np.abs(first.q_arm - moved).max() < 0.02
    follow = arm.step(_moved(elsewhere, [0.0, 0.0, 0.03]))
    delta = arm.flange_pose(follow.q_arm).pos_m - arm.flange_pose(moved).pos_m
    np.testing.assert_allclose(delta, [0.0, 0.0, 0.03], atol=IK_TOL_M)


def test_bimanual_arms_have_their_own_bases_and_boxes():
    right = ArmTeleop("right", bimanual=True)
    box = WorkspaceBox((0.3, -0.1, 0.3), (0.6, 0.1, 0.7))
    left = ArmTeleop("left", bimanual=True, config=ArmMappingConfig(workspace=box))
    # both nominal flanges sit 0.55 m ahead of their own base, on its centre line
    for arm in (right, left):
        np.testing.assert_allclose(arm.nominal_pose.pos_m[:2], [0.5545, 0.0], atol=1e-3)
    np.testing.assert_allclose(right.base_in_world_m, [0.0, -0.35, 0.0])
    np.testing.assert_allclose(left.base_in_world_m, [0.0, 0.35, 0.0])
    left.engage(WRIST0)
    command = left.step(_moved(WRIST0, [0.0, 0.3, 0.0]))
    assert command.clamped and command.target.pos_m[1] == pytest.approx(0.1)
    assert left.flange_pose(command.q_arm).pos_m[1] == pytest.approx(0.1, abs=IK_TOL_M)


def test_bad_configuration():
    with pytest.raises(ConfigError, match="low_m"):
        WorkspaceBox((0.5, 0.0, 0.0), (0.4, 1.0, 1.0))
    with pytest.raises(ConfigError, match="translation_scale"):
        ArmMappingConfig(translation_scale=0.0)
    with pytest.raises(ConfigError, match="side"):
        ArmTeleop("left", bimanual=False)
    with pytest.raises(ConfigError, match="engage"):
        ArmTeleop("right").target_pose(WRIST0)
