"""Rotation conversions shared by the scene builder and the teleop frames (quaternions are wxyz)."""

from __future__ import annotations

import mujoco
import numpy as np


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit wxyz quaternion (4,) of a rotation matrix (3, 3), as MuJoCo computes it (either sign of w)."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R, dtype=float).reshape(9))
    return quat
