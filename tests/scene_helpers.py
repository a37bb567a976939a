"""Small scene builders shared by the tests: objects added to the real robot scene."""

from __future__ import annotations

import mujoco
import numpy as np

from vihateleop_envs.robot import ArmHand
from vihateleop_envs.scene import SceneConfig, build_scene_spec


def add_box(spec: mujoco.MjSpec, name: str, half_m, pos_m, *, free: bool, mass_kg: float = 0.1, yaw_rad: float = 0.0):
    quat = np.array([np.cos(yaw_rad / 2), 0.0, 0.0, np.sin(yaw_rad / 2)])
    body = spec.worldbody.add_body(name=name, pos=pos_m, quat=quat)
    if free:
        body.add_freejoint()
    body.add_geom(
        name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=half_m, mass=mass_kg, condim=4,
        friction=[1.0, 0.005, 0.0001], rgba=[0.2, 0.4, 0.9, 1.0],
    )  # fmt: skip
    return body


def compile_with(spec: mujoco.MjSpec):
    model = spec.compile()
    data = mujoco.MjData(model)
    robot = ArmHand.from_model(model, "right")
    robot.set_joint_positions(model, data, robot.home())
    mujoco.mj_forward(model, data)
    return model, data, robot


def cube_scene(config: SceneConfig | None = None, half_m: float = 0.025):
    spec = build_scene_spec(config)
    add_box(spec, "cube", [half_m] * 3, [0.5, 0.0, half_m], free=True)
    return compile_with(spec)
