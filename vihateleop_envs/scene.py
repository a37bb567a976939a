"""The robot scene, built with MjSpec: FR3 arm(s) + LEAP Hand(s) with 9DTact-like pads, a table.

Frames
------
Single arm: the world frame is the FR3 base frame (x forward over the table, z up, the table top
at z = 0). Bimanual: the world frame lies midway between the two bases; the right arm stands at
y = -`bimanual_base_offset_m`, the left at y = +`bimanual_base_offset_m`, both facing +x.

Naming
------
Every robot element is prefixed by its side: `right/fr3_joint1`, `right/if_mcp`,
`right/if_mcp_act`, `left/th_ds`, ... Each of the thumb, index and middle distal links carries a
tactile pad: a box geom `<side>/<finger>_pad` and a site of the same name at the centre of its
outer face, whose z axis is the pad's outward normal (see `PadSpec`).

Physics
-------
Contact settings are those that held grasped objects when we probed pinch grasps in MuJoCo:
elliptic cones, impratio 100, Newton solver, dt 2 ms; hand contacts condim 4, friction 1.0, solref
(0.02, 1) and solimp (0.9, 0.95, 0.001, 0.5, 2) instead of the Menagerie's 1e-4 s time constant,
which MuJoCo silently clamps at 2 dt. Arm and hand bodies are gravity-compensated; the hand's
position servos keep the Menagerie gains (kp 3, kv 0.01) with their torque capped at
`hand_torque_limit_nm`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np

from vihateleop_envs.assets.menagerie import model_path
from vihateleop_envs.errors import ConfigError
from vihateleop_envs.rotations import mat_to_quat

Side = Literal["right", "left"]
Finger = Literal["th", "if", "mf"]

ARM_JOINTS: tuple[str, ...] = tuple(f"fr3_joint{i}" for i in range(1, 8))
HAND_JOINTS: tuple[str, ...] = (
    "if_mcp", "if_rot", "if_pip", "if_dip",
    "mf_mcp", "mf_rot", "mf_pip", "mf_dip",
    "rf_mcp", "rf_rot", "rf_pip", "rf_dip",
    "th_cmc", "th_axl", "th_mcp", "th_ipl",
)  # fmt: skip
PAD_FINGERS: tuple[Finger, ...] = ("th", "if", "mf")
"""Fingers carrying a tactile pad, in the order of the `tactile` observation."""

_ARM_HOME_RIGHT_RAD = (0.0, 0.0, 0.0, -1.57079, 0.0, 1.57079, -0.7853)
"""The Menagerie `home` keyframe of the FR3: flange pointing down over the table."""
_ARM_MIRROR_SIGNS = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
"""Reflecting an FR3 posture through the xz plane flips the joints about vertical-ish axes."""


def arm_home_rad(side: Side) -> np.ndarray:
    """Home posture of an arm (rad): the right one is the Menagerie `home`; the left its mirror."""
    home = np.array(_ARM_HOME_RIGHT_RAD)
    return home if side == "right" else home * _ARM_MIRROR_SIGNS

# Geom groups. The Menagerie already uses 1 (LEAP visual), 2 (FR3 visual), 3 (FR3 collision).
GROUP_SCENE = 0
"""Table and task objects (collision and visual)."""
GROUP_HAND_COLLISION = 4
"""LEAP collision geoms and tactile pads."""
GROUP_RAY_PROXY = 5
"""Simplified robot geometry for the depth camera, colliding with nothing: capsules that MuJoCo
fits to the FR3 collision meshes, and per LEAP body one box around its collision geoms. Rays
against the FR3 meshes cost about 3 us each (every triangle is tested), and each ray pays for
every geom it is tested against, so the 60 small LEAP boxes are merged into 17."""
COLLISION_GROUPS = (GROUP_SCENE, 3, GROUP_HAND_COLLISION)
VISUAL_GROUPS = (GROUP_SCENE, 1, 2)

# Hand mount on the FR3 `attachment_site` (palm pose in the site frame). The left pose is the
# right one mirrored through the site's xz plane (fingers along +x), fitted to the left model's
# palm collision boxes and fingertips by least squares (1.9 mm worst residual: the two Menagerie
# models are not exact mirror images).
_PALM_MOUNT = {
    "right": ((0.05, -0.04, 0.017), (0.0, 1.0, 0.0, 0.0)),
    "left": ((0.1258, -0.0512, 0.0431), (0.0, 1.0, 0.0, 0.0)),
}


@dataclass(frozen=True)
class PadSpec:
    """Geometry of a 9DTact-like pad on a distal link (`<finger>_ds` body frame, metres).

    The pad faces -x of the distal body. Its frame (site `<side>/<finger>_pad`) has
    z_pad = -x_ds (outward normal), x_pad = y_ds (along the finger, `length_m`) and
    y_pad = -z_ds (across it, `width_m`), origin at the centre of the outer face.
    """

    centre_ds_m: tuple[float, float, float]
    length_m: float = 0.024
    width_m: float = 0.022
    thickness_m: float = 0.0025
    """Gel thickness of a 9DTact (2.5 mm)."""
    protrusion_m: float = 0.001
    """How far the outer face stands proud of the fingertip mesh, so that contacts on the sensing
    face land on the pad geom rather than on the mesh behind it."""


PADS: dict[Finger, PadSpec] = {
    "th": PadSpec(centre_ds_m=(-0.0113, -0.047, -0.0145)),
    "if": PadSpec(centre_ds_m=(-0.0113, -0.035, 0.0145)),
    "mf": PadSpec(centre_ds_m=(-0.0113, -0.035, 0.0145)),
}

R_DS_PAD = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
"""Rotation from the pad frame to the distal-link frame (columns: pad x, y, z in ds axes)."""


def look_at_quat(eye: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """MuJoCo camera quaternion (wxyz) for a camera at `eye` looking at `target`.

    MuJoCo cameras look along their -z axis with +y up in the image.
    """
    forward = np.asarray(target, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    return mat_to_quat(np.column_stack([right, true_up, -forward]))


@dataclass(frozen=True)
class SceneConfig:
    """Everything that shapes the compiled robot scene.

    Attributes:
        bimanual: two arms (right and left hands) instead of one right arm.
        timestep_s: physics step (500 Hz by default).
        control_dt_s: control period; must be a whole number of physics steps (20 Hz).
        table_size_m: table top extent (x, y) and height; the top is at z = 0.
        table_centre_x_m: x of the table centre in the world frame.
        bimanual_base_offset_m: half the distance between the two arm bases (y).
        hand_kp: LEAP position-servo stiffness (N m / rad).
        hand_kv: LEAP position-servo damping (N m s / rad).
        hand_torque_limit_nm: cap on each LEAP servo's torque; bounds the squeeze.
        contact_friction: sliding friction of hand and object contacts.
        camera_pos_m: the front RGB-D camera (RealSense D455) position, world frame.
        camera_target_m: the point the front camera looks at.
        menagerie_root: explicit Menagerie folder; None uses $MENAGERIE_ROOT or the package cache.
    """

    bimanual: bool = False
    timestep_s: float = 0.002
    control_dt_s: float = 0.05
    table_size_m: tuple[float, float, float] = (1.3, 1.6, 0.75)
    table_centre_x_m: float = 0.45
    bimanual_base_offset_m: float = 0.35
    hand_kp: float = 3.0
    hand_kv: float = 0.01
    hand_torque_limit_nm: float = 0.3
    contact_friction: float = 1.0
    camera_pos_m: tuple[float, float, float] = (1.25, 0.0, 0.55)
    camera_target_m: tuple[float, float, float] = (0.5, 0.0, 0.05)
    menagerie_root: str | Path | None = None

    def __post_init__(self) -> None:
        if not self.timestep_s > 0:
            raise ConfigError(f"timestep_s must be > 0, got {self.timestep_s}")
        ratio = self.control_dt_s / self.timestep_s
        if self.control_dt_s <= 0 or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(
                f"control_dt_s ({self.control_dt_s}) must be a positive whole multiple of "
                f"timestep_s ({self.timestep_s})"
            )
        if self.hand_torque_limit_nm <= 0 or self.hand_kp <= 0:
            raise ConfigError("hand_kp and hand_torque_limit_nm must be > 0")
        if self.contact_friction <= 0:
            raise ConfigError(f"contact_friction must be > 0, got {self.contact_friction}")

    @property
    def n_substeps(self) -> int:
        """Physics steps per control step."""
        return round(self.control_dt_s / self.timestep_s)

    @property
    def sides(self) -> tuple[Side, ...]:
        return ("right", "left") if self.bimanual else ("right",)

    def base_pos_m(self, side: Side) -> np.ndarray:
        """Arm base position in the world frame."""
        if not self.bimanual:
            return np.zeros(3)
        sign = -1.0 if side == "right" else 1.0
        return np.array([0.0, sign * self.bimanual_base_offset_m, 0.0])


# Grasp-holding contact parameters (module docstring, "Physics").
HAND_SOLREF = (0.02, 1.0)
HAND_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
HAND_CONDIM = 4


def _set_options(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    spec.option.timestep = config.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 100.0
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.noslip_iterations = 0


def _rename_materials(spec: mujoco.MjSpec, prefix: str) -> None:
    """Prefix material names so two Menagerie models can share one spec (both define 'black')."""
    for material in spec.materials:
        old = material.name
        material.name = prefix + old
        for geom in spec.geoms:
            if geom.material == old:
                geom.material = material.name


def _drop_missing_left_palm_mesh(hand: mujoco.MjSpec) -> None:
    # The Menagerie copy lacks palm_left.obj; only the visual geom uses it (collision is boxes).
    for geom in list(hand.geoms):
        if geom.meshname == "palm":
            hand.delete(geom)
    for mesh in list(hand.meshes):
        if mesh.name == "palm":
            hand.delete(mesh)


def _load_hand(side: Side, config: SceneConfig) -> mujoco.MjSpec:
    hand = mujoco.MjSpec.from_file(str(model_path(f"leap_{side}", config.menagerie_root)))
    if side == "left":
        hand_dir = model_path("leap_left", config.menagerie_root).parent
        if not (hand_dir / "assets" / "palm_left.obj").is_file():
            _drop_missing_left_palm_mesh(hand)
    _set_options(hand, config)
    _rename_materials(hand, "leap_")
    for geom in hand.geoms:
        if geom.contype == 0 and geom.conaffinity == 0:
            continue  # visual
        geom.group = GROUP_HAND_COLLISION
        geom.condim = HAND_CONDIM
        geom.friction = [config.contact_friction, 0.005, 0.0001]
        geom.solref = HAND_SOLREF
        geom.solimp = HAND_SOLIMP
    for actuator in hand.actuators:
        actuator.gainprm[0] = config.hand_kp
        actuator.biasprm[1] = -config.hand_kp
        actuator.biasprm[2] = -config.hand_kv
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-config.hand_torque_limit_nm, config.hand_torque_limit_nm]
    for sensor in list(hand.sensors):
        hand.delete(sensor)  # joint positions are read from qpos directly
    for finger, pad in PADS.items():
        _add_pad(hand.body(f"{finger}_ds"), f"{finger}_pad", pad, config)
    for body in hand.bodies:
        body.gravcomp = 1.0
    _add_hand_ray_proxies(hand)
    return hand


def _add_hand_ray_proxies(hand: mujoco.MjSpec) -> None:
    """Per body, a box (group `GROUP_RAY_PROXY`) bounding its collision geoms in the body frame."""
    model = hand.compile()
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    for body_id in range(1, model.nbody):
        corners = []
        for g in range(model.ngeom):
            if model.geom_bodyid[g] != body_id or model.geom_group[g] != GROUP_HAND_COLLISION:
                continue
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, model.geom_quat[g])
            local = model.geom_aabb[g, :3] + signs * model.geom_aabb[g, 3:]
            corners.append(model.geom_pos[g] + local @ R.reshape(3, 3).T)
        if not corners:
            continue
        corners = np.concatenate(corners)
        low, high = corners.min(axis=0), corners.max(axis=0)
        hand.body(model.body(body_id).name).add_geom(
            name=f"{model.body(body_id).name}_ray_proxy", type=mujoco.mjtGeom.mjGEOM_BOX,
            size=(high - low) / 2, pos=(high + low) / 2, contype=0, conaffinity=0, group=GROUP_RAY_PROXY,
            density=0.0, rgba=[0.3, 0.3, 0.3, 1.0],
        )  # fmt: skip


def _add_pad(body: mujoco.MjsBody, name: str, pad: PadSpec, config: SceneConfig) -> None:
    normal_ds = R_DS_PAD[:, 2]
    face_ds = np.asarray(pad.centre_ds_m) + pad.protrusion_m * normal_ds
    quat = mat_to_quat(R_DS_PAD)
    body.add_site(name=name, pos=face_ds, quat=quat, size=[0.002, 0, 0], rgba=[1, 0.3, 0.1, 1], group=5)
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[pad.length_m / 2, pad.width_m / 2, pad.thickness_m / 2],
        pos=face_ds - normal_ds * pad.thickness_m / 2,
        quat=quat,
        group=GROUP_HAND_COLLISION,
        rgba=[0.35, 0.6, 0.95, 1.0],
        condim=HAND_CONDIM,
        friction=[config.contact_friction, 0.005, 0.0001],
        solref=HAND_SOLREF,
        solimp=HAND_SOLIMP,
        density=0.0,
    )


def _load_arm(config: SceneConfig) -> mujoco.MjSpec:
    arm = mujoco.MjSpec.from_file(str(model_path("fr3", config.menagerie_root)))
    _set_options(arm, config)
    for key in list(arm.keys):
        arm.delete(key)  # home is arm_home_rad(); a keyframe would go stale once objects are added
    for body in arm.bodies:
        body.gravcomp = 1.0
    for geom in list(arm.geoms):
        if geom.group == 3 and geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            geom.parent.add_geom(
                name=f"{geom.name}_ray_proxy", type=mujoco.mjtGeom.mjGEOM_CAPSULE, meshname=geom.meshname,
                contype=0, conaffinity=0, group=GROUP_RAY_PROXY, density=0.0, rgba=[0.8, 0.8, 0.8, 1.0],
            )  # fmt: skip
    return arm


def _add_arm_hand(spec: mujoco.MjSpec, side: Side, config: SceneConfig) -> None:
    mount = spec.worldbody.add_frame(pos=config.base_pos_m(side))
    mount.attach_body(_load_arm(config).body("base"), f"{side}/", "")
    hand = _load_hand(side, config)
    palm = hand.body("palm")
    palm.pos, palm.quat = _PALM_MOUNT[side]
    spec.site(f"{side}/attachment_site").attach_body(palm, f"{side}/", "")
    # The palm sits on the flange: never let them collide.
    for link in ("fr3_link6", "fr3_link7"):
        spec.add_exclude(bodyname1=f"{side}/{link}", bodyname2=f"{side}/palm")


def _add_table_and_lights(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    sx, sy, height = config.table_size_m
    spec.add_texture(
        name="floor_tex", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        width=256, height=256, rgb1=[0.25, 0.27, 0.3], rgb2=[0.2, 0.22, 0.25],
    )  # fmt: skip
    floor_mat = spec.add_material(name="floor_mat", texrepeat=[6, 6])
    floor_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_tex"
    spec.add_material(name="table_mat", rgba=[0.72, 0.6, 0.45, 1.0])
    world = spec.worldbody
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.05], pos=[0, 0, -height],
        material="floor_mat", group=GROUP_SCENE,
    )  # fmt: skip
    world.add_geom(
        name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[sx / 2, sy / 2, height / 2],
        pos=[config.table_centre_x_m, 0, -height / 2], material="table_mat", group=GROUP_SCENE,
        friction=[config.contact_friction, 0.005, 0.0001],
    )  # fmt: skip
    world.add_light(name="key", pos=[0.6, -0.6, 2.0], dir=[-0.1, 0.3, -1.0], diffuse=[0.7, 0.7, 0.7], castshadow=False)
    world.add_light(name="fill", pos=[1.5, 0.8, 1.5], dir=[-0.6, -0.4, -0.7], diffuse=[0.35, 0.35, 0.35], castshadow=False)


def _add_cameras(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    eye = np.asarray(config.camera_pos_m)
    spec.worldbody.add_camera(
        name="front", pos=eye, quat=look_at_quat(eye, np.asarray(config.camera_target_m)), fovy=58.0
    )
    overview_eye = np.array([1.25, -0.6, 0.9])
    spec.worldbody.add_camera(
        name="overview", pos=overview_eye, quat=look_at_quat(overview_eye, np.array([0.4, 0.0, 0.18])), fovy=55.0
    )


def build_scene_spec(config: SceneConfig | None = None) -> mujoco.MjSpec:
    """The scene as an editable MjSpec: arm(s), hand(s), pads, table, lights and cameras.

    Tasks add their objects to the returned spec (on `spec.worldbody`) before compiling it.
    """
    config = config or SceneConfig()
    spec = mujoco.MjSpec()
    spec.modelname = "vihateleop_bimanual" if config.bimanual else "vihateleop"
    _set_options(spec, config)
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    _add_table_and_lights(spec, config)
    _add_cameras(spec, config)
    for side in config.sides:
        _add_arm_hand(spec, side, config)
    return spec
