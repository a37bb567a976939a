"""The policy's action space: FR3 joint targets, or the flange pose the teleoperation's IK reaches.

The environments take joint targets (FR3 7 then LEAP 16, rad). With `action_space="flange"` the
policy predicts instead what the operator commands through the teleoperation stack: the arm's
flange target in the arm's base frame (`ArmTeleop`'s frame), position p (m) and orientation as
the first two columns of its rotation R (the continuous 6-D representation of Zhou et al., CVPR
2019), then the hand's joint targets:

    a = [p (3), R e_x (3), R e_y (3), q_hand (16)]                       (25,)

Training reads the demonstrations' arm joint targets through forward kinematics
(`FlangeKinematics.actions`); the state becomes the current flange pose, the hand joints and the
arm joints, [p, R e_x, R e_y, q_hand, q_arm] (32,) (`FlangeKinematics.state`), so that its first
25 columns line up with the action's, as the joint state lines up with joint actions (without the
arm joints, (25,), where training moves the scene: `augmentation.py`). At rollout
each env has its own `ArmTeleop`, whose `reach` turns the predicted pose into joint targets as
the teleoperation did for the operator: IK warm-started from the last command, the last valid
command held where IK fails, the step rate-limited (`FlangeActionDecoder`). The operator's
workspace box is not applied: the scripted experts' demonstrations leave it, and a policy's
targets stay within its demonstrations' range (the normalised samples are clipped to [-1, 1]). R is
rebuilt from the two predicted columns r1, r2 by Gram-Schmidt:

    x = r1 / |r1|,   y = (r2 - (x . r2) x) / |r2 - (x . r2) x|,   z = x × y.

Why: where a held object must go (the cube over the tower) is a position in the base frame that
the point cloud shows almost directly (the base frame is the world frame translated); in joint
space the same target is the arm's inverse kinematics of it, a nonlinear map the policy would have
to learn from a hundred demonstrations.
"""

from __future__ import annotations

import numpy as np

ARM_JOINTS = 7
JOINTS = 23
"""FR3 + LEAP joint targets of one arm-hand: what the environments take."""
POSE_DIM = 9
FLANGE_ACTION_DIM = POSE_DIM + JOINTS - ARM_JOINTS
FLANGE_STATE_DIM = POSE_DIM + JOINTS
ACTION_SPACES = ("joints", "flange")


def joint_targets(policy_config: dict) -> int:
    """How many joint targets a policy sends the env, from its saved `config.json` (a flange-space
    policy's actions are decoded into one arm-hand's)."""
    if policy_config.get("action_space", "joints") == "flange":
        return JOINTS
    return int(policy_config["output_features"]["action"]["shape"][0])


def rotation_from_6d(r6: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from the 6-D representation (..., 6) = (R e_x, R e_y), by
    Gram-Schmidt (module docstring); the columns need not be unit or orthogonal."""
    r6 = np.asarray(r6, dtype=float)
    x = r6[..., 0:3] / np.linalg.norm(r6[..., 0:3], axis=-1, keepdims=True)
    y = r6[..., 3:6] - np.sum(x * r6[..., 3:6], axis=-1, keepdims=True) * x
    y = y / np.linalg.norm(y, axis=-1, keepdims=True)
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def _check_joints(values: np.ndarray, what: str) -> np.ndarray:
    values = np.asarray(values)
    if values.ndim != 2 or values.shape[1] != JOINTS:
        raise ValueError(f"the flange action space is for one FR3 + LEAP arm-hand: {what} must be (N, {JOINTS}), "
                         f"got {values.shape}")  # fmt: skip
    return values


class FlangeKinematics:
    """Forward kinematics of the right arm's flange in its base frame, on the teleoperation's own
    robot model (`ArmTeleop`): the demonstrations' joint columns in flange terms."""

    def __init__(self, menagerie_root=None):
        from vihateleop_envs.teleop.arm import ArmTeleop

        self.arm = ArmTeleop("right", menagerie_root=menagerie_root)

    def poses(self, q_arm: np.ndarray) -> np.ndarray:
        """Flange poses [p, R e_x, R e_y] (N, 9) of arm joint rows (N, 7), base frame."""
        out = np.empty((len(q_arm), POSE_DIM))
        for i, q in enumerate(np.asarray(q_arm, dtype=float)):
            T = self.arm.flange_pose(q)
            R = T.rotation
            out[i] = np.concatenate([T.pos_m, R[:, 0], R[:, 1]])
        return out

    def actions(self, joint_actions: np.ndarray) -> np.ndarray:
        """Joint targets (N, 23) -> flange actions (N, 25) (module docstring), in their dtype."""
        a = _check_joints(joint_actions, "actions")
        return np.concatenate([self.poses(a[:, :ARM_JOINTS]), a[:, ARM_JOINTS:]], axis=1).astype(a.dtype)

    def state(self, joint_state: np.ndarray, arm_joints: bool = True) -> np.ndarray:
        """Joint positions (N, 23) -> flange state (N, 32): flange pose, hand joints, arm joints
        (without `arm_joints`, (N, 25))."""
        s = _check_joints(joint_state, "states")
        parts = [self.poses(s[:, :ARM_JOINTS]), s[:, ARM_JOINTS:]] + ([s[:, :ARM_JOINTS]] if arm_joints else [])
        return np.concatenate(parts, axis=1).astype(s.dtype)


class FlangeActionDecoder:
    """Flange actions of a batch of envs -> joint targets, each env through its own `ArmTeleop`
    (module docstring). `reset()` at new episodes; each env's first command starts from its
    observed arm joints. `ik_failures` counts, per env, the steps whose command was held;
    `kinematics` gives the policy's state from the envs' joints."""

    def __init__(self, n_envs: int, menagerie_root=None):
        from vihateleop_envs.teleop.arm import ArmTeleop

        self.kinematics = FlangeKinematics(menagerie_root)
        self.arms = [ArmTeleop("right", menagerie_root=menagerie_root) for _ in range(n_envs)]
        self.reset()

    def reset(self) -> None:
        self._started = [False] * len(self.arms)
        self.ik_failures = np.zeros(len(self.arms), dtype=int)

    def decode(self, actions: np.ndarray, joint_state: np.ndarray) -> np.ndarray:
        """Flange actions (W, 25) and the envs' joint positions (W, 23) -> joint targets (W, 23)."""
        from vihateleop_envs.teleop.frames import Pose

        actions = np.asarray(actions, dtype=float)
        if actions.shape != (len(self.arms), FLANGE_ACTION_DIM):
            raise ValueError(f"expected flange actions of shape ({len(self.arms)}, {FLANGE_ACTION_DIM}), got {actions.shape}")
        joint_state = _check_joints(joint_state, "states")
        bad = np.flatnonzero(~np.isfinite(actions).all(axis=1))
        if len(bad):
            raise ValueError(f"the policy's flange actions for envs {bad.tolist()} are not finite: {actions[bad[0]].tolist()}")
        R = rotation_from_6d(actions[:, 3:POSE_DIM])
        out = np.empty((len(self.arms), JOINTS))
        for i, arm in enumerate(self.arms):
            if not self._started[i]:
                arm.reset(joint_state[i, :ARM_JOINTS])
                self._started[i] = True
            command = arm.reach(Pose.from_rotation(actions[i, :3], R[i]))
            self.ik_failures[i] += command.ik_failed
            out[i] = np.concatenate([command.q_arm, actions[i, POSE_DIM:]])
        return out
