"""ChipGrasp: pick a fragile chip out of its stand and drop it into a tube container."""

from __future__ import annotations

from dataclasses import replace
from typing import ClassVar

import mujoco
import numpy as np

from vihateleop_envs.assets.objects import (
    SLOT_STAND_BASE_M,
    SLOT_STAND_WALL_M,
    add_box_object,
    add_ring_container,
    add_slot_stand,
)
from vihateleop_envs.env import TaskStatus
from vihateleop_envs.episode import Milestone
from vihateleop_envs.grasping import PinchGrasp
from vihateleop_envs.tasks.fragile import FragileObjectEnv
from vihateleop_envs.tasks.shaping import closeness

CHIP_HALF_M = (0.025, 0.00125, 0.025)
"""A 50 x 50 mm chip, 2.5 mm thick, standing upright (its faces normal to y)."""
SLOT_CLEARANCE_M = 0.0006
"""Gap between each face of the chip and the stand's wall beside it."""
CHIP_MASS_KG = 0.003
STAND_WALL_HEIGHT_M = 0.012
CONTAINER_INNER_RADIUS_M = 0.04
CONTAINER_HEIGHT_M = 0.08
CONTAINER_WALL_M = 0.004
DROPPED_BELOW_M = 0.015
"""A chip whose centre is this low is lying on the table or nearly (upright it is at 31 mm): the
LEAP fingertips cannot pick it up again."""


class ChipGraspEnv(FragileObjectEnv):
    """Take the chip from its stand and put it into the tube container; it breaks above 1.2 N per finger.

    ## Description
    A potato chip (50 x 50 x 2.5 mm, 3 g) stands upright in the slot of a low stand, so that its
    faces can be pinched (a flat chip lying on the table cannot be picked up by the LEAP
    fingertips, whose tips reach 15 mm past the pad centres). Put it into the tube container
    (8 cm across, 8 cm tall). The chip breaks when the normal force of any one finger exceeds
    1.2 N at any physics step (an estimate).

    ## Action Space
    Box(23,): FR3 joint targets (7) then LEAP joint targets (16), rad; see `ViHaTeleopEnv`.

    ## Observation Space
    `agent_pos` (23,), `point_cloud` (N, 3), `tactile` (3, H, W), `tactile_points` (3HW, 4),
    optional `pixels`; see `ViHaTeleopEnv`.

    ## Rewards
    Sparse: 1 on success. Dense (summed `info["reward_terms"]`): `reach` = closeness of the pinch
    point to the chip (scale 0.1 m); `lift` = 1 while the chip's bottom is above the stand walls;
    `place` = closeness of the chip to the container axis 10 cm up (scale 0.1 m); `gentle` = -1
    times the fraction of the break force the hardest finger applies now; `success` = 10.

    ## Starting State
    Robot at home. Stand at x ~ U(0.48, 0.55), y ~ U(0.03, 0.1) m (slot along x); container
    centre at x ~ U(0.45, 0.55), y ~ U(-0.16, -0.1) m.

    ## Episode End
    Success (terminates): chip centre inside the container (within its radius, below its rim),
    not touched by the hand. Failure (terminates): `info["failure"] == "broken"`, or `"dropped"`
    when the chip's centre is below 15 mm outside the container (it lies on the table, where it
    cannot be picked up). Truncation at 30 s (600 steps). Info adds `finger_force_n`, `peak_finger_force_n`, `broken`.

    ## Arguments
    Those of `ViHaTeleopEnv`.

    ## Version History
    v0: first version.
    """

    task_name = "ChipGrasp"
    episode_s = 30.0
    privileged_bodies = ("chip",)
    privileged_target_dim = 2
    task_description = "Pick up the chip and put it into the tube container without breaking it."
    milestones = (Milestone("chip lifted", "lift", 0.0),)
    grasps = {"chip": PinchGrasp(2 * CHIP_HALF_M[1], 0.0015, offset_z_m=0.005, lift_m=0.1, fragile=True)}
    """Across the upright chip's faces, squeezed by 1.5 mm."""
    fragile_body = "chip"
    break_force_n = 1.2
    chip_thickness_range_m: ClassVar[tuple[float, float]] = (2 * CHIP_HALF_M[1], 2 * CHIP_HALF_M[1])
    """Each episode's chip is U(low, high) thick (no draw when they are equal); the stand's slot
    follows it."""

    def _add_objects(self, spec: mujoco.MjSpec) -> None:
        # built at the thickest chip, so that the compiled bounding volumes cover every episode's
        thickest_half_m = self.chip_thickness_range_m[1] / 2
        add_slot_stand(spec, "chip_stand", (0.5, 0.06, 0.0), thickest_half_m + SLOT_CLEARANCE_M, CHIP_HALF_M[0], STAND_WALL_HEIGHT_M)
        add_ring_container(spec, "container", (0.5, -0.13, 0.0), CONTAINER_INNER_RADIUS_M, CONTAINER_HEIGHT_M,
                           CONTAINER_WALL_M, segments=16, rgba=(0.8, 0.2, 0.2, 1.0))  # fmt: skip
        add_box_object(spec, "chip", (CHIP_HALF_M[0], thickest_half_m, CHIP_HALF_M[2]), CHIP_MASS_KG, (0.95, 0.8, 0.35, 1.0))

    def _reset_objects(self, rng: np.random.Generator) -> None:
        stand_xy = np.array([rng.uniform(0.48, 0.55), rng.uniform(0.03, 0.1)])
        self.move_fixture("chip_stand", [*stand_xy, 0.0])
        self.container_xy = np.array([rng.uniform(0.45, 0.55), rng.uniform(-0.16, -0.1)])
        self.move_fixture("container", [*self.container_xy, 0.0])
        low, high = self.chip_thickness_range_m
        self.chip_thickness_m = float(rng.uniform(low, high)) if high > low else float(high)
        self._size_chip(self.chip_thickness_m)
        self.set_object_pose("chip", [*stand_xy, SLOT_STAND_BASE_M + CHIP_HALF_M[2] + 1e-4])

    def _size_chip(self, thickness_m: float) -> None:
        """The chip `thickness_m` thick, the stand's walls `SLOT_CLEARANCE_M` off its faces."""
        self.resize_box("chip", (CHIP_HALF_M[0], thickness_m / 2, CHIP_HALF_M[2]))
        for j, sign in enumerate((1, -1)):
            wall = f"chip_stand_wall{j}"
            pos = self.model.geom(wall).pos.copy()
            pos[1] = sign * (thickness_m / 2 + SLOT_CLEARANCE_M + SLOT_STAND_WALL_M / 2)
            self.resize_box(wall, self.model.geom(wall).size, pos)

    def episode_grasp(self, name: str) -> PinchGrasp:
        """The chip's grasp is as wide as this episode's chip."""
        return replace(self.grasps[name], width_m=self.chip_thickness_m) if name == "chip" else self.grasps[name]

    def chip_in_container(self) -> bool:
        pos = self.object_pose("chip")[0]
        inside = np.linalg.norm(pos[:2] - self.container_xy) < CONTAINER_INNER_RADIUS_M
        return bool(inside and pos[2] < CONTAINER_WALL_M + CONTAINER_HEIGHT_M)

    def _privileged_targets(self) -> np.ndarray:
        """Container centre xy (2)."""
        return np.asarray(self.container_xy)

    def _evaluate(self) -> TaskStatus:
        pos = self.object_pose("chip")[0]
        success = self.chip_in_container() and not self.hand_touches_fragile() and not self.broken
        terms = {
            "reach": closeness(np.linalg.norm(self.pinch_point() - pos)),
            "lift": float(pos[2] - CHIP_HALF_M[2] > SLOT_STAND_BASE_M + STAND_WALL_HEIGHT_M),
            "place": closeness(np.linalg.norm(pos - [*self.container_xy, CONTAINER_HEIGHT_M + 0.02])),
            "gentle": -float(self._finger_force.max()) / self.break_force_n,
            "success": 10.0 * success,
        }
        dropped = pos[2] < DROPPED_BELOW_M and not self.chip_in_container()
        failure = "broken" if self.broken else "dropped" if dropped else None
        return TaskStatus(success=success, failure=failure, reward_terms=terms, extra=self.fragile_info())
