"""MediaPipe keypoints -> operator hand frame H -> LEAP palm frame, left and right."""

from __future__ import annotations

import numpy as np
import pytest

from vihateleop_envs.teleop.errors import TeleopInputError
from vihateleop_envs.teleop.frames import axis_angle_to_quat, quat_to_mat
from vihateleop_envs.teleop.keypoints import (
    R_PALM_HAND,
    hand_frame_rotation,
    mirror_hand_frame,
    pinch_distances_m,
    to_hand_frame,
    to_palm_frame,
)


def test_mediapipe_world_landmarks_reproduce_the_mano_file(mediapipe_world, human_mano):
    converted = np.array([to_hand_frame(kp) for kp in mediapipe_world])
    error_mm = np.linalg.norm(converted - human_mano, axis=2).max(axis=1) * 1e3
    print(f"\nMediaPipe -> H vs the MANO file: worst keypoint error per frame mm median {np.median(error_mm):.2f}, max {error_mm.max():.2f}")
    # the README says ~0.1 mm; measured 0.2 mm median, 3 mm worst: the file's bone lengths differ
    # slightly from these landmarks (a frame construction error would grow with the distance)
    assert np.median(error_mm) < 0.5 and error_mm.max() < 5.0
    # the frame's defining relations hold exactly
    np.testing.assert_allclose(converted[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(converted[:, 9, :2], 0.0, atol=1e-12)  # middle MCP on +z
    np.testing.assert_allclose(converted[:, 5, 0], 0.0, atol=1e-12)  # index MCP in the yz plane
    assert np.all(converted[:, 9, 2] > 0) and np.all(converted[:, 5, 1] > 0)


def test_hand_frame_is_invariant_to_the_input_frame(mediapipe_world):
    kp = mediapipe_world[200]
    R = quat_to_mat(axis_angle_to_quat([0.3, -1.0, 0.5], 2.1))
    moved = kp @ R.T + np.array([0.4, -0.2, 1.3])
    np.testing.assert_allclose(to_hand_frame(moved), to_hand_frame(kp), atol=1e-12)
    rot = hand_frame_rotation(kp)
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)


def test_a_reflected_hand_is_a_left_hand_mirrored_in_x(mediapipe_world):
    right = to_hand_frame(mediapipe_world[50])
    left = to_hand_frame(mediapipe_world[50] * np.array([1.0, -1.0, 1.0]))  # any reflection works
    np.testing.assert_allclose(left, mirror_hand_frame(right), atol=1e-12)
    assert np.all(right[[4, 8, 12, 16], 0] > -0.03)  # right hand: fingertips curl towards +x (the palm side)


def test_palm_rotations_map_the_anatomy(human_mano):
    for side, R in R_PALM_HAND.items():
        np.testing.assert_allclose(R @ R.T, np.eye(3))
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R @ [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])  # fingers -> +x
        thumb_y = (R @ [0.0, 1.0, 0.0])[1]
        assert thumb_y == (1.0 if side == "right" else -1.0)
    palm = to_palm_frame(human_mano[0], "right")
    assert palm[12, 0] > 0.1 and palm[4, 1] > 0.05  # middle tip ahead, thumb tip on +y


def test_bad_keypoints_raise():
    with pytest.raises(TeleopInputError, match="21, 3"):
        to_hand_frame(np.zeros((20, 3)))
    with pytest.raises(TeleopInputError, match="NaN"):
        to_hand_frame(np.full((21, 3), np.nan))
    with pytest.raises(TeleopInputError, match="degenerate"):
        to_hand_frame(np.zeros((21, 3)))
    with pytest.raises(TeleopInputError, match="side"):
        to_palm_frame(np.ones((21, 3)), "middle")


def test_pinch_distances(human_mano):
    d = pinch_distances_m(human_mano[0])
    assert set(d) == {"if", "mf", "rf"}
    assert d["if"] == pytest.approx(np.linalg.norm(human_mano[0, 8] - human_mano[0, 4]))
