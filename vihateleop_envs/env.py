"""The base class of every ViHaTeleop task: simulation, action and observation handling, episodes.

A task subclass writes only its pieces: `_add_objects` (scene), `_reset_objects` (start state),
`_evaluate` (success, failure, reward terms) and, for fragile objects, `_after_physics_step`.

Action space
------------
Absolute joint-position targets, per arm 7 FR3 joints then 16 LEAP joints (`HAND_JOINTS` order):
Box(23,) or Box(46,) float32 (right arm first), bounded by the actuator control ranges (the
joint limits). Targets outside the bounds are clipped; NaN/inf or a wrong shape raise
`InvalidActionError`. Control runs at 20 Hz (`control_dt_s`), physics at 500 Hz.

Observation space
-----------------
Dict of float32 arrays (P pads = 3 per arm, N points, H x W taxels):

| key | shape | unit, frame |
| --- | --- | --- |
| agent_pos | (23,) or (46,) | rad, joint positions in action order |
| point_cloud | (N, 3) | m, robot base frame (bimanual: the frame midway between the bases) |
| point_cloud_rgb | (N, 3) | 0-1, colour of the surface each cloud point lies on (flat, unlit) |
| tactile | (P, H, W) | mm, pad deformation maps, pads thumb, index, middle per arm |
| tactile_points | (P*H*W, 4) | m (xyz, same frame as point_cloud) + mm (deformation) |
| pixels | (h, w, 3) uint8 | front camera image, only with `include_pixels=True` |
| privileged_state | (K,) | ground truth, only with `include_privileged_state=True` (below) |

`privileged_state` is what the sensors only estimate, for diagnostics (a policy given it tells
whether perception limits a task) and for probing what a policy's features hold; it is never a
benchmark input. Layout: per arm the pinch point (3, m; `pinch_point`), then for each body of
the task's `privileged_bodies` its position (3, m) and orientation (quaternion wxyz with w >= 0,
4), then the task's targets (`_privileged_targets`, `privileged_target_dim` numbers, m).

Episode
-------
`reset(seed=...)` seeds `self.np_random`, the only source of randomness, puts the robot at home,
lets the task place its objects, and settles the physics for 0.1 s: the same seed gives
bit-identical observations and, under the same actions, the same episode. `terminated` on
success or on a task failure (breakage, spill); `truncated` at the task's time limit
(`episode_s`) or when the physics goes unstable (NaN state or a MuJoCo warning), with the reason
in `info["truncation_reason"]` and the last valid observation returned.

Info (every step): `is_success`, `failure` (None or a reason), `reward_terms` (the reward is their
sum), `time_s`, and the task's own entries (fragile tasks: `peak_finger_force_n`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import gymnasium as gym
import mujoco
import numpy as np

from vihateleop_envs.episode import Milestone
from vihateleop_envs.errors import ConfigError, InvalidActionError
from vihateleop_envs.grasping import PinchGrasp
from vihateleop_envs.rendering import RenderConfig, SceneRenderer
from vihateleop_envs.robot import ArmHand
from vihateleop_envs.scene import SceneConfig, build_scene_spec
from vihateleop_envs.sensors import PointCloudCamera, PointCloudConfig, TactileConfig, TactileSensor

RewardType = Literal["dense", "sparse"]

_JOINT_MARGIN_RAD = 0.1  # soft joint limits let positions pass the range slightly


@dataclass
class TaskStatus:
    """What a task reports after each control step."""

    success: bool
    failure: str | None = None
    reward_terms: dict[str, float] = field(default_factory=dict)
    """Dense shaping terms; the dense reward is their sum."""
    extra: dict[str, Any] = field(default_factory=dict)


class ViHaTeleopEnv(gym.Env):
    """Base class; see the module docstring for spaces and episodes, each task for the rest."""

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 20}
    task_name: ClassVar[str] = ""
    """The registered name ("PegInHole": Gymnasium id "ViHaTeleop/PegInHole-v0"); empty in base classes."""
    bimanual: ClassVar[bool] = False
    episode_s: ClassVar[float] = 30.0
    retarget_parallelism: ClassVar[bool] = True
    """The teleop retargeter's fingertip-parallelism term for this task (the paper's rule: on for
    pinch grasps, off for power grasps)."""
    task_description: ClassVar[str] = ""
    crop_min_m: ClassVar[tuple[float, float, float]] = PointCloudConfig.crop_min_m
    crop_max_m: ClassVar[tuple[float, float, float]] = PointCloudConfig.crop_max_m
    settle_s: ClassVar[float] = 0.1
    privileged_bodies: ClassVar[tuple[str, ...]] = ()
    privileged_target_dim: ClassVar[int] = 0
    grasps: ClassVar[dict[str, PinchGrasp]] = {}
    """The task's pinch grasps by name (`grasping.PinchGrasp`: width, squeeze, fingers, offset,
    lift), shared by its scripted expert and its synthetic operator."""
    milestones: ClassVar[tuple[Milestone, ...]] = ()
    """The task's stages before success, in order, as reports count them (`episode.Milestone`:
    a progress term above a threshold)."""

    @classmethod
    def episode_steps(cls) -> int:
        """Control steps in the time limit (`episode_s` at the 20 Hz control rate)."""
        return round(cls.episode_s / SceneConfig.control_dt_s)

    def __init__(
        self,
        num_points: int = 512,
        tactile_resolution: tuple[int, int] = (16, 16),
        include_pixels: bool = False,
        pixels_size: tuple[int, int] = (240, 320),
        include_privileged_state: bool = False,
        reward_type: RewardType = "dense",
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 640),
        render_camera: str = "overview",
        menagerie_root: str | None = None,
    ):
        if reward_type not in ("dense", "sparse"):
            raise ConfigError(f"reward_type must be 'dense' or 'sparse', got {reward_type!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.reward_type = reward_type
        self.render_mode = render_mode
        self.include_pixels = include_pixels
        self.include_privileged_state = include_privileged_state
        self.scene_config = SceneConfig(bimanual=self.bimanual, menagerie_root=menagerie_root)
        spec = build_scene_spec(self.scene_config)
        self._add_objects(spec)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.robots = [ArmHand.from_model(self.model, side) for side in self.scene_config.sides]
        self.n_substeps = self.scene_config.n_substeps
        self.control_dt_s = self.scene_config.control_dt_s
        self.max_episode_steps = self.episode_steps()

        rows, cols = tactile_resolution
        self.tactile = TactileSensor(self.model, self.robots, TactileConfig(rows=rows, cols=cols))
        self.camera = PointCloudCamera(
            self.model, PointCloudConfig(num_points=num_points, crop_min_m=self.crop_min_m, crop_max_m=self.crop_max_m)
        )
        self._pixels_renderer = (
            SceneRenderer(self.model, RenderConfig(width=pixels_size[1], height=pixels_size[0], camera="front", geoms="collision"))
            if include_pixels
            else None
        )
        self._renderer = SceneRenderer(
            self.model, RenderConfig(width=render_size[1], height=render_size[0], camera=render_camera)
        )

        low = np.concatenate([r.ctrl_low for r in self.robots]).astype(np.float32)
        high = np.concatenate([r.ctrl_high for r in self.robots]).astype(np.float32)
        self.action_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.observation_space = self._observation_space(num_points, pixels_size if include_pixels else None)

        self._step_count = 0
        self._last_tactile = None
        self._per_step_hook = type(self)._after_physics_step is not ViHaTeleopEnv._after_physics_step
        self._after_compile()
        self._last_obs: dict[str, np.ndarray] | None = None
        self._last_targets = self.home_targets()

    def _observation_space(self, num_points: int, pixels_size: tuple[int, int] | None) -> gym.spaces.Dict:
        """The Dict space of the module docstring's table, for this env's sensors and options."""
        low, high = self.action_space.low, self.action_space.high
        P, (rows, cols) = self.tactile.n_pads, (self.tactile.config.rows, self.tactile.config.cols)
        gel_max = self.tactile.config.gel.gel_thickness_mm
        crop_lo = np.broadcast_to(np.asarray(self.crop_min_m, np.float32), (num_points, 3))
        crop_hi = np.broadcast_to(np.asarray(self.crop_max_m, np.float32), (num_points, 3))
        taxel_lo = np.tile(np.array([-2.0, -2.0, -2.0, 0.0], np.float32), (P * rows * cols, 1))
        taxel_hi = np.tile(np.array([2.0, 2.0, 2.0, gel_max], np.float32), (P * rows * cols, 1))
        spaces = {
            "agent_pos": gym.spaces.Box(low - _JOINT_MARGIN_RAD, high + _JOINT_MARGIN_RAD, dtype=np.float32),
            "point_cloud": gym.spaces.Box(crop_lo.copy(), crop_hi.copy(), dtype=np.float32),
            "point_cloud_rgb": gym.spaces.Box(0.0, 1.0, shape=(num_points, 3), dtype=np.float32),
            "tactile": gym.spaces.Box(0.0, gel_max, shape=(P, rows, cols), dtype=np.float32),
            "tactile_points": gym.spaces.Box(taxel_lo, taxel_hi, dtype=np.float32),
        }
        if pixels_size is not None:
            spaces["pixels"] = gym.spaces.Box(0, 255, shape=(*pixels_size, 3), dtype=np.uint8)
        if self.include_privileged_state:
            dim = 3 * len(self.robots) + 7 * len(self.privileged_bodies) + self.privileged_target_dim
            spaces["privileged_state"] = gym.spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)
        return gym.spaces.Dict(spaces)

    # ----------------------------------------------------------------- task hooks
    def _add_objects(self, spec: mujoco.MjSpec) -> None:
        """Add the task's objects to the scene spec."""
        raise NotImplementedError

    def _reset_objects(self, rng: np.random.Generator) -> None:
        """Place the objects for a new episode (write `self.data.qpos` of their free joints)."""
        raise NotImplementedError

    def _evaluate(self) -> TaskStatus:
        """Success, failure and reward terms of the current state (called after each control step)."""
        raise NotImplementedError

    def update_status(self) -> TaskStatus:
        """Advance the task's memory (hold timers, placing order) by one control step and return
        its verdict on the current state; `step` calls it once per step, so call it yourself only
        where you drive the physics without `step`."""
        return self._evaluate()

    def _privileged_targets(self) -> np.ndarray:
        """The task's goal positions for `privileged_state` (`privileged_target_dim` numbers, m)."""
        return np.zeros(0)

    def _after_compile(self) -> None:
        """Look up the task's model elements once (ids, index arrays)."""

    def _after_reset(self) -> None:
        """Clear per-episode task state (after the settle, before the first observation)."""

    def _after_physics_step(self) -> None:
        """Called after every physics step (500 Hz): per-step checks such as break forces."""

    # ----------------------------------------------------------------- helpers
    def body_id(self, name: str) -> int:
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if bid < 0:
            raise ConfigError(f"body {name!r} does not exist")
        return bid

    def set_object_pose(self, name: str, pos_m, quat_wxyz=(1.0, 0.0, 0.0, 0.0)) -> None:
        """Teleport a free object (at rest) and recompute the kinematics."""
        joint = self.model.joint(name)
        adr, dof = joint.qposadr[0], joint.dofadr[0]
        self.data.qpos[adr : adr + 3] = pos_m
        self.data.qpos[adr + 3 : adr + 7] = np.asarray(quat_wxyz, float) / np.linalg.norm(quat_wxyz)
        self.data.qvel[dof : dof + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def move_fixture(self, name: str, pos_m, quat_wxyz=(1.0, 0.0, 0.0, 0.0)) -> None:
        """Move a static body (welded to the world) by editing the model; call from `_reset_objects`."""
        bid = self.body_id(name)
        self.model.body_pos[bid] = pos_m
        self.model.body_quat[bid] = np.asarray(quat_wxyz, float) / np.linalg.norm(quat_wxyz)
        mujoco.mj_kinematics(self.model, self.data)

    def resize_box(self, geom: str, half_m, pos_m=None) -> None:
        """Give a box geom new half-sizes (and optionally a new position in its body frame) by
        editing the model, with its bounding sphere and box; call from `_reset_objects`. The
        geom's mass and inertia stay as compiled."""
        gid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, geom)
        if gid < 0:
            raise ConfigError(f"geom {geom!r} does not exist")
        if self.model.geom_type[gid] != mujoco.mjtGeom.mjGEOM_BOX:
            raise ConfigError(f"geom {geom!r} is not a box")
        half = np.asarray(half_m, float)
        if half.shape != (3,) or not np.all(half > 0):
            raise ConfigError(f"a box needs three positive half-sizes, got {half_m!r}")
        self.model.geom_size[gid] = half
        self.model.geom_aabb[gid, 3:] = half
        self.model.geom_rbound[gid] = float(np.linalg.norm(half))
        if pos_m is not None:
            self.model.geom_pos[gid] = pos_m
        mujoco.mj_kinematics(self.model, self.data)

    def episode_grasp(self, name: str) -> PinchGrasp:
        """The grasp-table entry `name` for this episode's object: the table's, unless the task
        varies the object's size between episodes (then its width is this episode's)."""
        return self.grasps[name]

    def object_speed(self, name: str) -> float:
        """Linear speed (m/s) of a free object, from its free joint."""
        dof = self.model.joint(name).dofadr[0]
        return float(np.linalg.norm(self.data.qvel[dof : dof + 3]))

    def object_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation matrix of a body."""
        bid = self.body_id(name)
        return self.data.xpos[bid].copy(), self.data.xmat[bid].reshape(3, 3).copy()

    def pinch_point(self, arm: int = 0) -> np.ndarray:
        """Midpoint between an arm's thumb pad and its index/middle pads (world frame, m)."""
        sites = self.robots[arm].pad_site_ids
        thumb, index, middle = self.data.site_xpos[sites]
        return (thumb + (index + middle) / 2) / 2

    def privileged_state(self) -> np.ndarray:
        """Ground truth for diagnostics, (K,) float32; layout in the module docstring."""
        parts = [self.pinch_point(arm) for arm in range(len(self.robots))]
        for name in self.privileged_bodies:
            bid = self.body_id(name)
            quat = self.data.xquat[bid]
            parts += [self.data.xpos[bid], quat if quat[0] >= 0 else -quat]
        parts.append(self._privileged_targets())
        return np.concatenate(parts).astype(np.float32)

    @property
    def last_targets(self) -> np.ndarray:
        """The joint targets of the last step (clipped), or home right after a reset."""
        return self._last_targets.copy()

    def home_targets(self) -> np.ndarray:
        return np.concatenate([r.home() for r in self.robots])

    def joint_positions(self) -> np.ndarray:
        return np.concatenate([r.joint_positions(self.data) for r in self.robots])

    @property
    def time_s(self) -> float:
        return self._step_count * self.control_dt_s

    # ----------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        for robot in self.robots:
            robot.set_joint_positions(self.model, self.data, robot.home())
        self._reset_objects(self.np_random)
        mujoco.mj_forward(self.model, self.data)
        self._last_targets = self.home_targets()
        mujoco.mj_step(self.model, self.data, nstep=round(self.settle_s / self.model.opt.timestep))
        self._step_count = 0
        self._after_reset()
        obs = self._observe()
        self._last_obs = obs
        status = self.update_status()
        return obs, self._info(status)

    def step(self, action):
        targets = self._validate_action(action)
        self._last_targets = targets
        offset = 0
        for robot in self.robots:
            robot.apply_targets(self.data, targets[offset : offset + robot.n_joints])
            offset += robot.n_joints
        if self._per_step_hook:
            for _ in range(self.n_substeps):
                mujoco.mj_step(self.model, self.data)
                self._after_physics_step()
        else:
            mujoco.mj_step(self.model, self.data, nstep=self.n_substeps)
        unstable = self._instability()  # warnings and NaN persist, so once per control step suffices
        self._step_count += 1
        if unstable:
            status = TaskStatus(success=False, failure=None)
            info = self._info(status)
            info["truncation_reason"] = unstable
            return self._last_obs, 0.0, False, True, info
        obs = self._observe()
        self._last_obs = obs
        status = self.update_status()
        reward = float(status.success) if self.reward_type == "sparse" else float(sum(status.reward_terms.values()))
        terminated = status.success or status.failure is not None
        truncated = not terminated and self._step_count >= self.max_episode_steps
        info = self._info(status)
        if truncated:
            info["truncation_reason"] = "time_limit"
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode == "rgb_array":
            return self._renderer.render(self.data)
        return None

    def close(self) -> None:
        self._renderer.close()
        if self._pixels_renderer is not None:
            self._pixels_renderer.close()

    # ----------------------------------------------------------------- internals
    def _validate_action(self, action) -> np.ndarray:
        action = np.asarray(action, dtype=float)
        expected = self.action_space.shape
        if action.shape != expected:
            raise InvalidActionError(f"action must have shape {expected} (arm 7 + hand 16 per arm), got {action.shape}")
        if not np.all(np.isfinite(action)):
            raise InvalidActionError(f"action holds NaN or inf at indices {np.flatnonzero(~np.isfinite(action)).tolist()}")
        return np.clip(action, self.action_space.low, self.action_space.high)

    def _instability(self) -> str | None:
        warnings = [w for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)
                    if self.data.warning[w].number > 0]  # fmt: skip
        if warnings:
            return f"physics_unstable: MuJoCo warning {warnings[0].name} at t = {self.data.time:.3f} s"
        if not (np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))):
            return f"physics_unstable: non-finite state at t = {self.data.time:.3f} s"
        return None

    def _observe(self) -> dict[str, np.ndarray]:
        reading = self.tactile.read(self.data)
        cloud, cloud_rgb = self.camera.read_coloured(self.data)
        obs = {
            "agent_pos": self.joint_positions().astype(np.float32),
            "point_cloud": cloud,
            "point_cloud_rgb": cloud_rgb,
            "tactile": reading.deformation_mm,
            "tactile_points": reading.points,
        }
        self._last_tactile = reading
        if self._pixels_renderer is not None:
            obs["pixels"] = self._pixels_renderer.render(self.data)
        if self.include_privileged_state:
            obs["privileged_state"] = self.privileged_state()
        return obs

    def _info(self, status: TaskStatus) -> dict[str, Any]:
        info = {
            "is_success": bool(status.success),
            "failure": status.failure,
            "reward_terms": dict(status.reward_terms),
            "time_s": self.time_s,
            "pad_force_n": self._last_tactile.force_n.copy() if self._last_tactile is not None else None,
        }
        info.update(status.extra)
        return info
