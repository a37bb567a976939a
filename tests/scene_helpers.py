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


def drive(env, q_from, q_to, duration_s: float, stop_when_done: bool = True):
    """Step an env while the joint targets move linearly from `q_from` to `q_to`; returns the last info."""
    steps = max(1, round(duration_s / env.control_dt_s))
    info = None
    for k in range(1, steps + 1):
        alpha = k / steps
        _, _, terminated, truncated, info = env.step((1 - alpha) * np.asarray(q_from) + alpha * np.asarray(q_to))
        if stop_when_done and (terminated or truncated):
            break
    return info


def env_pinch_grasp(env, obj: str, width_m: float, squeeze_m: float, *, arm: int = 0, axis=(0.0, 1.0, 0.0), centre_dz_m: float = 0.0):
    """Pinch-grasp and lift `obj` through `env.step` (privileged object pose); returns the last info."""
    from vihateleop_envs.grasping import plan_pinch_grasp

    pos = env.object_pose(obj)[0]
    robot = env.robots[arm]
    plan = plan_pinch_grasp(env.model, robot, pos + [0, 0, centre_dz_m], width_m, squeeze_m=squeeze_m, axis_world=np.array(axis))

    def full(q_arm):
        q = env.home_targets()
        offset = sum(r.n_joints for r in env.robots[:arm])
        q[offset : offset + robot.n_joints] = q_arm
        return q

    waypoints = [full(robot.home()), full(plan.pregrasp), full(plan.open_at_object), full(plan.closed), full(plan.closed), full(plan.lifted), full(plan.lifted)]
    durations = [1.5, 1.5, 1.0, 0.5, 1.5, 0.5]
    info = None
    for q_from, q_to, duration in zip(waypoints, waypoints[1:], durations):
        info = drive(env, q_from, q_to, duration)
        if info["failure"] is not None:
            break
    return info
