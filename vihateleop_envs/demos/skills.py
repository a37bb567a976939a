"""Motion primitives for scripted experts: pinch poses by IK, straight-line moves, pick and place.

Experts are generators that yield one action (the full joint-target vector of the env) per
control step and read privileged state (object poses) from the env between steps. A pinch is
described by the world direction from the thumb pad to the finger pads (`axis_world`) and the
direction the flange's z axis points (`approach_world`, straight down for a top grasp); the hand
posture comes from `pinch_posture` for the aperture wanted.
"""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np

from vihateleop_envs.env import ViHaTeleopEnv
from vihateleop_envs.grasping import GraspPlanningError, Pinch, PinchGrasp, plan_pinch
from vihateleop_envs.kinematics import PinchPosture, pinch_posture, solve_arm_ik

Actions = Iterator[np.ndarray]


class ArmSkills:
    """Primitives for one arm of an env; other arms keep their last commanded targets."""

    def __init__(self, env: ViHaTeleopEnv, arm: int = 0):
        self.env = env
        self.arm = arm
        self.robot = env.robots[arm]
        self._offset = sum(r.n_joints for r in env.robots[:arm])
        self._scratch = mujoco.MjData(env.model)
        self._postures: dict[tuple[float, float], PinchPosture] = {}

    # ------------------------------------------------------------------ kinematics
    def command(self) -> np.ndarray:
        """This arm's last commanded joint targets (23,)."""
        return self.env.last_targets[self._offset : self._offset + self.robot.n_joints]

    def full_action(self, q: np.ndarray) -> np.ndarray:
        action = self.env.last_targets
        action[self._offset : self._offset + self.robot.n_joints] = q
        return action

    def posture(
        self, aperture_m: float, q_init: np.ndarray | None = None, fingers: tuple[str, ...] = ("if", "mf"),
        centre_flange_m: np.ndarray | None = None,
    ) -> PinchPosture:  # fmt: skip
        key = (
            round(aperture_m, 5), None if q_init is None else tuple(np.round(q_init, 4)), fingers,
            None if centre_flange_m is None else tuple(np.round(centre_flange_m, 5)),
        )  # fmt: skip
        if key not in self._postures:
            self._postures[key] = pinch_posture(
                self.env.model, self.robot, aperture_m, q_init=q_init, fingers=fingers,
                centre_flange_m=centre_flange_m, scratch=self._scratch,
            )  # fmt: skip
        return self._postures[key]

    def pinch(
        self, width_m: float, squeeze_m: float, axis_world, approach_world=(0.0, 0.0, -1.0),
        open_margin_m: float = 0.03, release_margin_m: float = 0.012, fingers: tuple[str, ...] = ("if", "mf"),
    ) -> Pinch:  # fmt: skip
        """`grasping.plan_pinch` with this arm's cached posture solves."""
        return plan_pinch(self.posture, width_m, squeeze_m, axis_world, approach_world, open_margin_m, release_margin_m, fingers)

    def pinch_for(self, grasp: PinchGrasp, R_world_object: np.ndarray | None = None) -> Pinch:
        """The pinch of a task's grasp-table entry (`R_world_object`: the box's orientation, for a
        grasp across its faces)."""
        return self.pinch(grasp.width_m, grasp.squeeze_m, grasp.axis(R_world_object), grasp.approach_world, fingers=grasp.fingers)

    def pinch_point(self, q: np.ndarray, posture: PinchPosture, R: np.ndarray) -> np.ndarray:
        """Where the pinch centre of `posture` lies for arm joints q[:7] (world frame)."""
        self._scratch.qpos[self.robot.qpos_adr] = q
        mujoco.mj_kinematics(self.env.model, self._scratch)
        return self._scratch.site_xpos[self.robot.flange_site_id] + R @ posture.centre_flange_m

    def solve(self, centre_m: np.ndarray, R: np.ndarray, posture: PinchPosture, hand_q: np.ndarray, q_seed: np.ndarray) -> np.ndarray:
        """Joint vector (23,) putting the pinch centre of `posture` at `centre_m` with flange rotation R."""
        target = np.asarray(centre_m) - R @ posture.centre_flange_m
        seed = np.concatenate([q_seed[:7], hand_q])
        ik = solve_arm_ik(self.env.model, self.robot, seed, self.robot.flange_site_id, target, R, scratch=self._scratch)
        if not ik.success:
            raise GraspPlanningError(
                f"{self.robot.side} arm cannot put the pinch at {np.round(centre_m, 3).tolist()} "
                f"({ik.pos_err_m * 1000:.1f} mm, {np.degrees(ik.rot_err_rad):.1f} deg off)"
            )
        return np.concatenate([ik.q_arm, hand_q])

    # ------------------------------------------------------------------ motions
    def move_joints(self, q_to: np.ndarray, duration_s: float) -> Actions:
        """Linear interpolation in joint space from the current command to `q_to`."""
        q_from = self.command()
        steps = max(1, round(duration_s / self.env.control_dt_s))
        for k in range(1, steps + 1):
            alpha = k / steps
            yield self.full_action((1 - alpha) * q_from + alpha * np.asarray(q_to))

    def hold(self, duration_s: float) -> Actions:
        yield from self.move_joints(self.command(), duration_s)

    def move_pinch(self, centre_m, pinch: Pinch, hand_q: np.ndarray, duration_s: float, speed_limit_m_s: float = 0.25) -> Actions:
        """Move the pinch centre along a straight line to `centre_m` (IK every 1 cm), hand moving to `hand_q`."""
        posture = pinch.reference
        q_start = self.command()
        start = self.pinch_point(q_start, posture, pinch.R_world_flange)
        goal = np.asarray(centre_m, float)
        distance = float(np.linalg.norm(goal - start))
        duration_s = max(duration_s, distance / speed_limit_m_s)
        n = max(1, int(np.ceil(distance / 0.01)))
        waypoints, seed = [], q_start
        for k in range(1, n + 1):
            alpha = k / n
            hand = (1 - alpha) * q_start[7:] + alpha * np.asarray(hand_q)
            seed = self.solve(start + alpha * (goal - start), pinch.R_world_flange, posture, hand, seed)
            waypoints.append(seed)
        per_leg = duration_s / n
        for q in waypoints:
            yield from self.move_joints(q, per_leg)

    # ------------------------------------------------------------------ pick and place
    def pick(
        self,
        obj: str,
        pinch: Pinch,
        *,
        grasp_offset_m=(0.0, 0.0, 0.0),
        approach_m: float = 0.08,
        lift_m: float = 0.1,
        close_s: float = 1.0,
        settle_s: float = 0.4,
    ) -> Actions:
        """Approach along `approach_world`, pinch `obj` at its centre + `grasp_offset_m`, lift straight up."""
        R = pinch.R_world_flange
        approach_dir = R[:, 2]
        centre = self.env.object_pose(obj)[0] + np.asarray(grasp_offset_m)
        above = centre - approach_dir * approach_m
        q_pre = self.solve(above, R, pinch.reference, pinch.open.q_hand, self.command())
        yield from self.move_joints(q_pre, 1.5)
        yield from self.move_pinch(centre, pinch, pinch.open.q_hand, 1.2)
        yield from self.move_joints(np.concatenate([self.command()[:7], pinch.closed.q_hand]), close_s)
        yield from self.hold(settle_s)
        lifted = centre + np.array([0.0, 0.0, lift_m])
        yield from self.move_pinch(lifted, pinch, pinch.closed.q_hand, 1.2, speed_limit_m_s=0.15)

    def carried_offset(self, obj: str, pinch: Pinch) -> np.ndarray:
        """Object position minus the commanded pinch centre, measured now (how it sits in the hand)."""
        return self.env.object_pose(obj)[0] - self.here(pinch)

    def here(self, pinch: Pinch) -> np.ndarray:
        """The commanded pinch centre (of `pinch.reference`), world frame."""
        return self.pinch_point(self.command(), pinch.reference, pinch.R_world_flange)

    def place(
        self,
        obj: str,
        pinch: Pinch,
        target_m,
        *,
        above_m: float = 0.08,
        descend_speed_m_s: float = 0.08,
        open_s: float = 0.8,
        retreat_m: float = 0.12,
    ) -> Actions:
        """Carry the held `obj` above `target_m`, lower it there, open the hand and retreat upwards."""
        offset = self.carried_offset(obj, pinch)
        target = np.asarray(target_m, float)
        yield from self.move_pinch(target - offset + [0, 0, above_m], pinch, pinch.closed.q_hand, 1.5)
        yield from self.hold(0.4)
        offset = self.carried_offset(obj, pinch)  # re-measure once the arm has settled
        yield from self.move_pinch(target - offset, pinch, pinch.closed.q_hand, 0.5, speed_limit_m_s=descend_speed_m_s)
        yield from self.move_joints(np.concatenate([self.command()[:7], pinch.release.q_hand]), open_s)
        yield from self.move_pinch(self.here(pinch) + [0, 0, retreat_m], pinch, pinch.release.q_hand, 0.8, speed_limit_m_s=0.1)
