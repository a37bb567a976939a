"""What a synthetic operator sees: object and fixture poses and the robot hand, late and a little off.

The operator watches the scene as a person at the teleoperation screen would: where the task's
objects and fixtures are, where the robot's hand is (its fingertip pads, its flange), and how
far each of the thumb, index and middle fingertips still is from a watched object (the gap a
person judges when closing a grasp by eye; `gaps`, from `mj_geomDistance` between the distal
links' collision geoms and the object's). It never reads joint targets, joint positions or any
controller state. `OperatorView.capture()`
takes a snapshot every control step; every look (`pose`, `point`, `pads`) returns the snapshot
of `delay_steps` steps ago (the visual feedback delay) plus a fixed per-episode bias per thing
looked at and a little fresh noise per look (`OperatorConfig` perception settings). Widths are
judged once per thing and episode with a relative error (`width`); fingertip gaps with a fixed
per-episode misjudgement per finger and object (depth is hard to judge on a screen) plus a
little noise per look.
"""

from __future__ import annotations

from collections import deque

import mujoco
import numpy as np

from vihateleop_envs.demos.operators.config import OperatorConfig


GAP_FINGERS = ("th", "if", "mf")
GAP_RANGE_M = 0.05
"""Gaps are measured up to this distance (farther reads as this)."""


class OperatorView:
    """The operator's eyes on an env (module docstring).

    Args:
        env: the (unwrapped) ViHaTeleop env.
        objects: bodies to watch (their poses are snapshotted every step).
        rng: the episode's random source (biases and look noise).
        config: perception settings and the visual delay.
    """

    def __init__(self, env, objects: tuple[str, ...], rng: np.random.Generator, config: OperatorConfig):
        self.env = env
        self.objects = tuple(objects)
        self.rng = rng
        self.config = config
        self.delay_steps = int(round(config.visual_delay_s / env.control_dt_s))
        self._snapshots: deque[dict] = deque(maxlen=self.delay_steps + 1)
        self._bias: dict[str, np.ndarray] = {}
        self._width: dict[str, float] = {}
        self._gap_bias: dict[tuple[str, str], np.ndarray] = {}
        model = env.model
        colliding = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
        geoms_of = lambda body: [g for g in range(model.ngeom) if model.geom_bodyid[g] == body and colliding[g]]  # noqa: E731
        self._finger_geoms = {
            robot.side: [geoms_of(model.body(f"{robot.side}/{f}_ds").id) for f in GAP_FINGERS] for robot in env.robots
        }
        self._object_geoms = {name: geoms_of(env.body_id(name)) for name in self.objects}
        self._fromto = np.zeros(6)

    def reset(self) -> None:
        self._snapshots.clear()
        self._bias.clear()
        self._width.clear()
        self._gap_bias.clear()
        self.capture()

    def capture(self) -> None:
        """Take this step's snapshot (call once per control step, before looking)."""
        env = self.env
        snap = {name: env.object_pose(name) for name in self.objects}
        for k, robot in enumerate(env.robots):
            snap[f"pads:{robot.side}"] = env.data.site_xpos[robot.pad_site_ids].copy()
            snap[f"flange:{robot.side}"] = (env.data.site_xpos[robot.flange_site_id].copy(),
                                            env.data.site_xmat[robot.flange_site_id].reshape(3, 3).copy())  # fmt: skip
            for name in self.objects:
                snap[f"gap:{robot.side}:{name}"] = self._gaps(robot.side, name)
        self._snapshots.append(snap)

    def _gaps(self, side: str, name: str) -> np.ndarray:
        m, d = self.env.model, self.env.data
        gaps = np.full(len(GAP_FINGERS), GAP_RANGE_M)
        for k, finger_geoms in enumerate(self._finger_geoms[side]):
            for g1 in finger_geoms:
                for g2 in self._object_geoms[name]:
                    gaps[k] = min(gaps[k], mujoco.mj_geomDistance(m, d, g1, g2, GAP_RANGE_M, self._fromto))
        return gaps

    def _delayed(self) -> dict:
        return self._snapshots[0]

    def _bias_of(self, key: str) -> np.ndarray:
        if key not in self._bias:
            self._bias[key] = self.config.object_bias_m * self.rng.standard_normal(3)
        return self._bias[key]

    def _look(self, key: str, true_m: np.ndarray) -> np.ndarray:
        return np.asarray(true_m, float) + self._bias_of(key) + self.config.look_noise_m * self.rng.standard_normal(3)

    # ------------------------------------------------------------------ looks
    def pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Seen position (world, m) and rotation of a watched object."""
        pos, R = self._delayed()[name]
        return self._look(name, pos), R.copy()

    def point(self, key: str, true_m) -> np.ndarray:
        """A seen fixed point of the scene (a hole, a basket centre), biased per `key`."""
        return self._look(key, true_m)

    def pads(self, side: str) -> np.ndarray:
        """Seen robot pad positions (3, 3): thumb, index, middle (world)."""
        pads = self._delayed()[f"pads:{side}"]
        return pads + self.config.look_noise_m * self.rng.standard_normal(pads.shape)

    def pinch_point(self, side: str, fingers: tuple[str, ...]) -> np.ndarray:
        """Seen midpoint between the robot's thumb pad and its pinching finger pads."""
        pads = self.pads(side)
        used = [1 + ("if", "mf").index(f) for f in fingers]
        return (pads[0] + pads[used].mean(axis=0)) / 2

    def flange(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """The robot hand's mount pose (position, rotation), world (seen exactly: only used for
        the engagement reference, where the robot stands still at home)."""
        pos, R = self._snapshots[-1][f"flange:{side}"]
        return pos.copy(), R.copy()

    def gaps(self, side: str, name: str) -> np.ndarray:
        """Seen gaps (3,) between the thumb, index and middle fingertips and object `name` (m;
        negative once pressed in; at most `GAP_RANGE_M`)."""
        key = (side, name)
        if key not in self._gap_bias:
            self._gap_bias[key] = self.config.gap_bias_m * self.rng.standard_normal(len(GAP_FINGERS))
        true = self._delayed()[f"gap:{side}:{name}"]
        return true + self._gap_bias[key] + self.config.gap_look_noise_m * self.rng.standard_normal(len(GAP_FINGERS))

    def width(self, key: str, true_width_m: float) -> float:
        """Seen width of a thing (judged once per episode)."""
        if key not in self._width:
            sigma = max(self.config.size_error_fraction * true_width_m, self.config.size_error_floor_m)
            self._width[key] = max(true_width_m + sigma * self.rng.standard_normal(), 0.0)
        return self._width[key]
