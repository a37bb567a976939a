"""Arm teleoperation: relative wrist-pose mapping, workspace clamp, IK with hold-last-valid.

Relative pose mapping
---------------------
All poses are expressed in the arm's base frame (see `frames.py`). At engagement the operator's
wrist pose T_w0 = T_base_wrist(t0) (tracker reading through `TrackerCalibration`) and the
robot's end-effector pose T_ee0 (the FR3 flange site `attachment_site`; at the first engagement
the nominal home posture, afterwards the pose of the last command) become the references. A
later wrist pose T_w maps to the target

    p_target = clamp_box(p_ee0 + s (p_w - p_w0)),      R_target = (R_w R_w0^T) R_ee0,

s the translation scale. This is the relative mapping T_target = T_ee0 (T_w0^-1 T_w) with the wrist frame
re-anchored at engagement so that its axes coincide with the end effector's
(T_w := T_base_wrist R_align, R_align = R_w0^T R_ee0 fixed at engagement): the relative
transform then multiplies T_ee0 on the right, yet the operator's motion is reproduced along
the *base* axes whatever way the operator's wrist happened to point at engagement (moving the
hand 5 cm along base x moves the flange 5 s cm along base x; turning the wrist 10 degrees about
base z turns the flange 10 degrees about base z, about its own centre).

Workspace and IK
----------------
The target position is clamped to an axis-aligned box in the base frame (`WorkspaceBox`); the
orientation is not clamped. Joint targets come from damped-least-squares IK
(`kinematics.solve_arm_ik`, joint limits enforced by clamping, warm-started from the last
command) on a robot-only copy of the scene model. If the IK does not reach the target within
tolerance -- which includes every target that would need a joint past its limit -- the last
valid command is held and the step reports `ik_failed`. A successful solution is applied at
most `max_joint_step_rad` per joint per command (`rate_limited`), so even a target far from
the last command (after a hold, say) is approached without a jump.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.kinematics import solve_arm_ik
from vihateleop_envs.robot import ArmHand
from vihateleop_envs.scene import SceneConfig, Side, arm_home_rad, build_scene_spec
from vihateleop_envs.teleop.frames import Pose, TrackerCalibration, rotation_angle_rad


@dataclass(frozen=True)
class WorkspaceBox:
    """Axis-aligned box in the arm's base frame bounding the flange target (m).

    The default spans the table area of the tasks with the hand above the table top (the pads
    hang about 0.15-0.2 m below the flange). With the flange pointing down, the FR3 does not
    reach every corner (e.g. x = 0.7 m at y = +-0.35 m, z = 0.2 m): there the IK fails and the
    command holds.
    """

    low_m: tuple[float, float, float] = (0.25, -0.35, 0.20)
    high_m: tuple[float, float, float] = (0.70, 0.35, 0.70)

    def __post_init__(self) -> None:
        low, high = np.asarray(self.low_m, float), np.asarray(self.high_m, float)
        if low.shape != (3,) or high.shape != (3,) or not np.all(np.isfinite(low)) or not np.all(np.isfinite(high)):
            raise ConfigError(f"workspace bounds must be 3 finite numbers each, got {self.low_m!r}, {self.high_m!r}")
        if not np.all(low < high):
            raise ConfigError(f"workspace low_m must be below high_m on every axis, got {self.low_m!r}, {self.high_m!r}")

    def clamp(self, pos_m: np.ndarray) -> tuple[np.ndarray, bool]:
        """The position clamped into the box, and whether it had to be."""
        clamped = np.clip(pos_m, self.low_m, self.high_m)
        return clamped, bool(np.any(clamped != pos_m))

    def contains(self, pos_m: np.ndarray, tol_m: float = 1e-9) -> bool:
        return bool(np.all(pos_m >= np.asarray(self.low_m) - tol_m) and np.all(pos_m <= np.asarray(self.high_m) + tol_m))


@dataclass(frozen=True)
class ArmMappingConfig:
    """Arm teleoperation settings.

    Attributes:
        translation_scale: s, robot translation per operator translation.
        workspace: the box the flange target is clamped to (base frame).
        calibration: tracker frame -> base frame.
        ik_max_iterations: IK iteration cap per command.
        ik_pos_tol_m, ik_rot_tol_rad: IK success tolerances.
        max_joint_step_rad: largest change of any arm joint from one command to the next.
    """

    translation_scale: float = 1.0
    workspace: WorkspaceBox = field(default_factory=WorkspaceBox)
    calibration: TrackerCalibration = field(default_factory=TrackerCalibration)
    ik_max_iterations: int = 100
    ik_pos_tol_m: float = 1e-3
    ik_rot_tol_rad: float = 1e-2
    max_joint_step_rad: float = 0.25

    def __post_init__(self) -> None:
        if not (np.isfinite(self.translation_scale) and self.translation_scale > 0):
            raise ConfigError(f"translation_scale must be > 0, got {self.translation_scale!r}")
        if not isinstance(self.workspace, WorkspaceBox):
            raise ConfigError(f"workspace must be a WorkspaceBox, got {type(self.workspace).__name__}")
        if not isinstance(self.calibration, TrackerCalibration):
            raise ConfigError(f"calibration must be a TrackerCalibration, got {type(self.calibration).__name__}")
        if not isinstance(self.ik_max_iterations, int) or self.ik_max_iterations < 1:
            raise ConfigError(f"ik_max_iterations must be an integer >= 1, got {self.ik_max_iterations!r}")
        for name in ("ik_pos_tol_m", "ik_rot_tol_rad", "max_joint_step_rad"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class ArmCommand:
    """One arm command and how it came about.

    Attributes:
        q_arm: FR3 joint targets (7,), rad.
        target: the mapped flange target (base frame) after clamping; None while disengaged.
        clamped: the target position was moved into the workspace box.
        ik_failed: IK did not reach the target; `q_arm` is the last valid command.
        rate_limited: the IK solution was further than `max_joint_step_rad` and was approached.
        pos_err_m, rot_err_rad: residual of the IK solution (nan when not solved).
    """

    q_arm: np.ndarray
    target: Pose | None
    clamped: bool = False
    ik_failed: bool = False
    rate_limited: bool = False
    pos_err_m: float = float("nan")
    rot_err_rad: float = float("nan")

    def info(self) -> dict:
        return {
            "engaged": self.target is not None,
            "clamped": self.clamped,
            "ik_failed": self.ik_failed,
            "rate_limited": self.rate_limited,
            "ik_pos_err_m": self.pos_err_m,
            "ik_rot_err_rad": self.rot_err_rad,
        }


class ArmTeleop:
    """Maps one operator wrist stream to FR3 joint targets (module docstring).

    Args:
        side: the arm ("right" or "left").
        bimanual: whether the scene has two arms (sets where this arm's base stands).
        config: mapping settings.
        menagerie_root: Menagerie folder (None: $MENAGERIE_ROOT or the package cache).
    """

    def __init__(self, side: Side = "right", bimanual: bool = False, config: ArmMappingConfig | None = None, menagerie_root=None):
        if side not in ("right", "left") or (side == "left" and not bimanual):
            raise ConfigError(f"side must be 'right' (or 'left' with bimanual=True), got {side!r} (bimanual={bimanual})")
        self.side: Side = side
        self.config = config or ArmMappingConfig()
        scene = SceneConfig(bimanual=bimanual, menagerie_root=menagerie_root)
        self.model = build_scene_spec(scene).compile()
        self._data = mujoco.MjData(self.model)
        self.robot = ArmHand.from_model(self.model, side)
        self.base_in_world_m = scene.base_pos_m(side)
        """The base frame is the world frame translated here (both face +x)."""
        self.q_home = arm_home_rad(side)
        self.q_low = self.model.jnt_range[self.robot.joint_ids[:7], 0].copy()
        self.q_high = self.model.jnt_range[self.robot.joint_ids[:7], 1].copy()
        self._q_cmd = self.q_home.copy()
        self._T_w0: Pose | None = None
        self._T_ee0: Pose | None = None

    # ------------------------------------------------------------------ kinematics
    def flange_pose(self, q_arm: np.ndarray) -> Pose:
        """Flange pose T_base_ee at arm joints `q_arm` (7,), base frame."""
        d = self._data
        d.qpos[self.robot.qpos_adr[:7]] = q_arm
        mujoco.mj_kinematics(self.model, d)
        site = self.robot.flange_site_id
        return Pose.from_rotation(d.site_xpos[site] - self.base_in_world_m, d.site_xmat[site].reshape(3, 3))

    @property
    def nominal_pose(self) -> Pose:
        """Flange pose at the home posture (the reference of the first engagement)."""
        return self.flange_pose(self.q_home)

    @property
    def command(self) -> np.ndarray:
        """The last valid arm command (7,), rad; a copy."""
        return self._q_cmd.copy()

    @property
    def engaged(self) -> bool:
        return self._T_w0 is not None

    # ------------------------------------------------------------------ state
    def reset(self, q_arm: np.ndarray | None = None) -> None:
        """Disengage and set the held command (default: home)."""
        self._q_cmd = self.q_home.copy() if q_arm is None else np.clip(np.asarray(q_arm, float), self.q_low, self.q_high)
        self._T_w0 = None
        self._T_ee0 = None

    def engage(self, T_tracker_wrist: Pose) -> None:
        """Take the current wrist pose and the current command's flange pose as references."""
        self._T_w0 = self.config.calibration.to_base(T_tracker_wrist)
        self._T_ee0 = self.flange_pose(self._q_cmd)

    def disengage(self) -> None:
        """Stop following the wrist; the last command is held."""
        self._T_w0 = None
        self._T_ee0 = None

    # ------------------------------------------------------------------ mapping
    def target_pose(self, T_tracker_wrist: Pose) -> tuple[Pose, bool]:
        """The clamped flange target (base frame) for a wrist reading, and whether it was clamped.

        Raises:
            ConfigError: when not engaged.
        """
        if self._T_w0 is None or self._T_ee0 is None:
            raise ConfigError("ArmTeleop.target_pose needs engage() first")
        T_w = self.config.calibration.to_base(T_tracker_wrist)
        R_delta = T_w.rotation @ self._T_w0.rotation.T
        pos = self._T_ee0.pos_m + self.config.translation_scale * (T_w.pos_m - self._T_w0.pos_m)
        pos, clamped = self.config.workspace.clamp(pos)
        return Pose.from_rotation(pos, R_delta @ self._T_ee0.rotation), clamped

    def step(self, T_tracker_wrist: Pose | None) -> ArmCommand:
        """The next arm command for a wrist reading (None, or not engaged: hold)."""
        if T_tracker_wrist is None or not self.engaged:
            return ArmCommand(self._q_cmd.copy(), None)
        target, clamped = self.target_pose(T_tracker_wrist)
        return self.reach(target, clamped)

    def reach(self, target: Pose, clamped: bool = False) -> ArmCommand:
        """The next arm command towards a flange target (base frame): IK warm-started from the last
        command, the last valid command held where it fails, the step rate-limited (module
        docstring). `clamped` says whether `target` was already moved into the workspace box, for
        the command's record. A policy that acts in flange poses goes through here, as the operator does."""
        c = self.config
        q_init = np.concatenate([self._q_cmd, np.zeros(16)])
        result = solve_arm_ik(
            self.model, self.robot, q_init, self.robot.flange_site_id,
            target.pos_m + self.base_in_world_m, target.rotation,
            max_iters=c.ik_max_iterations, pos_tol_m=c.ik_pos_tol_m, rot_tol_rad=c.ik_rot_tol_rad, scratch=self._data,
        )  # fmt: skip
        within = bool(np.all(result.q_arm >= self.q_low) and np.all(result.q_arm <= self.q_high))
        if not (result.success and within and np.all(np.isfinite(result.q_arm))):
            return ArmCommand(self._q_cmd.copy(), target, clamped, True, False, result.pos_err_m, result.rot_err_rad)
        delta = result.q_arm - self._q_cmd
        limited = bool(np.max(np.abs(delta)) > c.max_joint_step_rad)
        self._q_cmd = self._q_cmd + np.clip(delta, -c.max_joint_step_rad, c.max_joint_step_rad)
        return ArmCommand(self._q_cmd.copy(), target, clamped, False, limited, result.pos_err_m, result.rot_err_rad)


def pose_error(a: Pose, b: Pose) -> tuple[float, float]:
    """(position m, rotation rad) difference of two poses."""
    return float(np.linalg.norm(a.pos_m - b.pos_m)), rotation_angle_rad(a.rotation.T @ b.rotation)
