"""Scripted experts: one per task, acting in joint space with privileged object poses.

Each expert is a generator script over the primitives of `demos/skills.py` (pinch poses by IK,
straight-line moves, pick and place). They are the fallback data source and an upper reference
for the synthetic operators. `make_expert(env)` picks the one for the env's task; `act()` returns
the next action and keeps holding the last command once the script is done.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import ClassVar

import numpy as np

from vihateleop_envs.demos import by_task
from vihateleop_envs.demos.skills import ArmSkills
from vihateleop_envs.env import ViHaTeleopEnv
from vihateleop_envs.grasping import GraspPlanningError
from vihateleop_envs.tasks import bimanual_handover, chip_grasp, egg_transfer, fruit_place, peg_in_hole


class ScriptedExpert:
    """Base class: subclasses set `task` and write `script()`, a generator of actions."""

    task: ClassVar[str] = ""

    def __init__(self, env: ViHaTeleopEnv):
        self.env = env
        self._script: Iterator[np.ndarray] | None = None
        self.planning_failure: str | None = None

    def reset(self) -> None:
        """Call after `env.reset`: the script reads the new object poses lazily."""
        self._script = self.script()
        self.planning_failure = None

    def act(self) -> np.ndarray:
        if self._script is None:
            self.reset()
        try:
            return next(self._script)
        except StopIteration:
            return self.env.last_targets
        except GraspPlanningError as exc:
            self.planning_failure = str(exc)
            self._script = iter(())
            return self.env.last_targets

    def script(self) -> Iterator[np.ndarray]:
        raise NotImplementedError


class PegInHoleExpert(ScriptedExpert):
    """Thumb-index pinch near the tube top; lift; servo the tube bottom onto the target hole axis
    (the 1.5 mm clearance leaves no room for open-loop placement); push it down; let go."""

    task = "PegInHole"

    def script(self):
        env = self.env
        arm = ArmSkills(env)
        grasp = env.grasps["tube"]
        pinch = arm.pinch_for(grasp)
        yield from arm.pick("tube", pinch, grasp_offset_m=(0, 0, grasp.offset_z_m), lift_m=grasp.lift_m)
        offset = arm.carried_offset("tube", pinch)
        above_z = env.rim_z_m + peg_in_hole.TUBE_HALF_LENGTH_M + 0.03
        yield from arm.move_pinch([*env.target_hole_xy, above_z] - offset, pinch, pinch.closed.q_hand, 1.5)
        yield from arm.hold(0.3)
        hand = pinch.closed.q_hand
        for _ in range(120):  # servo: 1.5 mm per step down, xy error fed back with gain 0.6
            bottom, _, _ = env.tube_state()
            depth = env.rim_z_m - bottom[2]
            if depth >= peg_in_hole.SET_DEPTH_M + 0.004:
                break
            error = np.append(env.target_hole_xy - bottom[:2], 0.0) if depth < 0.002 else np.zeros(3)
            if depth < 0.0 and np.linalg.norm(error) > 0.0008:
                step = 0.6 * error  # align before entering
            else:
                step = 0.6 * error + [0.0, 0.0, -0.0015]
            q = arm.solve(arm.here(pinch) + step, pinch.R_world_flange, pinch.reference, hand, arm.command())
            yield arm.full_action(q)
        yield from arm.move_joints(np.concatenate([arm.command()[:7], pinch.release.q_hand]), 0.6)
        yield from arm.move_pinch(arm.here(pinch) + [0, 0, 0.1], pinch, pinch.open.q_hand, 1.0)
        yield from arm.hold(1.0)


class CubeStackExpert(ScriptedExpert):
    task = "CubeStack"

    def script(self):
        env = self.env
        arm = ArmSkills(env)
        grasp = env.grasps["cube"]
        width = grasp.width_m
        for below, cube in (("red", "blue"), ("blue", "yellow")):
            _, R_cube = env.object_pose(f"{cube}_cube")
            pinch = arm.pinch_for(grasp, R_cube)
            yield from arm.pick(f"{cube}_cube", pinch, grasp_offset_m=(0, 0, grasp.offset_z_m), lift_m=grasp.lift_m)
            base = env.object_pose(f"{below}_cube")[0]
            yield from arm.place(f"{cube}_cube", pinch, base + [0, 0, width - 0.003], above_m=0.06, descend_speed_m_s=0.05)
        yield from arm.move_joints(env.robots[0].home(), 1.5)
        yield from arm.hold(2.0)


class FruitPlaceExpert(ScriptedExpert):
    task = "FruitPlace"

    def script(self):
        env = self.env
        arm = ArmSkills(env)
        for fruit in ("orange", "lime"):
            radius = fruit_place.FRUITS[fruit]["radius_m"]
            grasp = env.grasps[fruit]
            pinch = arm.pinch_for(grasp)
            yield from arm.pick(fruit, pinch, grasp_offset_m=(0, 0, grasp.offset_z_m), lift_m=grasp.lift_m)
            drop = np.array([*env.basket_xy, fruit_place.BASKET_WALL_M + fruit_place.BASKET_HEIGHT_M + radius + 0.02])
            yield from arm.place(fruit, pinch, drop, above_m=0.04, retreat_m=0.08)
            yield from arm.hold(0.5)
        yield from arm.move_joints(env.robots[0].home(), 1.5)
        yield from arm.hold(2.0)


class BimanualHandoverExpert(ScriptedExpert):
    """Right hand lifts the container from above; the left takes it from the side; the right lets go."""

    task = "BimanualHandover"

    def script(self):
        env = self.env
        right, left = ArmSkills(env, 0), ArmSkills(env, 1)
        h = bimanual_handover.BOTTLE_HALF_HEIGHT_M
        top_grasp, side_grasp = env.grasps["top"], env.grasps["side"]
        top = right.pinch_for(top_grasp)
        yield from right.pick("container", top, grasp_offset_m=(0, 0, top_grasp.offset_z_m), lift_m=top_grasp.lift_m)
        offset = right.carried_offset("container", top)
        handover = np.array([0.5, -0.02, h + 0.12])
        yield from right.move_pinch(handover - offset, top, top.closed.q_hand, 2.0, speed_limit_m_s=0.15)
        yield from right.hold(0.5)
        side = left.pinch_for(side_grasp)
        yield from left.pick("container", side, grasp_offset_m=(0, 0, side_grasp.offset_z_m), approach_m=0.1,
                             lift_m=side_grasp.lift_m, settle_s=0.6)  # fmt: skip
        yield from right.move_joints(np.concatenate([right.command()[:7], top.open.q_hand]), 0.8)
        here = right.here(top)
        yield from right.move_pinch(here + [0, 0, 0.1], top, top.open.q_hand, 1.0)
        here = left.here(side)
        yield from left.move_pinch(here + [0, 0.05, 0.03], side, side.closed.q_hand, 1.0, speed_limit_m_s=0.1)
        yield from left.hold(2.0)


class EggTransferExpert(ScriptedExpert):
    """A light pinch (4 mm squeeze: about 1.5 N on the thumb against a 2.5 N break force), closed
    and opened slowly; the egg is set down on the bowl floor before the hand opens."""

    task = "EggTransfer"

    def script(self):
        env = self.env
        arm = ArmSkills(env)
        grasp = env.grasps["egg"]
        pinch = arm.pinch_for(grasp)
        yield from arm.pick("egg", pinch, grasp_offset_m=(0, 0, grasp.offset_z_m), lift_m=grasp.lift_m, close_s=1.5)
        target = np.array([*env.bowl_xy, egg_transfer.BOWL_WALL_M + egg_transfer.EGG_RADII_M[0] + 0.003])
        yield from arm.place("egg", pinch, target, above_m=0.07, descend_speed_m_s=0.04, open_s=1.5, retreat_m=0.1)
        yield from arm.move_joints(env.robots[0].home(), 1.5)
        yield from arm.hold(2.0)


class ChipGraspExpert(ScriptedExpert):
    task = "ChipGrasp"

    def script(self):
        env = self.env
        arm = ArmSkills(env)
        grasp = env.episode_grasp("chip")
        pinch = arm.pinch_for(grasp)
        yield from arm.pick("chip", pinch, grasp_offset_m=(0, 0, grasp.offset_z_m), lift_m=grasp.lift_m)
        drop = np.array([*env.container_xy, chip_grasp.CONTAINER_WALL_M + chip_grasp.CONTAINER_HEIGHT_M + chip_grasp.CHIP_HALF_M[2] + 0.01])
        yield from arm.place("chip", pinch, drop, above_m=0.04, open_s=1.5, retreat_m=0.08)
        yield from arm.move_joints(env.robots[0].home(), 1.5)
        yield from arm.hold(2.0)


class ChipGraspVariedExpert(ChipGraspExpert):
    """The chip expert, pinching this episode's chip (it knows the thickness)."""

    task = "ChipGraspVaried"


EXPERTS: dict[str, type[ScriptedExpert]] = by_task(ScriptedExpert)
"""Task name -> its expert (every `ScriptedExpert` subclass in this module, by its `task`)."""


def make_expert(task: str, env: ViHaTeleopEnv) -> ScriptedExpert:
    if task not in EXPERTS:
        raise KeyError(f"no scripted expert for {task!r}; available: {sorted(EXPERTS)}")
    return EXPERTS[task](env)
