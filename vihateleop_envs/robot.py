"""Index of the robot elements of a compiled scene: joints, actuators, pads, per side."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from vihateleop_envs.errors import ConfigError, InvalidActionError
from vihateleop_envs.scene import ARM_JOINTS, HAND_JOINTS, PAD_FINGERS, Side, arm_home_rad


def _ids(model: mujoco.MjModel, obj: mujoco.mjtObj, names: list[str]) -> np.ndarray:
    ids = []
    for name in names:
        i = mujoco.mj_name2id(model, obj, name)
        if i < 0:
            raise ConfigError(f"{obj.name[6:].lower()} {name!r} does not exist in the compiled scene")
        ids.append(i)
    return np.asarray(ids, dtype=np.int64)


@dataclass(frozen=True)
class ArmHand:
    """One FR3 + LEAP Hand: where its joints, actuators and pads live in the model.

    `joint_ids`, `qpos_adr`, `dof_adr` and `actuator_ids` list arm joints 1-7 then the 16 hand
    joints in `HAND_JOINTS` order: this is the 23-vector of `agent_pos` and of the action.
    Pads follow `PAD_FINGERS` (thumb, index, middle).
    """

    side: Side
    joint_ids: np.ndarray
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator_ids: np.ndarray
    ctrl_low: np.ndarray
    ctrl_high: np.ndarray
    pad_geom_ids: np.ndarray
    pad_site_ids: np.ndarray
    pad_body_ids: np.ndarray
    base_body_id: int
    palm_body_id: int
    flange_site_id: int
    body_ids: np.ndarray
    """Every body of this arm and hand (for excluding the robot from object queries)."""

    @property
    def n_joints(self) -> int:
        return len(self.joint_ids)

    @classmethod
    def from_model(cls, model: mujoco.MjModel, side: Side) -> "ArmHand":
        names = [f"{side}/{j}" for j in ARM_JOINTS + HAND_JOINTS]
        joint_ids = _ids(model, mujoco.mjtObj.mjOBJ_JOINT, names)
        actuator_names = [f"{side}/{j}" for j in ARM_JOINTS] + [f"{side}/{j}_act" for j in HAND_JOINTS]
        actuator_ids = _ids(model, mujoco.mjtObj.mjOBJ_ACTUATOR, actuator_names)
        pads = [f"{side}/{f}_pad" for f in PAD_FINGERS]
        pad_geom_ids = _ids(model, mujoco.mjtObj.mjOBJ_GEOM, pads)
        base_id = int(_ids(model, mujoco.mjtObj.mjOBJ_BODY, [f"{side}/base"])[0])
        body_ids = [b for b in range(model.nbody) if _has_ancestor(model, b, base_id)]
        return cls(
            side=side,
            joint_ids=joint_ids,
            qpos_adr=model.jnt_qposadr[joint_ids].copy(),
            dof_adr=model.jnt_dofadr[joint_ids].copy(),
            actuator_ids=actuator_ids,
            ctrl_low=model.actuator_ctrlrange[actuator_ids, 0].copy(),
            ctrl_high=model.actuator_ctrlrange[actuator_ids, 1].copy(),
            pad_geom_ids=pad_geom_ids,
            pad_site_ids=_ids(model, mujoco.mjtObj.mjOBJ_SITE, pads),
            pad_body_ids=model.geom_bodyid[pad_geom_ids].copy(),
            base_body_id=base_id,
            palm_body_id=int(_ids(model, mujoco.mjtObj.mjOBJ_BODY, [f"{side}/palm"])[0]),
            flange_site_id=int(_ids(model, mujoco.mjtObj.mjOBJ_SITE, [f"{side}/attachment_site"])[0]),
            body_ids=np.asarray(body_ids, dtype=np.int64),
        )

    def joint_positions(self, data: mujoco.MjData) -> np.ndarray:
        """Arm (7) + hand (16) joint positions, rad."""
        return data.qpos[self.qpos_adr].copy()

    def set_joint_positions(self, model: mujoco.MjModel, data: mujoco.MjData, q: np.ndarray) -> None:
        """Teleport the joints to `q` at rest with matching servo targets (for resets)."""
        q = np.asarray(q, dtype=float)
        data.qpos[self.qpos_adr] = q
        data.qvel[self.dof_adr] = 0.0
        data.ctrl[self.actuator_ids] = np.clip(q, self.ctrl_low, self.ctrl_high)

    def home(self) -> np.ndarray:
        """Home posture: FR3 `home` (mirrored for the left arm), hand open and flat."""
        return np.concatenate([arm_home_rad(self.side), np.zeros(len(HAND_JOINTS))])

    def apply_targets(self, data: mujoco.MjData, targets: np.ndarray) -> np.ndarray:
        """Write joint-position targets (23,) to the servos, clipped to the limits; returns them clipped.

        Raises:
            InvalidActionError: wrong shape or non-finite values.
        """
        targets = np.asarray(targets, dtype=float)
        if targets.shape != (self.n_joints,):
            raise InvalidActionError(
                f"{self.side} joint targets must have shape ({self.n_joints},) (arm 7 + hand 16), got {targets.shape}"
            )
        if not np.all(np.isfinite(targets)):
            bad = [i for i in range(self.n_joints) if not np.isfinite(targets[i])]
            raise InvalidActionError(f"{self.side} joint targets hold NaN or inf at indices {bad}")
        clipped = np.clip(targets, self.ctrl_low, self.ctrl_high)
        data.ctrl[self.actuator_ids] = clipped
        return clipped


def _has_ancestor(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = int(model.body_parentid[body])
    return False
