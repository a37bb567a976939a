"""PegInHole: extract a tube from one hole of a block and insert it into the other."""

from __future__ import annotations

import mujoco
import numpy as np

from vihateleop_envs.assets.objects import add_cylinder_object, add_hole_block
from vihateleop_envs.env import TaskStatus, ViHaTeleopEnv
from vihateleop_envs.episode import Milestone
from vihateleop_envs.grasping import PinchGrasp
from vihateleop_envs.tasks.shaping import closeness, tilt_rad

TUBE_RADIUS_M = 0.012
TUBE_HALF_LENGTH_M = 0.045
TUBE_MASS_KG = 0.03
HOLE_HALF_WIDTH_M = 0.0135
"""Square holes 27 mm wide: 1.5 mm radial clearance around the 24 mm tube (3 mm diametral)."""
HOLE_DEPTH_M = 0.035
HOLE_FLOOR_M = 0.01
HOLE_SPACING_M = 0.16
SET_DEPTH_M = 0.025
"""The tube counts as inserted once its bottom is this far below the hole's rim."""
MAX_TILT_RAD = np.radians(10.0)
MAX_OFFSET_M = 0.004


class PegInHoleEnv(ViHaTeleopEnv):
    """Pull the tube out of its hole and insert it into the other hole of the block.

    ## Description
    A static block with two square holes 16 cm apart (along y) stands on the table; an upright
    24 mm plastic tube (90 mm, 30 g) sits in one of them, 35 mm deep. Lift it out and insert it into
    the other hole. The holes leave 1.5 mm radial clearance, so the insertion is contact-critical.

    ## Action Space
    Box(23,): FR3 joint targets (7) then LEAP joint targets (16), rad; see `ViHaTeleopEnv`.

    ## Observation Space
    `agent_pos` (23,), `point_cloud` (N, 3), `tactile` (3, H, W), `tactile_points` (3HW, 4),
    optional `pixels`; see `ViHaTeleopEnv`.

    ## Rewards
    Sparse: 1 on success. Dense (`info["reward_terms"]`, summed): `reach` = closeness of the pinch
    point to the tube (scale 0.1 m); `lift` = 1 while the tube bottom is above the block's rim;
    `align` = closeness of the tube to the target hole, horizontally (scale 0.05 m), once lifted
    or inserting; `insert` = insertion depth / set depth in the target hole (0-1); `success` = 10.

    ## Starting State
    Robot at home. Block centre x ~ U(0.48, 0.56) m, y ~ U(-0.03, 0.03) m, on the table; the tube
    starts in the +y or the -y hole (fair coin), the target is the other one.

    ## Episode End
    Success (terminates): tube in the target hole with its bottom at least 25 mm below the rim,
    within 10 degrees of upright and 4 mm of the hole axis. Truncation at 40 s (800 steps).

    ## Arguments
    Those of `ViHaTeleopEnv`: num_points, tactile_resolution, include_pixels, pixels_size,
    reward_type ("dense" | "sparse"), render_mode, render_size, render_camera, menagerie_root.

    ## Version History
    v0: first version.
    """

    task_name = "PegInHole"
    episode_s = 40.0
    privileged_bodies = ("tube",)
    privileged_target_dim = 3
    task_description = "Pull the tube out of its hole and insert it into the other hole."
    milestones = (Milestone("tube lifted", "lift", 0.0), Milestone("tube in the hole", "insert", 0.0))
    grasps = {"tube": PinchGrasp(2 * TUBE_RADIUS_M, 0.012, ("if",), offset_z_m=TUBE_HALF_LENGTH_M - 0.018, lift_m=0.075,
                                 axis_world=(1.0, 0.0, 0.0))}  # fmt: skip
    """Thumb against index near the tube's top, above the block it stands in."""

    def _add_objects(self, spec: mujoco.MjSpec) -> None:
        offsets = [(0.0, HOLE_SPACING_M / 2), (0.0, -HOLE_SPACING_M / 2)]
        add_hole_block(spec, "hole_block", (0.52, 0.0, 0.0), offsets, HOLE_HALF_WIDTH_M, HOLE_DEPTH_M, floor_m=HOLE_FLOOR_M)
        add_cylinder_object(spec, "tube", TUBE_RADIUS_M, TUBE_HALF_LENGTH_M, TUBE_MASS_KG, (0.95, 0.45, 0.1, 1.0))

    def _reset_objects(self, rng: np.random.Generator) -> None:
        self._block_xy = np.array([rng.uniform(0.48, 0.56), rng.uniform(-0.03, 0.03)])
        self.move_fixture("hole_block", [*self._block_xy, 0.0])
        start_sign = 1.0 if rng.random() < 0.5 else -1.0
        self.start_hole_xy = self._block_xy + [0.0, start_sign * HOLE_SPACING_M / 2]
        self.target_hole_xy = self._block_xy - [0.0, start_sign * HOLE_SPACING_M / 2]
        self.set_object_pose("tube", [*self.start_hole_xy, HOLE_FLOOR_M + TUBE_HALF_LENGTH_M])

    @property
    def rim_z_m(self) -> float:
        return HOLE_FLOOR_M + HOLE_DEPTH_M

    def tube_state(self) -> tuple[np.ndarray, float, float]:
        """Tube bottom centre (world, m), horizontal offset from the target hole axis (m), tilt (rad)."""
        pos, R = self.object_pose("tube")
        bottom = pos - R[:, 2] * TUBE_HALF_LENGTH_M
        return bottom, float(np.linalg.norm(bottom[:2] - self.target_hole_xy)), tilt_rad(R)

    def _privileged_targets(self) -> np.ndarray:
        """Target hole centre at its rim (3)."""
        return np.array([*self.target_hole_xy, self.rim_z_m])

    def _evaluate(self) -> TaskStatus:
        bottom, offset, tilt = self.tube_state()
        depth = self.rim_z_m - bottom[2]
        in_target = offset < HOLE_HALF_WIDTH_M
        success = bool(in_target and depth >= SET_DEPTH_M and tilt <= MAX_TILT_RAD and offset <= MAX_OFFSET_M)
        lifted = bottom[2] > self.rim_z_m
        terms = {
            "reach": closeness(np.linalg.norm(self.pinch_point() - self.object_pose("tube")[0])),
            "lift": float(lifted),
            "align": closeness(offset, 0.05) if (lifted or in_target) else 0.0,
            "insert": float(np.clip(depth / SET_DEPTH_M, 0, 1)) if in_target else 0.0,
            "success": 10.0 * success,
        }
        return TaskStatus(success=success, reward_terms=terms, extra={"insertion_depth_m": float(depth) if in_target else 0.0})
