"""Human hand keypoints: MediaPipe order, the operator hand frame, and its map to the LEAP palm.

Keypoint order (MediaPipe Hands, 21 points): 0 wrist; 1-4 thumb CMC, MCP, IP, TIP; 5-8 index
MCP, PIP, DIP, TIP; 9-12 middle; 13-16 ring; 17-20 pinky.

Operator hand frame H (`to_hand_frame`)
---------------------------------------
From the wrist p0, the index MCP p5 and the middle MCP p9 of the input (any frame, e.g.
MediaPipe world landmarks, metres):

    z_H = (p9 - p0) / |p9 - p0|                       wrist towards the fingers,
    y_H = unit((p5 - p9) - ((p5 - p9) . z_H) z_H)     across the palm, towards the thumb side,
    x_H = y_H x z_H,

origin at the wrist, keypoints p_H = R^T (p - p0) with R = [x_H y_H z_H]. For a right hand x_H
points out of the palm: H is then exactly the frame of `data/human_hand/human_joint_right_mano.npy`
(z wrist to fingers, y pinky to thumb, x out of the palm; the usual palm-plane estimate from
keypoints 0, 5, 9 followed by OPERATOR2MANO_RIGHT, which this construction reproduces to ~1e-12 m).

Left hands (mirroring)
----------------------
The same construction applied to a left hand still gives z to the fingers and y to the thumb,
so x_H then points out of the back of the hand: in H a left hand is the mirror image of a right
hand through the plane x_H = 0 (`mirror_hand_frame`), and a right hand reflected in any plane
becomes a left hand whose H coordinates are the right one's with x negated.

LEAP palm frame (`R_PALM_HAND`)
-------------------------------
`hand_model.py` measures the Menagerie palm frames: fingers +x, back of the hand +z (pads face
-z), thumb +y (right) or -y (left). Matching fingers, thumb side and palm normal:

    right:  x_P = z_H,  y_P =  y_H,  z_P = -x_H   (x_H out of the palm = -z_P)
    left:   x_P = z_H,  y_P = -y_H,  z_P =  x_H   (x_H out of the back = +z_P)

both proper rotations (det +1); `p_P = R_PALM_HAND[side] @ p_H`.
"""

from __future__ import annotations

import numpy as np

from vihateleop_envs.scene import Side
from vihateleop_envs.teleop.errors import TeleopInputError

N_KEYPOINTS = 21
WRIST, THUMB_TIP, INDEX_MCP, INDEX_TIP, MIDDLE_MCP, MIDDLE_TIP, RING_TIP, PINKY_TIP = 0, 4, 5, 8, 9, 12, 16, 20
TIP_INDEX: dict[str, int] = {"th": THUMB_TIP, "if": INDEX_TIP, "mf": MIDDLE_TIP, "rf": RING_TIP}
"""Fingertip keypoint of each LEAP finger (LEAP has no little finger)."""

R_PALM_HAND: dict[str, np.ndarray] = {
    "right": np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),
    "left": np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]),
}
"""Rotation from the operator hand frame H to the LEAP palm frame, per side (see module doc)."""
for _R in R_PALM_HAND.values():
    _R.setflags(write=False)

_MIN_PALM_M = 1e-3


def validate_keypoints(keypoints: np.ndarray) -> np.ndarray:
    """Keypoints as a float (21, 3) array.

    Raises:
        TeleopInputError: wrong shape or non-finite values.
    """
    kp = np.asarray(keypoints, dtype=float)
    if kp.shape != (N_KEYPOINTS, 3):
        raise TeleopInputError(f"hand keypoints must have shape (21, 3) (MediaPipe order), got {kp.shape}")
    if not np.all(np.isfinite(kp)):
        raise TeleopInputError("hand keypoints hold NaN or inf")
    return kp


def hand_frame_rotation(keypoints: np.ndarray) -> np.ndarray:
    """R = [x_H y_H z_H] (3, 3): the operator hand frame's axes in the input frame.

    Raises:
        TeleopInputError: bad shape, non-finite, or a degenerate palm (p0, p5, p9 collinear).
    """
    kp = validate_keypoints(keypoints)
    z = kp[MIDDLE_MCP] - kp[WRIST]
    z_len = np.linalg.norm(z)
    if z_len < _MIN_PALM_M:
        raise TeleopInputError(f"degenerate palm: wrist and middle MCP {z_len * 1e3:.2f} mm apart")
    z = z / z_len
    across = kp[INDEX_MCP] - kp[MIDDLE_MCP]
    y = across - (across @ z) * z
    y_len = np.linalg.norm(y)
    if y_len < _MIN_PALM_M / 10:
        raise TeleopInputError("degenerate palm: wrist, index MCP and middle MCP are collinear")
    y = y / y_len
    return np.column_stack([np.cross(y, z), y, z])


def to_hand_frame(keypoints: np.ndarray) -> np.ndarray:
    """Keypoints (21, 3) in the operator hand frame H (wrist at the origin), metres."""
    kp = validate_keypoints(keypoints)
    R = hand_frame_rotation(kp)
    return (kp - kp[WRIST]) @ R


def mirror_hand_frame(keypoints_H: np.ndarray) -> np.ndarray:
    """The mirror image through x_H = 0: a right hand in H becomes a left hand in H and back."""
    kp = validate_keypoints(keypoints_H).copy()
    kp[:, 0] *= -1.0
    return kp


def to_palm_frame(keypoints_H: np.ndarray, side: Side) -> np.ndarray:
    """Keypoints from H to the LEAP palm frame of `side` (rotation only; the wrist stays at 0)."""
    if side not in R_PALM_HAND:
        raise TeleopInputError(f"side must be 'right' or 'left', got {side!r}")
    return validate_keypoints(keypoints_H) @ R_PALM_HAND[side].T


def pinch_distances_m(keypoints: np.ndarray) -> dict[str, float]:
    """Thumb-tip to finger-tip distances (m) for the index, middle and ring (any frame)."""
    kp = validate_keypoints(keypoints)
    return {f: float(np.linalg.norm(kp[TIP_INDEX[f]] - kp[THUMB_TIP])) for f in ("if", "mf", "rf")}
