"""Scripted pinch grasps: joint-space waypoints for grasping an object with privileged state.

The grasp is the one that held objects reliably when we probed pinch grasps in MuJoCo: palm down, the thumb pad
pinching against the index and middle pads, the pinch axis horizontal; the hand closes to
`squeeze_m` narrower than the object so that the capped servo torque sets the grip force.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from vihateleop_envs.errors import ConfigError, ViHaTeleopError
from vihateleop_envs.kinematics import PinchPosture, align_rotation, pinch_posture, solve_arm_ik
from vihateleop_envs.robot import ArmHand


class GraspPlanningError(ViHaTeleopError):
    """No arm posture reaches the requested grasp."""


@dataclass(frozen=True)
class PinchGrasp:
    """How one of a task's objects is pinched: an entry of the task's grasp table
    (`ViHaTeleopEnv.grasps`), read by the scripted expert and the synthetic operator alike.

    Attributes:
        width_m: the object's width along the pinch axis.
        squeeze_m: how far past the object's surfaces the hand closes; the capped servo torque
            then sets the grip force (a fragile object gets a millimetre or two).
        fingers: ("if",) thumb against index (narrow objects, which would slip into the gap
            between index and middle), or ("if", "mf") thumb against both.
        offset_z_m: height of the pinch centre above the object's centre.
        lift_m: how high the object is lifted straight up after closing (0: not lifted).
        axis_world: direction from the thumb pad to the finger pads; None for a box pinched
            across the pair of faces nearest world +y (`box_face_axis` of its pose).
        approach_world: direction the hand moves in along its last approach (down: from above).
        side: which hand ("right" or "left").
        fragile: closed onto and opened off slowly.
    """

    width_m: float
    squeeze_m: float
    fingers: tuple[str, ...] = ("if", "mf")
    offset_z_m: float = 0.0
    lift_m: float = 0.1
    axis_world: tuple[float, float, float] | None = (0.0, 1.0, 0.0)
    approach_world: tuple[float, float, float] = (0.0, 0.0, -1.0)
    side: str = "right"
    fragile: bool = False

    def __post_init__(self) -> None:
        if not (self.width_m > 0 and self.squeeze_m >= 0 and self.lift_m >= 0):
            raise ConfigError(f"a pinch grasp needs width_m > 0, squeeze_m >= 0 and lift_m >= 0, got {self}")
        if self.side not in ("right", "left"):
            raise ConfigError(f"a pinch grasp's side is 'right' or 'left', got {self.side!r}")

    def axis(self, R_world_object: np.ndarray) -> np.ndarray:
        """The pinch axis (world frame) for an object with orientation `R_world_object`."""
        if self.axis_world is None:
            return box_face_axis(R_world_object)
        return np.asarray(self.axis_world, float)


def box_face_axis(R_world_box: np.ndarray) -> np.ndarray:
    """The horizontal face normal of an upright, yawed box that points most nearly along world +y
    (the pinch axis across the box for a hand reaching from above)."""
    yaw = float(np.arctan2(R_world_box[1, 0], R_world_box[0, 0]))
    candidates = [np.array([np.cos(yaw + k * np.pi / 2), np.sin(yaw + k * np.pi / 2), 0.0]) for k in range(4)]
    return max(candidates, key=lambda v: v[1])


def pinch_flange_rotation(axis_flange: np.ndarray, axis_world, approach_world=(0.0, 0.0, -1.0)) -> np.ndarray:
    """R_world_flange turning a pinch axis (`axis_flange`: the thumb pad normal in the flange frame)
    onto `axis_world`, with the flange z axis as near `approach_world` as that allows.

    It minimises 1.0 |R a_flange - a_world|^2 + 0.3 |R e_z - d_approach|^2 (`align_rotation`):
    where the two disagree (a pinch axis not quite perpendicular to the flange z), the pinch axis wins.
    """
    axis = np.asarray(axis_world, float) / np.linalg.norm(axis_world)
    approach = np.asarray(approach_world, float) / np.linalg.norm(approach_world)
    return align_rotation([(np.asarray(axis_flange, float), axis), (np.array([0.0, 0.0, 1.0]), approach)], [1.0, 0.3])


@dataclass(frozen=True)
class Pinch:
    """A pinch orientation with its open, closed and release hand postures."""

    R_world_flange: np.ndarray
    open: PinchPosture
    closed: PinchPosture
    release: PinchPosture
    """Just wider than the object: opening fully swings the fingertips and drags what was placed."""

    @property
    def reference(self) -> PinchPosture:
        """The posture whose pinch centre is put on the object: the closed one. The open and
        release postures share its centre, so thumb and fingers close on the object symmetrically
        instead of one pushing it against the other."""
        return self.closed


def plan_pinch(
    posture: Callable[..., PinchPosture], width_m: float, squeeze_m: float, axis_world, approach_world=(0.0, 0.0, -1.0),
    open_margin_m: float = 0.03, release_margin_m: float = 0.012, fingers: tuple[str, ...] = ("if", "mf"),
) -> Pinch:  # fmt: skip
    """The pinch of an object `width_m` wide along `axis_world`: closed `squeeze_m` narrower than
    the object, open `open_margin_m` and released `release_margin_m` wider, all three centred on
    the closed posture's pinch centre.

    Args:
        posture: `(aperture_m, q_init=, fingers=, centre_flange_m=) -> PinchPosture`, the hand
            solve (`kinematics.pinch_posture` on a model, or a cache of it).
    """
    nominal_open = posture(width_m + open_margin_m, fingers=fingers)
    closed = posture(width_m - squeeze_m, q_init=nominal_open.q_hand, fingers=fingers)
    centre = closed.centre_flange_m
    opened = posture(width_m + open_margin_m, q_init=nominal_open.q_hand, fingers=fingers, centre_flange_m=centre)
    release = posture(width_m + release_margin_m, q_init=closed.q_hand, fingers=fingers, centre_flange_m=centre)
    R = pinch_flange_rotation(opened.axis_flange, axis_world, approach_world)
    return Pinch(R_world_flange=R, open=opened, closed=closed, release=release)


@dataclass(frozen=True)
class PinchGraspPlan:
    """Joint vectors (23,) of one arm-hand, in the order they are visited."""

    pregrasp: np.ndarray
    """Hand open, `approach_height_m` above the grasp."""
    open_at_object: np.ndarray
    closed: np.ndarray
    lifted: np.ndarray


def plan_pinch_grasp(
    model: mujoco.MjModel,
    robot: ArmHand,
    centre_m: np.ndarray,
    width_m: float,
    *,
    axis_world: np.ndarray | tuple[float, float, float] = (0.0, 1.0, 0.0),
    squeeze_m: float = 0.02,
    open_margin_m: float = 0.03,
    approach_height_m: float = 0.10,
    lift_m: float = 0.10,
    q_start: np.ndarray | None = None,
) -> PinchGraspPlan:
    """Waypoints to pinch an object of width `width_m` (along `axis_world`) centred at `centre_m`
    from above, for a scene without an env: approach, descend, close, lift.

    Unlike `plan_pinch`, the open posture is the free one and its pinch centre is the one put on
    the object (the closed hand's centre then lands a few millimetres off): the scene, sensor and
    task tests that grasp with it were tuned to that, and a centred open posture changes which of
    their grasps hold.

    Args:
        centre_m: where the pinch centre (midway between the pads) goes, world frame.
        axis_world: horizontal direction from the thumb pad to the finger pads.
        q_start: joint vector to start the IK from (default: home).

    Raises:
        GraspPlanningError: when an IK solve does not converge.
    """
    centre = np.asarray(centre_m, dtype=float)
    scratch = mujoco.MjData(model)
    open_pose = pinch_posture(model, robot, width_m + open_margin_m, scratch=scratch)
    closed_pose = pinch_posture(model, robot, width_m - squeeze_m, q_init=open_pose.q_hand, scratch=scratch)
    R = pinch_flange_rotation(open_pose.axis_flange, axis_world)
    q = np.asarray(q_start, float).copy() if q_start is not None else robot.home()

    def reach(height: float, hand: np.ndarray, q_seed: np.ndarray) -> np.ndarray:
        flange_target = centre + np.array([0.0, 0.0, height]) - R @ open_pose.centre_flange_m
        seed = np.concatenate([q_seed[:7], hand])
        ik = solve_arm_ik(model, robot, seed, robot.flange_site_id, flange_target, R, scratch=scratch)
        if not ik.success:
            raise GraspPlanningError(
                f"no arm posture puts the pinch at {np.round(centre + [0, 0, height], 3).tolist()} "
                f"(residual {ik.pos_err_m * 1000:.1f} mm, {np.degrees(ik.rot_err_rad):.1f} deg)"
            )
        return np.concatenate([ik.q_arm, hand])

    pregrasp = reach(approach_height_m, open_pose.q_hand, q)
    at_object = reach(0.0, open_pose.q_hand, pregrasp)
    lifted = reach(lift_m, closed_pose.q_hand, at_object)
    closed = np.concatenate([at_object[:7], closed_pose.q_hand])
    return PinchGraspPlan(pregrasp=pregrasp, open_at_object=at_object, closed=closed, lifted=lifted)


def run_joint_trajectory(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    robot: ArmHand,
    q_from: np.ndarray,
    q_to: np.ndarray,
    duration_s: float,
    control_dt_s: float = 0.05,
) -> None:
    """Step the physics while the joint targets move linearly from `q_from` to `q_to`."""
    n_substeps = round(control_dt_s / model.opt.timestep)
    steps = max(1, round(duration_s / control_dt_s))
    for k in range(1, steps + 1):
        alpha = k / steps
        robot.apply_targets(data, (1 - alpha) * np.asarray(q_from) + alpha * np.asarray(q_to))
        mujoco.mj_step(model, data, nstep=n_substeps)


def execute_pinch_grasp(
    model: mujoco.MjModel, data: mujoco.MjData, robot: ArmHand, plan: PinchGraspPlan, hold_s: float = 0.5
) -> None:
    """Teleport to the pregrasp, descend, close, lift and hold (physics throughout but the start)."""
    robot.set_joint_positions(model, data, plan.pregrasp)
    mujoco.mj_forward(model, data)
    run_joint_trajectory(model, data, robot, plan.pregrasp, plan.open_at_object, 1.5)
    run_joint_trajectory(model, data, robot, plan.open_at_object, plan.closed, 1.0)
    run_joint_trajectory(model, data, robot, plan.closed, plan.closed, 0.5)
    run_joint_trajectory(model, data, robot, plan.closed, plan.lifted, 1.5)
    run_joint_trajectory(model, data, robot, plan.lifted, plan.lifted, hold_s)
