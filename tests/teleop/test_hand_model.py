"""LEAP kinematics on the hand-only model: Jacobians, palm frame facts, agreement with the scene."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.robot import ArmHand
from vihateleop_envs.scene import PADS, SceneConfig, build_scene_spec
from vihateleop_envs.teleop.hand_model import POINTS, TIPS, LeapHandModel


@pytest.fixture(params=["right", "left"])
def hand(request, right_hand, left_hand):
    return right_hand if request.param == "right" else left_hand


def test_jacobians_match_finite_differences(hand):
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = rng.uniform(hand.q_low, hand.q_high)
        kin = hand.kinematics(q)
        eps = 1e-6
        fd_p = np.zeros_like(kin.jac_positions)
        fd_n = np.zeros_like(kin.jac_normals)
        for i in range(16):
            dq = np.zeros(16)
            dq[i] = eps
            plus, minus = hand.kinematics(q + dq, False), hand.kinematics(q - dq, False)
            fd_p[:, :, i] = (plus.positions_m - minus.positions_m) / (2 * eps)
            fd_n[:, :, i] = (plus.normals - minus.normals) / (2 * eps)
        np.testing.assert_allclose(kin.jac_positions, fd_p, atol=1e-8)
        np.testing.assert_allclose(kin.jac_normals, fd_n, atol=1e-8)
        np.testing.assert_allclose(np.linalg.norm(kin.normals, axis=1), 1.0)


def test_palm_frame_of_the_flat_hand(hand):
    """Fingers along +x, pads facing -z, thumb on +y (right) / -y (left): the frame `keypoints` maps to."""
    kin = hand.kinematics(np.zeros(16), False)
    wrist, thumb, fingers = kin.positions_m[0], kin.positions_m[1], kin.positions_m[2:]
    assert np.all(fingers[:, 0] - wrist[0] > 0.25)  # fingertips ahead of the wrist along +x
    np.testing.assert_allclose(kin.normals[1:], np.tile([0.0, 0.0, -1.0], (3, 1)), atol=1e-4)  # model quats ~1e-6 off
    sign = 1.0 if hand.side == "right" else -1.0
    lateral = sign * (fingers[:, 1] - wrist[1])  # index on the thumb side, ring away from it
    assert lateral[0] > 0.03 and lateral[2] < -0.03 and abs(lateral[1]) < 1e-6
    assert sign * (thumb[1] - wrist[1]) > 0.08
    assert len(POINTS) == 5 and len(TIPS) == 4


def test_points_match_the_scene_hand(hand):
    """The hand-only model is the scene's hand: pad sites relative to the palm agree at any q."""
    scene = build_scene_spec(SceneConfig(bimanual=hand.side == "left")).compile()
    data = mujoco.MjData(scene)
    robot = ArmHand.from_model(scene, hand.side)
    q = np.random.default_rng(1).uniform(hand.q_low, hand.q_high)
    data.qpos[robot.qpos_adr[7:]] = q
    mujoco.mj_kinematics(scene, data)
    palm = robot.palm_body_id
    R, p = data.xmat[palm].reshape(3, 3), data.xpos[palm]
    kin = hand.kinematics(q, False)
    for k, site in enumerate(robot.pad_site_ids):  # th, if, mf == TIPS[:3]
        np.testing.assert_allclose(R.T @ (data.site_xpos[site] - p), kin.positions_m[1 + k], atol=1e-9)
        np.testing.assert_allclose(R.T @ data.site_xmat[site].reshape(3, 3)[:, 2], kin.normals[k], atol=1e-9)


def test_ring_face_is_placed_like_the_index_pad(hand):
    """No pad on the ring finger: its face point sits where the index pad sits on its distal link."""
    m, d = hand.model, hand.data
    q = np.random.default_rng(2).uniform(hand.q_low, hand.q_high)
    hand.kinematics(q, False)
    for finger, tip in (("if", 2), ("rf", 4)):
        body = m.body(f"kin:{hand.side}/{finger}_ds").id
        R, p = d.xmat[body].reshape(3, 3), d.xpos[body]
        local = R.T @ (hand.kinematics(q, False).positions_m[tip] - p)
        expected = np.asarray(PADS["if"].centre_ds_m) + PADS["if"].protrusion_m * np.array([-1.0, 0.0, 0.0])
        np.testing.assert_allclose(local, expected, atol=1e-9)
        np.testing.assert_allclose(R.T @ hand.kinematics(q, False).normals[tip - 1], [-1.0, 0.0, 0.0], atol=1e-9)


def test_left_fingers_mirror_the_right(right_hand, left_hand):
    """Same joints, abduction negated: the left fingertips are the right ones reflected in y."""
    q = np.random.default_rng(4).uniform(right_hand.q_low, right_hand.q_high) * 0.8
    q_left = q.copy()
    q_left[[1, 5, 9]] *= -1.0
    right, left = right_hand.kinematics(q, False), left_hand.kinematics(q_left, False)
    rel_right = (right.positions_m[2:] - right.positions_m[0]) * np.array([1.0, -1.0, 1.0])
    np.testing.assert_allclose(left.positions_m[2:] - left.positions_m[0], rel_right, atol=2e-4)
    np.testing.assert_allclose(left.normals[1:], right.normals[1:] * np.array([1.0, -1.0, 1.0]), atol=1e-4)


def test_bad_arguments():
    with pytest.raises(ConfigError, match="side"):
        LeapHandModel("middle")
    with pytest.raises(ConfigError, match="wrist_offset_m"):
        LeapHandModel("right", wrist_offset_m=-0.1)
