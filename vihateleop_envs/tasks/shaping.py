"""Bounded shaping terms for dense rewards."""

import numpy as np


def closeness(distance_m: float, scale_m: float = 0.1) -> float:
    """1 at zero distance, falling to 0.24 at `scale_m` and towards 0 beyond: 1 - tanh(d / scale)."""
    return float(1.0 - np.tanh(max(distance_m, 0.0) / scale_m))


def tilt_rad(R: np.ndarray) -> float:
    """Angle between a body's z axis and the world vertical."""
    return float(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))


def yaw_quat(yaw_rad: float) -> np.ndarray:
    """wxyz quaternion of a rotation about the world z axis."""
    return np.array([np.cos(yaw_rad / 2), 0.0, 0.0, np.sin(yaw_rad / 2)])
