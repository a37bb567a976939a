"""Kinematics on the scene model: site poses, arm IK by damped least squares, pinch postures.

All solvers work on a private `MjData` so they never disturb a running simulation. Poses are in
the world frame; rotations are 3x3 matrices (`R_world_site`); quaternions, where used, are wxyz.

Arm IK (`solve_arm_ik`) minimises the 6-D pose error e = [p* - p, log(R* R^T)] of a site by
damped least squares, dq = J^T (J J^T + lambda^2 I)^-1 e, clamping q to the joint limits after
each step. It reports failure instead of raising, so a teleoperation loop can hold its last valid
command.

`pinch_posture` solves the hand joints for an opposed pinch: thumb pad normal anti-parallel to
the index (and middle) pad normals, their pad centres `aperture_m` away from the thumb pad along
its normal and centred over it, with a small pull towards a nominal posture.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.optimize import least_squares

from vihateleop_envs.robot import ArmHand


def site_pose(data: mujoco.MjData, site_id: int) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) and rotation (3, 3) of a site after kinematics."""
    return data.site_xpos[site_id].copy(), data.site_xmat[site_id].reshape(3, 3).copy()


def rotation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Axis-angle vector (rad, world frame) of R_target R^T: the rotation still to go."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, (R_target @ R.T).reshape(9))
    vel = np.zeros(3)
    mujoco.mju_quat2Vel(vel, quat, 1.0)
    return vel


@dataclass(frozen=True)
class IKResult:
    q_arm: np.ndarray
    """Arm joint positions (7,), rad, within the limits."""
    success: bool
    pos_err_m: float
    rot_err_rad: float
    iterations: int


def solve_arm_ik(
    model: mujoco.MjModel,
    robot: ArmHand,
    q_init: np.ndarray,
    site_id: int,
    target_pos: np.ndarray,
    target_R: np.ndarray | None = None,
    *,
    max_iters: int = 200,
    damping: float = 1e-2,
    pos_tol_m: float = 5e-4,
    rot_tol_rad: float = 5e-3,
    max_step_rad: float = 0.2,
    scratch: mujoco.MjData | None = None,
) -> IKResult:
    """Arm joints that bring `site_id` to a target pose, hand joints fixed.

    Args:
        q_init: full joint vector of this arm-hand (23,), the start of the iteration; its hand
            part fixes the hand posture.
        target_R: target rotation; None solves position only.
        scratch: an `MjData` to reuse (one is allocated if None).
    """
    data = scratch if scratch is not None else mujoco.MjData(model)
    arm = slice(0, 7)
    dofs = robot.dof_adr[arm]
    low = model.jnt_range[robot.joint_ids[arm], 0]
    high = model.jnt_range[robot.joint_ids[arm], 1]
    q = np.asarray(q_init, dtype=float).copy()
    q[arm] = np.clip(q[arm], low, high)
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    pos_err = rot_err = np.inf
    for it in range(max_iters + 1):
        data.qpos[robot.qpos_adr] = q
        mujoco.mj_kinematics(model, data)
        pos, R = site_pose(data, site_id)
        err_p = np.asarray(target_pos) - pos
        err_r = rotation_error(target_R, R) if target_R is not None else np.zeros(3)
        pos_err, rot_err = float(np.linalg.norm(err_p)), float(np.linalg.norm(err_r))
        if pos_err < pos_tol_m and rot_err < rot_tol_rad:
            return IKResult(q[arm].copy(), True, pos_err, rot_err, it)
        if it == max_iters:
            break
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jacp, jacr, site_id)
        if target_R is not None:
            J, e = np.vstack([jacp[:, dofs], jacr[:, dofs]]), np.concatenate([err_p, err_r])
        else:
            J, e = jacp[:, dofs], err_p
        dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(len(e)), e)
        scale = np.max(np.abs(dq)) / max_step_rad
        if scale > 1.0:
            dq /= scale
        q[arm] = np.clip(q[arm] + dq, low, high)
    return IKResult(q[arm].copy(), False, pos_err, rot_err, max_iters)


@dataclass(frozen=True)
class PinchPosture:
    q_hand: np.ndarray
    """Hand joint positions (16,), rad."""
    centre_flange_m: np.ndarray
    """Midpoint between the thumb pad and the index/middle pads, in the flange-site frame."""
    axis_flange: np.ndarray
    """Thumb pad outward normal in the flange-site frame (the pinch direction)."""
    residual: float
    """Root-mean-square residual of the solve (0 for an exact pinch)."""


# A thumb-opposed posture, the ring finger straight (curled, it presses into the palm); the
# solve starts here.
_PINCH_NOMINAL = np.array(
    [1.0, 0.0, 0.3, 0.3,  1.0, 0.0, 0.3, 0.3,  0.0, 0.0, 0.0, 0.0,  1.6, 0.0, 0.6, 0.4]
)  # fmt: skip
_RING = slice(8, 12)


PINCH_FINGERS = ("if", "mf")


def pinch_posture(
    model: mujoco.MjModel,
    robot: ArmHand,
    aperture_m: float,
    q_init: np.ndarray | None = None,
    *,
    fingers: tuple[str, ...] = PINCH_FINGERS,
    centre_flange_m: np.ndarray | None = None,
    regularisation: float = 0.02,
    scratch: mujoco.MjData | None = None,
) -> PinchPosture:
    """Hand joints for an opposed pinch of width `aperture_m`: thumb against `fingers`.

    `fingers` is ("if", "mf") (index and middle side by side, for objects wider than the gap
    between them, about 2 cm) or ("if",) (thumb-index, for narrow objects that would otherwise
    slip into that gap). Residuals (bounded least squares over the 16 hand joints):
        n_th + n_j                               for j in fingers: pads facing each other,
        10 ((p_j - p_th) . n_th - aperture_m)     for j in fingers: the opening,
        10 (c - p_th)_perp                        c = mean of p_j, centred over the thumb,
        10 ((p_th + c) / 2 - centre_flange_m)     optional: the pinch centre held in place,
        regularisation (q - q_nominal)            the rest of the hand near the start posture;
    pad positions p and normals n in the flange frame, metres. Holding the centre of an open
    posture at that of the closed one makes thumb and fingers close symmetrically onto it.
    """
    unknown = set(fingers) - set(PINCH_FINGERS)
    if not fingers or unknown:
        raise ValueError(f"fingers must be a non-empty subset of {PINCH_FINGERS}, got {fingers}")
    data = scratch if scratch is not None else mujoco.MjData(model)
    hand = slice(7, 23)
    low = model.jnt_range[robot.joint_ids[hand], 0]
    high = model.jnt_range[robot.joint_ids[hand], 1]
    q_nominal = np.clip(np.asarray(q_init if q_init is not None else _PINCH_NOMINAL, float), low, high)
    data.qpos[robot.qpos_adr] = 0.0
    flange = robot.flange_site_id
    used = [1 + PINCH_FINGERS.index(f) for f in fingers]  # pad order: thumb, index, middle

    def pads(q_hand: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        data.qpos[robot.qpos_adr[hand]] = q_hand
        mujoco.mj_kinematics(model, data)
        p_f, R_f = site_pose(data, flange)
        return [
            (R_f.T @ (data.site_xpos[s] - p_f), R_f.T @ data.site_xmat[s].reshape(3, 3)[:, 2])
            for s in robot.pad_site_ids
        ]

    def pinch_terms(q_hand: np.ndarray) -> np.ndarray:
        frames = pads(q_hand)
        p_th, n_th = frames[0]
        facing = [frames[k][1] + n_th for k in used]
        opening = [10 * ((frames[k][0] - p_th) @ n_th - aperture_m) for k in used]
        fingers_mean = np.mean([frames[k][0] for k in used], axis=0)
        centre = fingers_mean - p_th
        lateral = 10 * (centre - (centre @ n_th) * n_th)
        held = 10 * ((p_th + fingers_mean) / 2 - centre_flange_m) if centre_flange_m is not None else np.zeros(0)
        return np.concatenate([*facing, opening, lateral, held])

    def residuals(q_hand: np.ndarray) -> np.ndarray:
        reg = regularisation * (q_hand - q_nominal)
        reg[_RING] *= 5.0  # the ring finger plays no part: keep it out of the way
        return np.concatenate([pinch_terms(q_hand), reg])

    sol = least_squares(residuals, q_nominal, bounds=(low, high), xtol=1e-10, ftol=1e-10)
    frames = pads(sol.x)
    p_th, n_th = frames[0]
    return PinchPosture(
        q_hand=sol.x,
        centre_flange_m=(p_th + np.mean([frames[k][0] for k in used], axis=0)) / 2,
        axis_flange=n_th,
        residual=float(np.sqrt(np.mean(pinch_terms(sol.x) ** 2))),
    )


def align_rotation(a_pairs: list[tuple[np.ndarray, np.ndarray]], weights: list[float]) -> np.ndarray:
    """Rotation R minimising sum_k w_k |R a_k - b_k|^2 (Wahba's problem, by SVD).

    Args:
        a_pairs: (a_k, b_k) unit vectors: a in the body frame, b where it should point.
    """
    B = sum(w * np.outer(b, a) for (a, b), w in zip(a_pairs, weights))
    U, _, Vt = np.linalg.svd(B)
    D = np.diag([1.0, 1.0, np.linalg.det(U @ Vt)])
    return U @ D @ Vt
