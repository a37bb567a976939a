"""Rigid transforms, quaternions (wxyz) and the tracker-to-robot calibration.

Conventions, stated once and used by the whole teleoperation stack
------------------------------------------------------------------
- A pose `T_a_b` is frame b expressed in frame a: p_a = T_a_b p_b = R_a_b p_b + t_a_b.
  Composition reads left to right, `T_a_c = T_a_b @ T_b_c`.
- Quaternions are unit wxyz (MuJoCo's order), `quat_wxyz = (w, x, y, z)`, and rotate vectors
  actively: q p q*. `Pose` keeps the sign with w >= 0 so equal rotations print equally.
- Positions are in metres (`_m`), angles in radians (`_rad`).
- Frames: `tracker` is the operator-tracking frame (the Vive's world or a camera frame); `base`
  is one robot arm's base frame (x forward over the table, z up); `world` is the MuJoCo world
  (the base frame of a single arm; bimanual: midway between the bases, see `scene.py`).
  `TrackerCalibration` holds T_base_tracker, the only link between operator and robot frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from vihateleop_envs import rotations
from vihateleop_envs.errors import ConfigError


def _vec(values, n: int, name: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be {n} finite numbers, got {values!r}")
    return arr


def normalise_quat(quat_wxyz) -> np.ndarray:
    """Unit quaternion with w >= 0.

    Raises:
        ConfigError: not 4 finite numbers, or of norm ~0.
    """
    q = _vec(quat_wxyz, 4, "quat_wxyz")
    norm = float(np.linalg.norm(q))
    if norm < 1e-9:
        raise ConfigError(f"quat_wxyz must have non-zero norm, got {quat_wxyz!r}")
    q = q / norm
    return -q if q[0] < 0 else q


def quat_to_mat(quat_wxyz) -> np.ndarray:
    """Rotation matrix (3, 3) of a wxyz quaternion."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, normalise_quat(quat_wxyz))
    return R.reshape(3, 3)


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit wxyz quaternion (w >= 0) of a rotation matrix."""
    return normalise_quat(rotations.mat_to_quat(R))


def axis_angle_to_quat(axis, angle_rad: float) -> np.ndarray:
    """wxyz quaternion of a rotation by `angle_rad` about `axis` (need not be unit)."""
    axis = _vec(axis, 3, "axis")
    axis = axis / np.linalg.norm(axis)
    half = 0.5 * float(angle_rad)
    return np.concatenate([[np.cos(half)], np.sin(half) * axis])


def rotation_angle_rad(R: np.ndarray) -> float:
    """Angle (rad, in [0, pi]) of a rotation matrix."""
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


@dataclass(frozen=True)
class Pose:
    """A rigid transform T_a_b: position (m) and wxyz orientation of frame b in frame a."""

    pos_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    quat_wxyz: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))

    def __post_init__(self) -> None:
        pos = _vec(self.pos_m, 3, "pos_m")
        quat = normalise_quat(self.quat_wxyz)
        pos.setflags(write=False)
        quat.setflags(write=False)
        object.__setattr__(self, "pos_m", pos)
        object.__setattr__(self, "quat_wxyz", quat)

    @classmethod
    def identity(cls) -> "Pose":
        return cls()

    @classmethod
    def from_rotation(cls, pos_m, R: np.ndarray) -> "Pose":
        return cls(np.asarray(pos_m, float), mat_to_quat(R))

    @classmethod
    def from_matrix(cls, T: np.ndarray) -> "Pose":
        """From a homogeneous (4, 4) matrix."""
        T = np.asarray(T, dtype=float)
        if T.shape != (4, 4):
            raise ConfigError(f"homogeneous matrix must be (4, 4), got {T.shape}")
        return cls.from_rotation(T[:3, 3], T[:3, :3])

    @property
    def rotation(self) -> np.ndarray:
        """R_a_b (3, 3)."""
        return quat_to_mat(self.quat_wxyz)

    def matrix(self) -> np.ndarray:
        """Homogeneous (4, 4) matrix of T_a_b."""
        T = np.eye(4)
        T[:3, :3] = self.rotation
        T[:3, 3] = self.pos_m
        return T

    def inverse(self) -> "Pose":
        """T_b_a = T_a_b^-1."""
        R_t = self.rotation.T
        return Pose.from_rotation(-R_t @ self.pos_m, R_t)

    def __matmul__(self, other: "Pose") -> "Pose":
        """T_a_c = T_a_b @ T_b_c."""
        R = self.rotation
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, self.quat_wxyz, other.quat_wxyz)
        return Pose(self.pos_m + R @ other.pos_m, q)

    def apply(self, points_b: np.ndarray) -> np.ndarray:
        """Points (..., 3) from frame b to frame a."""
        return np.asarray(points_b, float) @ self.rotation.T + self.pos_m

    def distance_to(self, other: "Pose") -> tuple[float, float]:
        """(translation distance m, rotation angle rad) between two poses."""
        return (
            float(np.linalg.norm(self.pos_m - other.pos_m)),
            rotation_angle_rad(self.rotation.T @ other.rotation),
        )

    def to_list(self) -> list[float]:
        """[x, y, z, qw, qx, qy, qz] (JSON-friendly)."""
        return [*map(float, self.pos_m), *map(float, self.quat_wxyz)]

    @classmethod
    def from_list(cls, values) -> "Pose":
        v = _vec(values, 7, "pose [x, y, z, qw, qx, qy, qz]")
        return cls(v[:3], v[3:])


@dataclass(frozen=True)
class TrackerCalibration:
    """The fixed transform from the tracking frame to one robot arm's base frame.

    A wrist pose measured by the tracker, T_tracker_wrist, becomes
    T_base_wrist = T_base_tracker @ T_tracker_wrist. Calibrate it once per setup (e.g. by
    touching three points of the table with the tracker); the identity means the tracker
    already reports in the base frame (the synthetic operators and recorded replays do).

    Attributes:
        T_base_tracker: tracking frame expressed in the robot base frame.
    """

    T_base_tracker: Pose = field(default_factory=Pose.identity)

    def __post_init__(self) -> None:
        if not isinstance(self.T_base_tracker, Pose):
            raise ConfigError(f"T_base_tracker must be a Pose, got {type(self.T_base_tracker).__name__}")

    def to_base(self, T_tracker_wrist: Pose) -> Pose:
        """T_base_wrist of a tracker reading."""
        return self.T_base_tracker @ T_tracker_wrist
