"""FruitPlace: put an orange, then a lime, into the same basket."""

from __future__ import annotations

import mujoco
import numpy as np

from vihateleop_envs.assets.objects import add_open_box, add_round_object
from vihateleop_envs.env import TaskStatus, ViHaTeleopEnv
from vihateleop_envs.episode import Milestone
from vihateleop_envs.grasping import PinchGrasp
from vihateleop_envs.tasks.shaping import closeness

FRUITS = {
    "orange": dict(radius_m=0.032, mass_kg=0.12, rgba=(1.0, 0.55, 0.05, 1.0)),
    "lime": dict(radius_m=0.024, mass_kg=0.07, rgba=(0.45, 0.8, 0.15, 1.0)),
}
"""A small orange (mandarin, 64 mm) and a lime (48 mm); the orange goes in first."""
BASKET_INNER_HALF_M = (0.08, 0.08)
BASKET_HEIGHT_M = 0.06
BASKET_WALL_M = 0.005


class FruitPlaceEnv(ViHaTeleopEnv):
    """Place the orange in the basket, then the lime in the same basket.

    ## Description
    An orange (64 mm, 120 g) and a lime (48 mm, 70 g) lie on the table beside an open basket
    (16 x 16 cm inside, 6 cm deep). Put the orange in first, then the lime. The fruit have rolling
    friction so they do not roll away on their own.

    ## Action Space
    Box(23,): FR3 joint targets (7) then LEAP joint targets (16), rad; see `ViHaTeleopEnv`.

    ## Observation Space
    `agent_pos` (23,), `point_cloud` (N, 3), `tactile` (3, H, W), `tactile_points` (3HW, 4),
    optional `pixels`; see `ViHaTeleopEnv`.

    ## Rewards
    Sparse: 1 on success. Dense (summed `info["reward_terms"]`): for the current fruit (orange
    until it is in the basket, then lime): `reach` = closeness of the pinch point to it (scale
    0.1 m), `lift` = 1 while it is 2 cm above the table, `place` = closeness to the basket centre
    (scale 0.1 m); `in_basket` = number of fruit in the basket in the right order (0-2);
    `success` = 10.

    ## Starting State
    Robot at home. Basket centre x ~ U(0.48, 0.58), y ~ U(-0.22, -0.14) m. Orange and lime centres
    uniform in x in [0.42, 0.62], y in [0.0, 0.22] m, at least 8 cm apart, resting on the table.

    ## Episode End
    Success (terminates): both fruit in the basket (centre inside the inner walls and below the
    rim) and the orange got there first. A lime that enters before the orange makes success
    impossible for the episode (`info["order_violated"]` turns True; not terminal).
    Truncation at 45 s (900 steps).

    ## Arguments
    Those of `ViHaTeleopEnv`.

    ## Version History
    v0: first version.
    """

    task_name = "FruitPlace"
    retarget_parallelism = False  # a power grasp
    episode_s = 45.0
    privileged_bodies = tuple(FRUITS)
    privileged_target_dim = 2
    task_description = "Place the orange in the basket, then the lime in the same basket."
    milestones = (Milestone("a fruit lifted", "lift", 0.0), Milestone("the orange in the basket", "in_basket", 0.0))
    grasps = {name: PinchGrasp(2 * fruit["radius_m"], 0.015, lift_m=0.14) for name, fruit in FRUITS.items()}

    def _add_objects(self, spec: mujoco.MjSpec) -> None:
        add_open_box(spec, "basket", (0.53, -0.18, 0.0), BASKET_INNER_HALF_M, BASKET_HEIGHT_M, BASKET_WALL_M)
        for name, fruit in FRUITS.items():
            add_round_object(spec, name, [fruit["radius_m"]], fruit["mass_kg"], fruit["rgba"])

    def _reset_objects(self, rng: np.random.Generator) -> None:
        self.basket_xy = np.array([rng.uniform(0.48, 0.58), rng.uniform(-0.22, -0.14)])
        self.move_fixture("basket", [*self.basket_xy, 0.0])
        placed: list[np.ndarray] = []
        for name, fruit in FRUITS.items():
            while True:
                xy = np.array([rng.uniform(0.42, 0.62), rng.uniform(0.0, 0.22)])
                if all(np.linalg.norm(xy - p) >= 0.08 for p in placed):
                    break
            placed.append(xy)
            self.set_object_pose(name, [*xy, fruit["radius_m"] + 1e-4])

    def _after_reset(self) -> None:
        self.entered_order: list[str] = [f for f in FRUITS if self.in_basket(f)]

    def in_basket(self, fruit: str) -> bool:
        pos = self.object_pose(fruit)[0]
        inside = np.all(np.abs(pos[:2] - self.basket_xy) < np.asarray(BASKET_INNER_HALF_M))
        return bool(inside and pos[2] < BASKET_WALL_M + BASKET_HEIGHT_M)

    def _privileged_targets(self) -> np.ndarray:
        """Basket centre xy (2)."""
        return np.asarray(self.basket_xy)

    def _evaluate(self) -> TaskStatus:
        inside = {f: self.in_basket(f) for f in FRUITS}
        for fruit, now in inside.items():
            if now and fruit not in self.entered_order:
                self.entered_order.append(fruit)
        wrong_order = bool(self.entered_order) and self.entered_order[0] != "orange"
        success = all(inside.values()) and not wrong_order
        current = "lime" if inside["orange"] else "orange"
        pos = self.object_pose(current)[0]
        basket_centre = np.array([*self.basket_xy, BASKET_WALL_M + 0.03])
        terms = {
            "reach": closeness(np.linalg.norm(self.pinch_point() - pos)),
            "lift": float(pos[2] > FRUITS[current]["radius_m"] + 0.02),
            "place": closeness(np.linalg.norm(pos - basket_centre)),
            "in_basket": 0.0 if wrong_order else float(inside["orange"]) + float(inside["orange"] and inside["lime"]),
            "success": 10.0 * success,
        }
        return TaskStatus(
            success=success,
            reward_terms=terms,
            extra={"order_violated": wrong_order, "entered_order": list(self.entered_order)},
        )
