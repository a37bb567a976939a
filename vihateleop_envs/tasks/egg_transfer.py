"""EggTransfer: pick up an egg and place it in a bowl without breaking it."""

from __future__ import annotations

import mujoco
import numpy as np

from vihateleop_envs.assets.objects import add_ring_container, add_round_object
from vihateleop_envs.env import TaskStatus
from vihateleop_envs.episode import Milestone
from vihateleop_envs.grasping import PinchGrasp
from vihateleop_envs.tasks.fragile import FragileObjectEnv
from vihateleop_envs.tasks.shaping import closeness

EGG_RADII_M = (0.022, 0.022, 0.028)
"""A medium hen's egg, 44 x 44 x 56 mm."""
EGG_MASS_KG = 0.06
BOWL_INNER_RADIUS_M = 0.06
BOWL_HEIGHT_M = 0.045
BOWL_WALL_M = 0.006
REST_SPEED_M_S = 0.03
_LYING = (np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0)  # long axis horizontal (rotated about x)


class EggTransferEnv(FragileObjectEnv):
    """Move the egg into the bowl; squeezing any finger past 2.5 N breaks it.

    ## Description
    A 60 g egg (44 x 44 x 56 mm ellipsoid, rolling friction so it stays put) lies on its side on
    the table next to a bowl (12 cm inside, 4.5 cm deep, flared walls). Place it in the bowl. The
    egg breaks when the normal force of any one finger on it exceeds 2.5 N at any physics step
    (an estimate that fits a gentle LEAP pinch of 1-2 N total and a hard one of 5-8 N).

    ## Action Space
    Box(23,): FR3 joint targets (7) then LEAP joint targets (16), rad; see `ViHaTeleopEnv`.

    ## Observation Space
    `agent_pos` (23,), `point_cloud` (N, 3), `tactile` (3, H, W), `tactile_points` (3HW, 4),
    optional `pixels`; see `ViHaTeleopEnv`.

    ## Rewards
    Sparse: 1 on success. Dense (summed `info["reward_terms"]`): `reach` = closeness of the pinch
    point to the egg (scale 0.1 m); `lift` = 1 while the egg is 2 cm above the table; `place` =
    closeness of the egg to the bowl centre (scale 0.1 m); `gentle` = -1 times the fraction of the
    break force the hardest finger applies now; `success` = 10.

    ## Starting State
    Robot at home. Egg at x ~ U(0.45, 0.55), y ~ U(0.02, 0.12) m, lying along x; bowl centre at
    x ~ U(0.45, 0.55), y ~ U(-0.16, -0.1) m.

    ## Episode End
    Success (terminates): egg centre within the bowl radius and below its rim, at rest (< 3 cm/s),
    not touched by the hand. Failure (terminates, `info["failure"] == "broken"`). Truncation at
    30 s (600 steps). Info adds `finger_force_n`, `peak_finger_force_n`, `broken`.

    ## Arguments
    Those of `ViHaTeleopEnv`.

    ## Version History
    v0: first version.
    """

    task_name = "EggTransfer"
    episode_s = 30.0
    privileged_bodies = ("egg",)
    privileged_target_dim = 2
    task_description = "Pick up the egg and place it in the bowl without breaking it."
    milestones = (Milestone("egg lifted", "lift", 0.0),)
    grasps = {"egg": PinchGrasp(2 * EGG_RADII_M[0], 0.004, offset_z_m=0.002, lift_m=0.12, fragile=True)}
    """A light pinch across the lying egg: about 1.5 N on the thumb against the 2.5 N break force."""
    fragile_body = "egg"
    break_force_n = 2.5

    def _add_objects(self, spec: mujoco.MjSpec) -> None:
        add_ring_container(spec, "bowl", (0.5, -0.13, 0.0), BOWL_INNER_RADIUS_M, BOWL_HEIGHT_M, BOWL_WALL_M,
                           segments=16, flare_rad=0.35, rgba=(0.9, 0.9, 0.85, 1.0))  # fmt: skip
        add_round_object(spec, "egg", EGG_RADII_M, EGG_MASS_KG, (0.95, 0.9, 0.8, 1.0))

    def _reset_objects(self, rng: np.random.Generator) -> None:
        self.bowl_xy = np.array([rng.uniform(0.45, 0.55), rng.uniform(-0.16, -0.1)])
        self.move_fixture("bowl", [*self.bowl_xy, 0.0])
        self.set_object_pose("egg", [rng.uniform(0.45, 0.55), rng.uniform(0.02, 0.12), EGG_RADII_M[0] + 1e-4], _LYING)

    def egg_in_bowl(self) -> bool:
        pos = self.object_pose("egg")[0]
        return bool(np.linalg.norm(pos[:2] - self.bowl_xy) < BOWL_INNER_RADIUS_M and pos[2] < BOWL_WALL_M + BOWL_HEIGHT_M)

    def _privileged_targets(self) -> np.ndarray:
        """Bowl centre xy (2)."""
        return np.asarray(self.bowl_xy)

    def _evaluate(self) -> TaskStatus:
        pos = self.object_pose("egg")[0]
        success = self.egg_in_bowl() and self.object_speed("egg") < REST_SPEED_M_S and not self.hand_touches_fragile()
        success = success and not self.broken
        terms = {
            "reach": closeness(np.linalg.norm(self.pinch_point() - pos)),
            "lift": float(pos[2] > EGG_RADII_M[0] + 0.02),
            "place": closeness(np.linalg.norm(pos - [*self.bowl_xy, BOWL_WALL_M + EGG_RADII_M[0]])),
            "gentle": -float(self._finger_force.max()) / self.break_force_n,
            "success": 10.0 * success,
        }
        return TaskStatus(success=success, failure="broken" if self.broken else None, reward_terms=terms, extra=self.fragile_info())
