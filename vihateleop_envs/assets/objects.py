"""Procedural task objects, built from MuJoCo primitives at realistic sizes and masses.

Each function adds one object to a scene spec (on the world body) and returns its body. Free
objects get a free joint named like the body; fixtures (hole block, basket, bowl, stand,
container) are static. All object geoms are in the scene geom group (0), so the point cloud sees
them; contact settings follow the grasp probe: condim 4 and friction 1.0, condim 6 with rolling
friction for round things that would otherwise roll away (egg, fruit).

Sizes are half-extents in metres, masses in kg.
"""

from __future__ import annotations

import mujoco
import numpy as np

from vihateleop_envs.scene import GROUP_SCENE

FRICTION = (1.0, 0.005, 0.0001)
SMOOTH_FRICTION = (0.3, 0.005, 0.0001)
ROLLING_FRICTION = (1.0, 0.005, 0.003)
"""Sliding, torsional, rolling: an egg or a fruit on the table stops instead of rolling away."""


def _geom(body: mujoco.MjsBody, name: str, **kwargs) -> mujoco.MjsGeom:
    kwargs.setdefault("condim", 4)
    kwargs.setdefault("friction", FRICTION)
    return body.add_geom(name=name, group=GROUP_SCENE, **kwargs)


def _free_body(spec: mujoco.MjSpec, name: str, pos) -> mujoco.MjsBody:
    body = spec.worldbody.add_body(name=name, pos=pos)
    body.add_freejoint(name=name)
    return body


def add_box_object(spec: mujoco.MjSpec, name: str, half_m, mass_kg: float, rgba, pos=(0, 0, 0)) -> mujoco.MjsBody:
    """A free box (the cubes)."""
    body = _free_body(spec, name, pos)
    _geom(body, name, type=mujoco.mjtGeom.mjGEOM_BOX, size=half_m, mass=mass_kg, rgba=rgba)
    return body


def add_cylinder_object(
    spec: mujoco.MjSpec, name: str, radius_m: float, half_height_m: float, mass_kg: float, rgba, pos=(0, 0, 0)
) -> mujoco.MjsBody:
    """A free upright cylinder (the peg tube, the liquid container)."""
    body = _free_body(spec, name, pos)
    _geom(body, name, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[radius_m, half_height_m, 0], mass=mass_kg, rgba=rgba)
    return body


def add_round_object(spec: mujoco.MjSpec, name: str, radii_m, mass_kg: float, rgba, pos=(0, 0, 0)) -> mujoco.MjsBody:
    """A free sphere (radii of length 1: fruit) or ellipsoid (three radii: the egg), condim 6."""
    body = _free_body(spec, name, pos)
    kind = mujoco.mjtGeom.mjGEOM_SPHERE if len(radii_m) == 1 else mujoco.mjtGeom.mjGEOM_ELLIPSOID
    size = [radii_m[0], 0, 0] if len(radii_m) == 1 else list(radii_m)
    _geom(body, name, type=kind, size=size, mass=mass_kg, rgba=rgba, condim=6, friction=ROLLING_FRICTION)
    return body


def add_hole_block(
    spec: mujoco.MjSpec,
    name: str,
    pos,
    hole_offsets_m: list[tuple[float, float]],
    hole_half_width_m: float,
    depth_m: float,
    wall_m: float = 0.012,
    floor_m: float = 0.01,
    rgba=(0.55, 0.55, 0.6, 1.0),
) -> mujoco.MjsBody:
    """A static block with square holes: per hole, a floor plate and four walls of height `depth_m`.

    The hole floor is at z = pos.z + floor_m; the block top at z = pos.z + floor_m + depth_m. The
    block is smooth (friction `SMOOTH_FRICTION`, given priority so that the tube's grip friction
    does not override it): with friction 1 on the walls a tube pressed sideways jams.
    """
    body = spec.worldbody.add_body(name=name, pos=pos)
    h, w = hole_half_width_m, wall_m
    smooth = dict(friction=SMOOTH_FRICTION, priority=1)
    for k, (x, y) in enumerate(hole_offsets_m):
        _geom(body, f"{name}_floor{k}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[h + w, h + w, floor_m / 2],
              pos=[x, y, floor_m / 2], rgba=rgba, **smooth)  # fmt: skip
        z = floor_m + depth_m / 2
        walls = [([x + h + w / 2, y, z], [w / 2, h + w, depth_m / 2]), ([x - h - w / 2, y, z], [w / 2, h + w, depth_m / 2]),
                 ([x, y + h + w / 2, z], [h, w / 2, depth_m / 2]), ([x, y - h - w / 2, z], [h, w / 2, depth_m / 2])]  # fmt: skip
        for j, (p, s) in enumerate(walls):
            _geom(body, f"{name}_wall{k}_{j}", type=mujoco.mjtGeom.mjGEOM_BOX, size=s, pos=p, rgba=rgba, **smooth)
    return body


def add_open_box(
    spec: mujoco.MjSpec, name: str, pos, inner_half_m: tuple[float, float], height_m: float, wall_m: float = 0.005,
    rgba=(0.6, 0.42, 0.25, 1.0),
) -> mujoco.MjsBody:  # fmt: skip
    """A static open-top box (the basket): floor plate and four walls; inside from z = pos.z + wall_m."""
    body = spec.worldbody.add_body(name=name, pos=pos)
    hx, hy = inner_half_m
    w = wall_m
    _geom(body, f"{name}_floor", type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx + w, hy + w, w / 2], pos=[0, 0, w / 2], rgba=rgba)
    z = w + height_m / 2
    for j, (p, s) in enumerate([
        ([hx + w / 2, 0, z], [w / 2, hy + w, height_m / 2]), ([-hx - w / 2, 0, z], [w / 2, hy + w, height_m / 2]),
        ([0, hy + w / 2, z], [hx, w / 2, height_m / 2]), ([0, -hy - w / 2, z], [hx, w / 2, height_m / 2]),
    ]):  # fmt: skip
        _geom(body, f"{name}_wall{j}", type=mujoco.mjtGeom.mjGEOM_BOX, size=s, pos=p, rgba=rgba)
    return body


def add_ring_container(
    spec: mujoco.MjSpec, name: str, pos, inner_radius_m: float, height_m: float, wall_m: float = 0.006,
    segments: int = 16, flare_rad: float = 0.0, rgba=(0.85, 0.85, 0.9, 1.0),
) -> mujoco.MjsBody:  # fmt: skip
    """A static round container (the bowl, the chip tube): a floor disc and `segments` wall boxes.

    `flare_rad` tilts the walls outwards (a bowl); 0 gives a straight tube. The floor top is at
    z = pos.z + wall_m.
    """
    body = spec.worldbody.add_body(name=name, pos=pos)
    _geom(body, f"{name}_floor", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[inner_radius_m + wall_m, wall_m / 2, 0],
          pos=[0, 0, wall_m / 2], rgba=rgba)  # fmt: skip
    half_len = (inner_radius_m + wall_m) * np.tan(np.pi / segments) + 0.001
    for k in range(segments):
        angle = 2 * np.pi * k / segments
        r = inner_radius_m + wall_m / 2 + np.sin(flare_rad) * height_m / 2
        yaw = np.array([np.cos(angle / 2), 0, 0, np.sin(angle / 2)])
        tilt = np.array([np.cos(-flare_rad / 2), 0, np.sin(-flare_rad / 2), 0])  # about the local y axis
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, yaw, tilt)
        _geom(body, f"{name}_wall{k}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[wall_m / 2, half_len, height_m / 2],
              pos=[r * np.cos(angle), r * np.sin(angle), wall_m + np.cos(flare_rad) * height_m / 2], quat=quat, rgba=rgba)  # fmt: skip
    return body


SLOT_STAND_BASE_M = 0.006
"""Thickness of a slot stand's base plate."""
SLOT_STAND_WALL_M = 0.008
"""Thickness of a slot stand's walls."""


def add_slot_stand(
    spec: mujoco.MjSpec, name: str, pos, slot_half_width_m: float, slot_half_length_m: float, height_m: float,
    wall_m: float = SLOT_STAND_WALL_M, rgba=(0.3, 0.3, 0.35, 1.0),
) -> mujoco.MjsBody:  # fmt: skip
    """A static stand holding a thin object upright in a slot along x (the chip stand).

    Base plate (top at z = pos.z + `SLOT_STAND_BASE_M`) and two walls `{name}_wall0` (+y) and
    `{name}_wall1` (-y) either side of the slot.
    """
    body = spec.worldbody.add_body(name=name, pos=pos)
    base = SLOT_STAND_BASE_M
    _geom(body, f"{name}_base", type=mujoco.mjtGeom.mjGEOM_BOX, size=[slot_half_length_m + 0.01, slot_half_width_m + wall_m + 0.01, base / 2],
          pos=[0, 0, base / 2], rgba=rgba)  # fmt: skip
    for j, sign in enumerate((1, -1)):
        _geom(body, f"{name}_wall{j}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[slot_half_length_m * 0.4, wall_m / 2, height_m / 2],
              pos=[0, sign * (slot_half_width_m + wall_m / 2), base + height_m / 2], rgba=rgba)  # fmt: skip
    return body
