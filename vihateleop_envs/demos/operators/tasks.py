"""One synthetic operator per task, scripted in the operator's space.

The grasp geometry is the task's grasp table (`ViHaTeleopEnv.grasps`: pinch axes, grasp heights,
squeeze per object, the thumb-index pinch for the tube, the left hand's side grasp in the
handover), which the scripted experts (`demos/experts.py`, 50/50 on every task) read too. What differs is who executes it:
here a person-like operator moving its wrist and hand through the teleoperation stack, seeing
late and slightly wrong, correcting by sight, and closing by touch when it can feel.
"""

from __future__ import annotations

import numpy as np

from vihateleop_envs.demos import by_task
from vihateleop_envs.demos.operators.base import Steps, SyntheticOperator
from vihateleop_envs.demos.operators.motion import rotvec_to_mat
from vihateleop_envs.demos.operators.skills import PLACE_PRESS_M
from vihateleop_envs.grasping import box_face_axis
from vihateleop_envs.tasks import bimanual_handover, chip_grasp, cube_stack, egg_transfer, fruit_place, peg_in_hole


class PegInHoleOperator(SyntheticOperator):
    """Thumb-index pinch near the tube top, lift, carry over the target hole, line the tube's
    bottom up with the hole by eye (small corrective moves), lower to the rim, check again,
    push it in, let go, retreat, go home. A push that leaves the tube seen short of half the set
    depth (or, with `push_slip_drop`, one stopped where the tube is felt slipping in the pinch)
    is followed by a lift, a new line-up (to `retry_align_tolerance_m` where that is set) and
    another push."""

    task = "PegInHole"
    watched = ("tube",)
    MAX_TILT_RAD = np.radians(1.5)
    MAX_ALIGN_MOVES = 8
    PUSH_ATTEMPTS = 2

    def _bottom(self) -> np.ndarray:
        pos, R = self.view.pose("tube")
        return pos - R[:, 2] * peg_in_hole.TUBE_HALF_LENGTH_M

    def _align(self, hole: np.ndarray, tolerance_m: float) -> Steps:
        """Look, then turn the hand to stand the tube upright and shift it over the hole; again
        until it looks right (within `tolerance_m`; or `MAX_ALIGN_MOVES` moves)."""
        c = self.config
        hand = self.hands["right"]
        for _ in range(self.MAX_ALIGN_MOVES):
            yield from self.wait(c.visual_delay_s + 0.1)
            _, R_tube = self.view.pose("tube")
            axis = R_tube[:, 2] * np.sign(R_tube[2, 2])
            tilt = float(np.arccos(np.clip(axis[2], -1.0, 1.0)))
            error = np.append(hole[:2] - self._bottom()[:2], 0.0)
            if np.linalg.norm(error) < tolerance_m and tilt < self.MAX_TILT_RAD:
                return
            R = hand.R_flange
            if tilt >= self.MAX_TILT_RAD:
                turn = np.cross(axis, [0.0, 0.0, 1.0])
                R = rotvec_to_mat(c.correction_gain * tilt * turn / np.linalg.norm(turn)) @ R
            yield from self.move("right", centre=hand.centre_m + c.correction_gain * error, R=R, precision_m=tolerance_m,
                                 max_speed_m_s=c.fine_speed_m_s)  # fmt: skip
        self.log("align_unfinished", error_mm=float(np.linalg.norm(hole[:2] - self._bottom()[:2]) * 1e3))

    def _push(self, push_m: float) -> Steps:
        """Push the tube `push_m` down; with haptics on and `push_slip_drop` > 0, stop where the
        tube is felt slipping in the pinch (the index's `felt_change` below -`push_slip_drop`
        while the thumb still touches): a jammed tube stays put while the fingers slide down it
        and the index pad unloads."""
        c = self.config
        hand = self.hands["right"]
        push = self.move("right", centre=hand.centre_m - [0.0, 0.0, push_m], precision_m=0.002, max_speed_m_s=0.5 * c.fine_speed_m_s)
        if self.feedback is None or c.push_slip_drop <= 0:
            yield from push
            return
        index = self.pinching("right")[0]
        for _ in push:
            if self.touching("right") and self.felt_change("right")[index] < -c.push_slip_drop:
                self.log("slip_felt", bottom_above_rim_mm=float((self._bottom()[2] - self.env.rim_z_m) * 1e3))
                return
            yield

    def script(self) -> Steps:
        env = self.env
        c = self.config
        hand = self.hands["right"]
        grasp_dz = self.grasps["tube"].offset_z_m
        yield from self.pick("tube", "tube", lambda pos, R: pos + R[:, 2] * grasp_dz)  # along the seen tube's axis
        if not self.picked:
            self.give_up("grasp_failed")
            return
        hole = self.view.point("target_hole", [*env.target_hole_xy, env.rim_z_m])
        offset = self._bottom() - hand.centre_m
        yield from self.move("right", centre=hole + [0.0, 0.0, 0.03] - offset, precision_m=0.003, max_speed_m_s=c.carry_speed_m_s)
        yield from self.wait(0.3)
        tolerance_m = c.hole_align_tolerance_m
        yield from self._align(hole, tolerance_m)
        for attempt in range(1, self.PUSH_ATTEMPTS + 1):
            drop = self._bottom()[2] - (hole[2] + 0.002)
            yield from self.move("right", centre=hand.centre_m - [0.0, 0.0, drop], precision_m=0.002, max_speed_m_s=c.fine_speed_m_s)
            yield from self._align(hole, tolerance_m)
            depth_goal = hole[2] - peg_in_hole.SET_DEPTH_M - 0.004
            yield from self._push(self._bottom()[2] - depth_goal)
            yield from self.wait(c.visual_delay_s + 0.1)
            if self._bottom()[2] < hole[2] - 0.5 * peg_in_hole.SET_DEPTH_M:
                break
            self.log("insertion_stuck", attempt=attempt, bottom_above_rim_mm=float((self._bottom()[2] - hole[2]) * 1e3))
            yield from self.move("right", centre=hand.centre_m + [0.0, 0.0, 0.01 + max(0.0, self._bottom()[2] - hole[2])],
                                 max_speed_m_s=c.fine_speed_m_s)  # fmt: skip
            tolerance_m = c.retry_align_tolerance_m or tolerance_m  # more carefully, once jammed
            yield from self._align(hole, tolerance_m)
        yield from self.open_to("right", hand.shape.spec.release_m)
        yield from self.wait(0.3)
        yield from self.move("right", centre=hand.centre_m + [0.0, 0.0, 0.1], max_speed_m_s=c.carry_speed_m_s)
        yield from self.go_home("right")
        yield from self.wait(2.0)


class CubeStackOperator(SyntheticOperator):
    """Blue onto red, then yellow onto blue: pinch each cube across the face pair nearest to the
    operator's left-right axis, lift, carry over the cube below, lower (until it feels the cube
    land, where the haptic mapping renders contact events), let go; then home."""

    task = "CubeStack"
    watched = tuple(f"{name}_cube" for name in cube_stack.CUBES)

    def script(self) -> Steps:
        width = self.grasps["cube"].width_m
        for below, cube in (("red", "blue"), ("blue", "yellow")):
            _, R = self.view.pose(f"{cube}_cube")
            yield from self.pick("cube", f"{cube}_cube", axis_world=box_face_axis(R))
            if not self.picked:
                self.give_up("grasp_failed")
                return
            base, _ = self.view.pose(f"{below}_cube")
            yield from self.place("right", f"{cube}_cube", base + [0.0, 0.0, width - PLACE_PRESS_M], above_m=0.06,
                                  descend_speed_m_s=0.05, retreat_m=0.1, rest_m=base + [0.0, 0.0, width])  # fmt: skip
            yield from self.dwell()
        yield from self.go_home("right")
        yield from self.wait(3.0)


class FruitPlaceOperator(SyntheticOperator):
    """The orange, then the lime: pinch across y, lift, carry over the basket, let go 2 cm above
    the rim, retreat; then home."""

    task = "FruitPlace"
    watched = tuple(fruit_place.FRUITS)

    def script(self) -> Steps:
        env = self.env
        basket = self.view.point("basket", [*env.basket_xy, 0.0])
        for fruit in ("orange", "lime"):
            radius = fruit_place.FRUITS[fruit]["radius_m"]
            yield from self.pick(fruit, fruit)
            if not self.picked:
                self.give_up("grasp_failed")
                return
            drop = np.array([basket[0], basket[1], fruit_place.BASKET_WALL_M + fruit_place.BASKET_HEIGHT_M + radius + 0.02])
            yield from self.place("right", fruit, drop, above_m=0.04, retreat_m=0.08)
            yield from self.wait(0.5)
        yield from self.go_home("right")
        yield from self.wait(3.0)


class BimanualHandoverOperator(SyntheticOperator):
    """Right hand takes the container from above and brings it to the middle; the left hand
    comes in from the side and closes on it; the right lets go and withdraws; the left carries
    it a little up and away."""

    task = "BimanualHandover"
    watched = ("container",)
    HANDOVER_M = (0.5, -0.02)

    def script(self) -> Steps:
        c = self.config
        h = bimanual_handover.BOTTLE_HALF_HEIGHT_M
        right, left = self.hands["right"], self.hands["left"]
        yield from self.pick("top", "container")
        if not self.picked:
            self.give_up("grasp_failed")
            return
        offset = self.carried_offset("right", "container")
        handover = np.array([*self.HANDOVER_M, h + 0.12])
        yield from self.move("right", centre=handover - offset, precision_m=0.01, max_speed_m_s=c.carry_speed_m_s)
        yield from self.wait(0.5)
        yield from self.pick("side", "container", approach_m=0.1, settle_s=0.6, check_lift=False)
        yield from self.open_to("right", right.shape.spec.open_m)
        yield from self.move("right", centre=right.centre_m + [0.0, 0.0, 0.1], max_speed_m_s=c.carry_speed_m_s)
        yield from self.move("left", centre=left.centre_m + [0.0, 0.05, 0.03], precision_m=0.01, max_speed_m_s=0.1)
        yield from self.wait(3.0)


class EggTransferOperator(SyntheticOperator):
    """A light pinch across the egg (4 mm squeeze), lift, carry over the bowl, set it down on the
    bowl floor, open slowly, retreat; then home."""

    task = "EggTransfer"
    watched = ("egg",)

    def script(self) -> Steps:
        env = self.env
        yield from self.pick("egg", "egg")
        if not self.picked:
            self.give_up("grasp_failed")
            return
        bowl = self.view.point("bowl", [*env.bowl_xy, 0.0])
        target = np.array([bowl[0], bowl[1], egg_transfer.BOWL_WALL_M + egg_transfer.EGG_RADII_M[0] + 0.003])
        yield from self.place("right", "egg", target, above_m=0.07, descend_speed_m_s=0.04, retreat_m=0.1)
        yield from self.go_home("right")
        yield from self.wait(3.0)


class ChipGraspOperator(SyntheticOperator):
    """Pinch the upright chip's faces (1.5 mm squeeze), lift it out of its stand, carry it over
    the container, let go 1 cm above the rim, retreat; then home."""

    task = "ChipGrasp"
    watched = ("chip",)

    def script(self) -> Steps:
        env = self.env
        yield from self.pick("chip", "chip")
        if not self.picked:
            self.give_up("grasp_failed")
            return
        box = self.view.point("container", [*env.container_xy, 0.0])
        top = chip_grasp.CONTAINER_WALL_M + chip_grasp.CONTAINER_HEIGHT_M + chip_grasp.CHIP_HALF_M[2] + 0.01
        yield from self.place("right", "chip", np.array([box[0], box[1], top]), above_m=0.04, retreat_m=0.08)
        yield from self.go_home("right")
        yield from self.wait(3.0)


class ChipGraspVariedOperator(ChipGraspOperator):
    """The chip operator on chips of different thickness: it sees this episode's chip (with its
    usual error in judging sizes) and, with haptics on, closes until it feels it."""

    task = "ChipGraspVaried"


OPERATORS: dict[str, type[SyntheticOperator]] = by_task(SyntheticOperator)
"""Task name -> its operator (every `SyntheticOperator` subclass, by its `task`)."""
