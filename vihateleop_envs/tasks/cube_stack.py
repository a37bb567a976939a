"""CubeStack: stack three cubes into a tower: red at the bottom, then blue, then yellow."""

from __future__ import annotations

import mujoco
import numpy as np

from vihateleop_envs.assets.objects import add_box_object
from vihateleop_envs.contacts import FingerForces
from vihateleop_envs.env import TaskStatus, ViHaTeleopEnv
from vihateleop_envs.episode import Milestone
from vihateleop_envs.grasping import PinchGrasp
from vihateleop_envs.tasks.shaping import closeness, yaw_quat

CUBE_HALF_M = 0.025
CUBE_MASS_KG = 0.08
CUBES = ("red", "blue", "yellow")
"""Tower order, bottom to top; blue and yellow are the cubes of the paper's ablation."""
COLOURS = {"red": (0.85, 0.2, 0.15, 1.0), "blue": (0.15, 0.35, 0.85, 1.0), "yellow": (0.95, 0.8, 0.15, 1.0)}
STACK_TOLERANCE_M = 0.008
"""Largest horizontal offset of a cube from the one below it that still counts as stacked."""
REST_SPEED_M_S = 0.02
HOLD_S = 0.5
SPAWN_X_M = (0.42, 0.62)
SPAWN_Y_M = (-0.2, 0.2)
MIN_SEPARATION_M = 0.09


class CubeStackEnv(ViHaTeleopEnv):
    """Stack the blue cube on the red one and the yellow cube on the blue one.

    ## Description
    Three 5 cm cubes (80 g) lie on the table. Build a tower red - blue - yellow (bottom to top)
    and let go of it: each cube must sit on the one below within 8 mm horizontally and 5 mm of the
    stacked height, at rest, with no hand touching any cube, for 0.5 s.

    ## Action Space
    Box(23,): FR3 joint targets (7) then LEAP joint targets (16), rad; see `ViHaTeleopEnv`.

    ## Observation Space
    `agent_pos` (23,), `point_cloud` (N, 3), `tactile` (3, H, W), `tactile_points` (3HW, 4),
    optional `pixels`; see `ViHaTeleopEnv`.

    ## Rewards
    Sparse: 1 on success. Dense (summed `info["reward_terms"]`): `reach` = closeness of the pinch
    point to the next cube to place (blue, then yellow; scale 0.1 m); `lift` = 1 while that cube is
    2 cm above the table; `place` = closeness of that cube to its place on the tower (scale 0.05 m);
    `stacked` = number of correctly stacked cubes above red (0-2); `success` = 10.

    ## Starting State
    Robot at home. Cube centres uniform in x in [0.42, 0.62] m, y in [-0.2, 0.2] m, at least 9 cm
    apart (rejection sampling), yaw uniform in [-pi/4, pi/4], resting on the table.

    ## Episode End
    Success after the 0.5 s hold (terminates). Truncation at 60 s (1200 steps).

    ## Arguments
    Those of `ViHaTeleopEnv`.

    ## Version History
    v0: first version.
    """

    task_name = "CubeStack"
    episode_s = 60.0
    privileged_bodies = tuple(f"{name}_cube" for name in CUBES)
    task_description = "Stack the blue cube on the red cube, then the yellow cube on the blue cube."
    milestones = (Milestone("a cube lifted", "lift", 0.0), Milestone("blue on red", "stacked", 0.0))
    grasps = {"cube": PinchGrasp(2 * CUBE_HALF_M, 0.015, offset_z_m=0.004, lift_m=0.12, axis_world=None)}
    """One grasp for each cube: across the faces nearest the left-right axis."""

    def _add_objects(self, spec: mujoco.MjSpec) -> None:
        for name in CUBES:
            add_box_object(spec, f"{name}_cube", [CUBE_HALF_M] * 3, CUBE_MASS_KG, COLOURS[name])

    def _reset_objects(self, rng: np.random.Generator) -> None:
        placed: list[np.ndarray] = []
        while len(placed) < len(CUBES):
            xy = np.array([rng.uniform(*SPAWN_X_M), rng.uniform(*SPAWN_Y_M)])
            if all(np.linalg.norm(xy - p) >= MIN_SEPARATION_M for p in placed):
                placed.append(xy)
        for name, xy in zip(CUBES, placed):
            self.set_object_pose(f"{name}_cube", [*xy, CUBE_HALF_M + 1e-4], yaw_quat(rng.uniform(-np.pi / 4, np.pi / 4)))

    def _after_compile(self) -> None:
        self._fingers = FingerForces(self.model, self.robots)
        self._cube_bodies = self._fingers.body_mask([self.body_id(f"{n}_cube") for n in CUBES])

    def _after_reset(self) -> None:
        self._held_steps = 0

    def stacked_count(self) -> int:
        """How many cubes above red sit correctly, counting from the bottom (0, 1 or 2)."""
        positions = [self.object_pose(f"{n}_cube")[0] for n in CUBES]
        count = 0
        for below, above in zip(positions, positions[1:]):
            horizontal = np.linalg.norm(above[:2] - below[:2])
            vertical = abs(above[2] - below[2] - 2 * CUBE_HALF_M)
            if horizontal > STACK_TOLERANCE_M or vertical > 0.005:
                break
            count += 1
        return count

    def _evaluate(self) -> TaskStatus:
        stacked = self.stacked_count()
        speeds = [self.object_speed(f"{n}_cube") for n in CUBES]
        released = not self._fingers.touching_hands(self.data, self._cube_bodies).any()
        resting = stacked == 2 and released and max(speeds) < REST_SPEED_M_S
        self._held_steps = self._held_steps + 1 if resting else 0
        success = self._held_steps * self.control_dt_s >= HOLD_S
        next_cube = CUBES[min(stacked + 1, 2)]
        below = self.object_pose(f"{CUBES[min(stacked, 1)]}_cube")[0]
        cube = self.object_pose(f"{next_cube}_cube")[0]
        goal = below + [0.0, 0.0, 2 * CUBE_HALF_M]
        terms = {
            "reach": closeness(np.linalg.norm(self.pinch_point() - cube)),
            "lift": float(cube[2] > CUBE_HALF_M + 0.02),
            "place": closeness(np.linalg.norm(cube - goal), 0.05),
            "stacked": float(stacked),
            "success": 10.0 * success,
        }
        return TaskStatus(success=success, reward_terms=terms, extra={"stacked": stacked})
