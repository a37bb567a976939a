"""A human hand skeleton posed so that the retargeted LEAP fingertips land where the operator wants.

The retargeter (`teleop/retargeting.py`) reads five keypoints, the wrist (0) and the tips of the
thumb, index, middle and ring (4, 8, 12, 16), and rebuilds the hand frame H from the wrist and
the index and middle MCPs (0, 5, 9). For a wanted robot posture with palm-frame points P (wrist
site, th, if, mf, rf; `LeapHandModel.kinematics`) the operator places:

1. each human tip at its robot wrist-to-tip vector divided by the scale s, rotated from the
   palm frame into H (`R_PALM_HAND`): t_f = R^T (P_f - P_wrist) / s;
2. then undoes the DexPilot projection on the thumb-finger pairs: a human thumb-finger distance
   d in [d0, d_max] is projected to eta(d) < d, so for a wanted robot distance D the human pair
   is opened to d = eta^-1(D / s) (`RetargetingConfig.eta_m` is linear there), the thumb and the
   fingers each moving half of the extra length along the pair direction (fingers outside the
   band, in practice the ring finger, keep their tips);
3. and hangs the rest of a human hand on these tips: wrist at the origin, MCP joints (and the
   thumb CMC) at fixed places of an adult palm, and for each finger a planar three-bone chain
   from its MCP to its tip, flexed towards the palm with the DIP at 0.7 of the PIP angle; the
   pinky, which the robot lacks, copies the ring finger's curl.

Palm (H frame: z wrist to middle MCP, y towards the thumb, x out of the palm) and bone lengths
are those of an adult hand (the recording in `shared/data/human_hand`, medians rounded to a
millimetre); the skeleton is built for a right hand and mirrored through x_H = 0 for a left one
(`keypoints.mirror_hand_frame`). The MCPs fix H exactly, so `to_hand_frame` of the result
returns it unchanged.
"""

from __future__ import annotations

import numpy as np

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.keypoints import N_KEYPOINTS, R_PALM_HAND
from vihateleop_envs.teleop.retargeting import RetargetingConfig

PALM_H_M: dict[int, tuple[float, float, float]] = {
    0: (0.0, 0.0, 0.0),
    1: (0.009, 0.030, 0.026),
    5: (0.0, 0.026, 0.096),
    9: (0.0, 0.0, 0.097),
    13: (0.009, -0.020, 0.091),
    17: (0.017, -0.035, 0.075),
}
"""Right hand, frame H, metres: wrist, thumb CMC, index / middle / ring / pinky MCP."""
BONES_M: dict[str, tuple[float, float, float]] = {
    "th": (0.034, 0.036, 0.030),
    "if": (0.029, 0.021, 0.030),
    "mf": (0.039, 0.027, 0.028),
    "rf": (0.032, 0.025, 0.025),
    "lf": (0.022, 0.023, 0.020),
}
"""The three bones after the chain root (thumb: CMC-MCP, MCP-IP, IP-tip; fingers: MCP-PIP,
PIP-DIP, DIP-tip), metres."""
CHAIN_ROOT = {"th": 1, "if": 5, "mf": 9, "rf": 13, "lf": 17}
"""Keypoint index of each chain's root; the chain's next three keypoints follow it."""
ROBOT_FINGERS = ("th", "if", "mf", "rf")
"""Fingers in the order of the retargeting points after the wrist (`hand_model.POINTS`)."""
DIP_COUPLING = 0.7
MAX_PIP_RAD = 1.9


def _chain_2d(bones: np.ndarray, pip_rad: float) -> np.ndarray:
    """Joint positions (4, 2) of a planar chain (root at 0, first bone along +x), each later bone
    turned by the PIP / DIP angle towards +y."""
    angles = np.array([0.0, pip_rad, pip_rad * (1 + DIP_COUPLING)])
    steps = bones[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    return np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])


def pose_chain(root: np.ndarray, tip: np.ndarray, bones, flex_dir: np.ndarray) -> np.ndarray:
    """The four chain keypoints (root, two joints, tip) (4, 3) from `root` to exactly `tip`.

    The chain bends in the plane of (tip - root) and `flex_dir` (towards the palm), its knuckles
    on the far side; a tip beyond reach stretches the chain straight, one closer than the most
    flexed chain reaches scales it down.
    """
    bones = np.asarray(bones, float)
    chord = np.asarray(tip, float) - np.asarray(root, float)
    r = float(np.linalg.norm(chord))
    if r < 1e-9:
        return np.repeat(np.asarray(root, float)[None], 4, axis=0)
    u = chord / r
    b = flex_dir - (flex_dir @ u) * u
    if np.linalg.norm(b) < 1e-9:
        b = np.cross(u, [0.0, 0.0, 1.0]) if abs(u[2]) < 0.9 else np.cross(u, [1.0, 0.0, 0.0])
    b = b / np.linalg.norm(b)
    length = float(bones.sum())
    if r >= length:
        pip = 0.0
    else:
        reach = lambda a: float(np.linalg.norm(_chain_2d(bones, a)[-1]))  # noqa: E731
        if reach(MAX_PIP_RAD) >= r:
            pip = MAX_PIP_RAD
        else:
            lo, hi = 0.0, MAX_PIP_RAD
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if reach(mid) > r else (lo, mid)
            pip = 0.5 * (lo + hi)
    chain = _chain_2d(bones, pip)
    end = chain[-1]
    angle = np.arctan2(end[1], end[0])
    c, s = np.cos(-angle), np.sin(-angle)
    chain = chain @ np.array([[c, s], [-s, c]])  # rotate so that the end lies on +x
    chain *= r / max(float(np.linalg.norm(chain[-1])), 1e-12)
    return root + chain[:, :1] * u + chain[:, 1:] * b


def invert_projection(tips_H: np.ndarray, config: RetargetingConfig) -> np.ndarray:
    """Tips (4, 3) (th, if, mf, rf; human scale) with each thumb-finger pair closer than d_max
    opened to eta^-1 of its distance, so that the retargeter's projection gives it back."""
    if config.schedule != "smooth":
        raise ConfigError(f"the synthetic operator's hand model inverts the smooth schedule only, got {config.schedule!r}")
    tips = np.asarray(tips_H, float).copy()
    thumb = tips[0]
    pulls = []
    wanted = []
    for j in range(1, 4):
        v = tips[j] - thumb
        D = float(np.linalg.norm(v))
        unit = v / max(D, 1e-12)
        if D < config.eta_max:
            e = max(D, config.eta_min_m)
            d = config.d0_m + (e - config.eta_min_m) / (config.eta_max - config.eta_min_m) * (config.d_max_m - config.d0_m)
        else:
            d = D
        wanted.append((d, unit))
        pulls.append((d - D) * unit)
    active = [p for p in pulls if np.any(p)]
    thumb_new = thumb - 0.5 * np.mean(active, axis=0) if active else thumb
    tips[0] = thumb_new
    for j, (d, unit) in enumerate(wanted, start=1):
        if np.any(pulls[j - 1]):
            v = tips[j] + 0.5 * pulls[j - 1] - thumb_new
            tips[j] = thumb_new + d * v / max(float(np.linalg.norm(v)), 1e-12)
    return tips


def skeleton_from_tips(tips_right_H: np.ndarray) -> np.ndarray:
    """A right-hand skeleton (21, 3) in H with the given tips (4, 3) of thumb, index, middle, ring."""
    kp = np.zeros((N_KEYPOINTS, 3))
    for index, pos in PALM_H_M.items():
        kp[index] = pos
    palm_normal = np.array([1.0, 0.0, 0.0])  # out of a right palm: fingers flex towards +x_H
    tips = dict(zip(ROBOT_FINGERS, np.asarray(tips_right_H, float)))
    for finger in ROBOT_FINGERS:
        root = CHAIN_ROOT[finger]
        flex = palm_normal if finger != "th" else unit(palm_normal - np.array([0.0, 1.0, 0.0]))
        kp[root : root + 4] = pose_chain(kp[root], tips[finger], BONES_M[finger], flex)
    # the pinky follows the ring: the same curl relative to its own straight line
    ring_root = kp[CHAIN_ROOT["rf"]]
    ring_tip = kp[CHAIN_ROOT["rf"] + 3]
    ring_len = sum(BONES_M["rf"])
    reach = np.linalg.norm(ring_tip - ring_root) / ring_len
    direction = unit(ring_tip - ring_root)
    pinky_root = kp[CHAIN_ROOT["lf"]]
    pinky_tip = pinky_root + min(reach, 1.0) * sum(BONES_M["lf"]) * direction
    kp[17:21] = pose_chain(pinky_root, pinky_tip, BONES_M["lf"], palm_normal)
    return kp


def unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, float)
    return v / max(float(np.linalg.norm(v)), 1e-12)


def keypoints_for_robot_points(points_palm_m: np.ndarray, side: str, config: RetargetingConfig) -> np.ndarray:
    """Human keypoints (21, 3) in H whose retargeting asks for the robot points `points_palm_m`
    (5, 3): wrist site, th, if, mf, rf in the LEAP palm frame of `side` (module docstring)."""
    if side not in R_PALM_HAND:
        raise ConfigError(f"side must be 'right' or 'left', got {side!r}")
    P = np.asarray(points_palm_m, float)
    if P.shape != (5, 3):
        raise ConfigError(f"robot points must be (5, 3) (wrist, th, if, mf, rf), got {P.shape}")
    tips_H = (P[1:] - P[0]) @ R_PALM_HAND[side] / config.scale  # rows: R^T (p - p_wrist) / s
    tips_H = invert_projection(tips_H, config)
    if side == "left":  # build the mirror-image right hand, then mirror back
        tips_H = tips_H * [-1.0, 1.0, 1.0]
    kp = skeleton_from_tips(tips_H)
    return kp * [-1.0, 1.0, 1.0] if side == "left" else kp
