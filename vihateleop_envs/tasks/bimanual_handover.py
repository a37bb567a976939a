"""BimanualHandover: two arms pass a liquid container from the right hand to the left."""

from __future__ import annotations

import mujoco
import numpy as np

from vihateleop_envs.assets.objects import add_cylinder_object
from vihateleop_envs.contacts import FingerForces
from vihateleop_envs.env import TaskStatus, ViHaTeleopEnv
from vihateleop_envs.episode import Milestone
from vihateleop_envs.grasping import PinchGrasp
from vihateleop_envs.tasks.shaping import closeness, tilt_rad

BOTTLE_RADIUS_M = 0.03
BOTTLE_HALF_HEIGHT_M = 0.075
BOTTLE_MASS_KG = 0.25
"""A 6 x 15 cm container holding about 200 ml."""
SPILL_ANGLE_RAD = np.radians(30.0)
LIFT_M = 0.05


class BimanualHandoverEnv(ViHaTeleopEnv):
    """Pick the container up with the right hand and hand it over to the left, without spilling.

    ## Description
    Two FR3 + LEAP arms stand 70 cm apart (right at y = -0.35 m, left at y = +0.35 m in the world
    frame midway between their bases). An upright liquid container (6 x 15 cm, 250 g) stands in
    front of the right arm. Lift it with the right hand, pass it to the left hand and let go with
    the right; it must never tip more than 30 degrees from upright (liquid would spill).

    ## Action Space
    Box(46,): right arm (7 FR3 + 16 LEAP joint targets, rad) then left arm (the same).

    ## Observation Space
    `agent_pos` (46,), `point_cloud` (N, 3) and `tactile_points` (6HW, 4) in the midway world
    frame, `tactile` (6, H, W) (right thumb, index, middle, then left), optional `pixels`.

    ## Rewards
    Sparse: 1 on success. Dense (summed `info["reward_terms"]`): `reach_right` = closeness of the
    right pinch point to the container while the left hand does not hold it; `reach_left` =
    closeness of the left pinch point to it; `lift` = 1 while its bottom is 5 cm above the table;
    `left_only` = 1 while the left hand touches it and the right does not; `upright` =
    1 - tilt / spill angle (>= 0); `success` = 10.

    ## Starting State
    Robots at home. Container upright at x ~ U(0.45, 0.55), y ~ U(-0.3, -0.2) m, yaw irrelevant.

    ## Episode End
    Success (terminates): touched by the left hand alone, its bottom at least 5 cm above the
    table, tilt within 30 degrees. Failure (terminates, `info["failure"] == "spilled"`): tilt past
    30 degrees at any control step. Truncation at 40 s (800 steps).

    ## Arguments
    Those of `ViHaTeleopEnv`.

    ## Version History
    v0: first version.
    """

    task_name = "BimanualHandover"
    retarget_parallelism = False  # a power grasp
    bimanual = True
    episode_s = 40.0
    privileged_bodies = ("container",)
    task_description = "Pick up the container with the right hand and hand it over to the left hand without spilling."
    milestones = (Milestone("container lifted", "lift", 0.0), Milestone("held by the left hand alone", "left_only", 0.0))
    grasps = {
        "top": PinchGrasp(2 * BOTTLE_RADIUS_M, 0.02, offset_z_m=BOTTLE_HALF_HEIGHT_M - 0.03, lift_m=0.12, axis_world=(1.0, 0.0, 0.0)),
        "side": PinchGrasp(2 * BOTTLE_RADIUS_M, 0.02, offset_z_m=-0.035, lift_m=0.0, axis_world=(1.0, 0.0, 0.0),
                           approach_world=(0.0, -1.0, 0.0), side="left"),
    }  # fmt: skip
    """The right hand takes the container from above, the left from the side, below the right."""
    crop_min_m = (0.15, -0.75, 0.004)
    crop_max_m = (0.95, 0.75, 0.6)

    def _add_objects(self, spec: mujoco.MjSpec) -> None:
        add_cylinder_object(spec, "container", BOTTLE_RADIUS_M, BOTTLE_HALF_HEIGHT_M, BOTTLE_MASS_KG, (0.3, 0.7, 0.9, 1.0))

    def _after_compile(self) -> None:
        self._fingers = FingerForces(self.model, self.robots)
        self._container = self._fingers.body_mask([self.body_id("container")])

    def _reset_objects(self, rng: np.random.Generator) -> None:
        xy = [rng.uniform(0.45, 0.55), rng.uniform(-0.3, -0.2)]
        self.set_object_pose("container", [*xy, BOTTLE_HALF_HEIGHT_M + 1e-4])

    def _evaluate(self) -> TaskStatus:
        pos, R = self.object_pose("container")
        tilt = tilt_rad(R)
        right, left = self._fingers.touching_hands(self.data, self._container)
        bottom_z = pos[2] - BOTTLE_HALF_HEIGHT_M * abs(R[2, 2]) - BOTTLE_RADIUS_M * np.sqrt(max(0.0, 1 - R[2, 2] ** 2))
        lifted = bottom_z >= LIFT_M
        spilled = tilt > SPILL_ANGLE_RAD
        success = bool(left and not right and lifted and not spilled)
        terms = {
            "reach_right": 0.0 if left else closeness(np.linalg.norm(self.pinch_point(0) - pos)),
            "reach_left": closeness(np.linalg.norm(self.pinch_point(1) - pos)),
            "lift": float(lifted),
            "left_only": float(left and not right),
            "upright": max(0.0, 1.0 - tilt / SPILL_ANGLE_RAD),
            "success": 10.0 * success,
        }
        return TaskStatus(
            success=success,
            failure="spilled" if spilled else None,
            reward_terms=terms,
            extra={"tilt_rad": tilt, "held_by": {"right": bool(right), "left": bool(left)}},
        )
