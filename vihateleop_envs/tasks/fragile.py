"""Shared mechanics of the fragile-object tasks: breakage checked at every physics step."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from vihateleop_envs.contacts import FingerForces
from vihateleop_envs.env import ViHaTeleopEnv


class FragileObjectEnv(ViHaTeleopEnv):
    """An object that breaks when any single finger pushes on it harder than `break_force_n`.

    The normal force of each finger (thumb, index, middle, ring; all links of the finger) on the
    object is summed over its contacts after every 500 Hz physics step, because the peaks between
    20 Hz samples run 5-40 % higher. Info adds `finger_force_n` (4,) at the end of the step,
    `peak_finger_force_n` (the episode's largest single-finger force so far) and `broken`.
    """

    fragile_body: ClassVar[str]
    break_force_n: ClassVar[float]

    def _after_compile(self) -> None:
        self._fingers = FingerForces(self.model, self.robots)
        self._fragile = self._fingers.body_mask([self.body_id(self.fragile_body)])

    def _after_reset(self) -> None:
        self.peak_finger_force_n = 0.0
        self.broken = False
        self._finger_force = np.zeros(4)

    def _after_physics_step(self) -> None:
        forces = self._fingers.normal_forces(self.data, self._fragile)[0]
        self._finger_force = forces
        peak = float(forces.max())
        if peak > self.peak_finger_force_n:
            self.peak_finger_force_n = peak
        if peak > self.break_force_n:
            self.broken = True

    def fragile_info(self) -> dict:
        return {
            "finger_force_n": self._finger_force.copy(),
            "peak_finger_force_n": self.peak_finger_force_n,
            "broken": self.broken,
        }

    def hand_touches_fragile(self) -> bool:
        return bool(self._fingers.touching_hands(self.data, self._fragile).any())
