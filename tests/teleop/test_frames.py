"""Poses, wxyz quaternions and the tracker calibration."""

from __future__ import annotations

import numpy as np
import pytest

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.frames import (
    Pose,
    TrackerCalibration,
    axis_angle_to_quat,
    mat_to_quat,
    normalise_quat,
    quat_to_mat,
    rotation_angle_rad,
)


def _random_pose(rng) -> Pose:
    return Pose(rng.normal(size=3), rng.normal(size=4))


def test_quaternions_are_wxyz():
    q = axis_angle_to_quat([0, 0, 1], np.pi / 2)
    np.testing.assert_allclose(q, [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    np.testing.assert_allclose(quat_to_mat(q) @ [1.0, 0, 0], [0, 1.0, 0], atol=1e-12)
    np.testing.assert_allclose(normalise_quat([-2.0, 0, 0, 0]), [1.0, 0, 0, 0])
    R = quat_to_mat([0.3, -0.2, 0.9, 0.1])
    np.testing.assert_allclose(quat_to_mat(mat_to_quat(R)), R, atol=1e-12)
    assert rotation_angle_rad(quat_to_mat(axis_angle_to_quat([1, 1, 0], 0.7))) == pytest.approx(0.7)


def test_composition_and_inverse_match_matrices():
    rng = np.random.default_rng(0)
    a, b = _random_pose(rng), _random_pose(rng)
    np.testing.assert_allclose((a @ b).matrix(), a.matrix() @ b.matrix(), atol=1e-12)
    np.testing.assert_allclose(a.inverse().matrix(), np.linalg.inv(a.matrix()), atol=1e-12)
    np.testing.assert_allclose((a @ a.inverse()).matrix(), np.eye(4), atol=1e-12)
    points = rng.normal(size=(5, 3))
    np.testing.assert_allclose(a.apply(points), points @ a.rotation.T + a.pos_m)
    np.testing.assert_allclose(Pose.from_matrix(a.matrix()).matrix(), a.matrix(), atol=1e-12)
    np.testing.assert_allclose(Pose.from_list(a.to_list()).matrix(), a.matrix(), atol=1e-12)


def test_pose_is_immutable_and_validated():
    pose = Pose([1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        pose.pos_m[0] = 5.0
    with pytest.raises(ConfigError):
        Pose([1.0, 2.0])
    with pytest.raises(ConfigError):
        Pose([0, 0, 0], [0, 0, 0, 0])
    with pytest.raises(ConfigError):
        Pose([np.nan, 0, 0])


def test_calibration_maps_tracker_readings_to_the_base():
    T_base_tracker = Pose([0.5, -0.1, 0.8], axis_angle_to_quat([0, 0, 1], np.pi / 2))
    calibration = TrackerCalibration(T_base_tracker)
    reading = Pose([0.1, 0.0, 0.0])
    np.testing.assert_allclose(calibration.to_base(reading).pos_m, [0.5, 0.0, 0.8], atol=1e-12)
    np.testing.assert_allclose(TrackerCalibration().to_base(reading).pos_m, reading.pos_m)
    with pytest.raises(ConfigError):
        TrackerCalibration(np.eye(4))
