"""The tactile proxy on the real pads: zero out of contact, monotonic and mass-independent in
force, peak at the contact, taxels registered with the point cloud."""

import mujoco
import numpy as np
import pytest
from scene_helpers import add_box, compile_with

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.kinematics import solve_arm_ik
from vihateleop_envs.scene import SceneConfig, build_scene_spec
from vihateleop_envs.sensors import GelLaw, PointCloudCamera, TactileConfig, TactileSensor

INDEX = 1  # pad order: thumb, index, middle
BALL_RADIUS_M = 0.004  # the 9DTact calibration ball
# A stiff hand, so that a pushed fingertip stays put and the applied force is what the pad feels.
STIFF_HAND = SceneConfig(hand_kp=50.0, hand_torque_limit_nm=5.0)


def _home_pad_frame(config=STIFF_HAND):
    """World pose of the index pad at the home posture."""
    _, data, robot = compile_with(build_scene_spec(config))
    site = robot.pad_site_ids[INDEX]
    return data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()


def indenter_scene(mass_kg: float, offset_pad_m=(0.0, 0.0)):
    """The index pad (facing down at home) above a 4 mm ball on a vertical slide, pushed up by a motor.

    The ball is gravity-compensated, so the motor force alone presses it into the pad.
    """
    pad_pos, R_pad = _home_pad_frame()
    spec = build_scene_spec(STIFF_HAND)
    start = pad_pos + R_pad @ np.array([*offset_pad_m, BALL_RADIUS_M + 0.002])
    body = spec.worldbody.add_body(name="indenter", pos=start, gravcomp=1.0)
    body.add_joint(name="indenter_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], damping=2.0)
    body.add_geom(
        name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[BALL_RADIUS_M, 0, 0], mass=mass_kg, condim=4,
        friction=[1.0, 0.005, 0.0001],
    )  # fmt: skip
    spec.add_actuator(name="push", target="indenter_slide", trntype=mujoco.mjtTrn.mjTRN_JOINT, ctrlrange=[-20, 20])
    model, data, robot = compile_with(spec)
    return model, data, robot


def press(model, data, robot, force_n: float, settle_s: float = 0.6):
    data.ctrl[model.actuator("push").id] = force_n
    robot.apply_targets(data, robot.home())
    mujoco.mj_step(model, data, nstep=round(settle_s / model.opt.timestep))


def mujoco_pad_force(model, data, robot, pad: int) -> float:
    """Sum of MuJoCo's normal contact forces between the pad's finger link and anything else."""
    body = robot.pad_body_ids[pad]
    total, f6 = 0.0, np.zeros(6)
    for i, c in enumerate(data.contact[: data.ncon]):
        if body in (model.geom_bodyid[c.geom[0]], model.geom_bodyid[c.geom[1]]):
            mujoco.mj_contactForce(model, data, i, f6)
            total += f6[0]
    return total


def test_zero_out_of_contact():
    model, data, robot = indenter_scene(0.06)
    sensor = TactileSensor(model, [robot])
    press(model, data, robot, 0.0, settle_s=0.3)  # the ball hovers 2 mm below the pad
    reading = sensor.read(data)
    assert reading.deformation_mm.shape == (3, 16, 16)
    assert np.all(reading.deformation_mm == 0.0) and np.all(reading.force_n == 0.0)
    assert np.all(reading.points[:, 3] == 0.0)


def test_deformation_grows_monotonically_with_force_and_agrees_with_contact_force():
    model, data, robot = indenter_scene(0.06)
    sensor = TactileSensor(model, [robot])
    forces = [0.25, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0]
    peaks, felt, mujoco_forces = [], [], []
    for force in forces:
        press(model, data, robot, force)
        reading = sensor.read(data)
        peaks.append(reading.peak_mm[INDEX])
        felt.append(reading.force_n[INDEX])
        mujoco_forces.append(mujoco_pad_force(model, data, robot, INDEX))
    assert np.all(np.diff(peaks) > 0), peaks
    assert 0.2 < peaks[0] < 0.6 and 1.8 < peaks[-1] < 2.2  # 0-2 mm over the working range
    np.testing.assert_allclose(felt, forces, rtol=0.05)
    np.testing.assert_allclose(felt, mujoco_forces, rtol=0.02)
    assert np.corrcoef(peaks, mujoco_forces)[0, 1] > 0.97


@pytest.mark.parametrize("force_n", [1.0, 3.0])
def test_same_force_through_light_and_heavy_bodies_gives_the_same_deformation(force_n):
    peaks, penetrations = [], []
    for mass in (0.06, 0.5):
        model, data, robot = indenter_scene(mass)
        press(model, data, robot, force_n)
        peaks.append(TactileSensor(model, [robot]).read(data).peak_mm[INDEX])
        penetrations.append(max(-c.dist for c in data.contact[: data.ncon]))
    assert abs(peaks[0] - peaks[1]) <= 0.1 * max(peaks), peaks
    # The case the gel law exists for: MuJoCo's own penetration depends on the toucher's mass.
    assert abs(penetrations[0] - penetrations[1]) > 0.15 * max(penetrations), penetrations


@pytest.mark.parametrize("offset_pad_m", [(0.0, 0.0), (0.007, -0.005), (-0.008, 0.006)])
def test_deformation_peak_lies_within_one_taxel_of_the_contact(offset_pad_m):
    model, data, robot = indenter_scene(0.06, offset_pad_m)
    sensor = TactileSensor(model, [robot])
    press(model, data, robot, 2.0)
    reading = sensor.read(data)
    site = robot.pad_site_ids[INDEX]
    R = data.site_xmat[site].reshape(3, 3)
    contacts = [c.pos for c in data.contact[: data.ncon] if model.geom(c.geom[0]).name == "ball" or model.geom(c.geom[1]).name == "ball"]
    assert contacts, "the ball does not touch the pad"
    contact_pad = R.T @ (np.mean(contacts, axis=0) - data.site_xpos[site])
    pitch = sensor.taxel_pitch_m
    expected = np.floor((contact_pad[:2] + sensor.half_size_m) / pitch).astype(int)
    peak = np.unravel_index(np.argmax(reading.deformation_mm[INDEX]), reading.deformation_mm[INDEX].shape)
    assert np.all(np.abs(np.array(peak) - expected) <= 1), (peak, expected)
    # The map is a spherical cap around the contact, not a uniform patch.
    assert (reading.deformation_mm[INDEX] > 0).sum() < 0.5 * reading.deformation_mm[INDEX].size


def test_pad_taxels_register_with_the_point_cloud_of_a_pressed_box():
    """The index pad presses down on a static box; its contact taxels sit on the box top as seen by the camera."""
    pad_pos, R_pad = _home_pad_frame(SceneConfig())
    target = np.array([0.55, 0.05, 0.12])
    spec = build_scene_spec()
    half = np.array([0.05, 0.05, 0.06])
    add_box(spec, "block", half, target - [0, 0, half[2]], free=False)
    model, data, robot = compile_with(spec)
    site = robot.pad_site_ids[INDEX]
    ik = solve_arm_ik(model, robot, robot.home(), site, target - [0, 0, 0.004], R_pad)
    assert ik.success
    q = np.concatenate([ik.q_arm, np.zeros(16)])
    robot.set_joint_positions(model, data, np.concatenate([solve_arm_ik(model, robot, robot.home(), site, target + [0, 0, 0.01], R_pad).q_arm, np.zeros(16)]))
    for alpha in np.linspace(0, 1, 20):
        robot.apply_targets(data, q * alpha + robot.joint_positions(data) * (1 - alpha))
        mujoco.mj_step(model, data, nstep=25)
    mujoco.mj_step(model, data, nstep=250)
    reading = TactileSensor(model, [robot]).read(data)
    taxels = reading.points[INDEX * 256 : (INDEX + 1) * 256]
    touching = taxels[taxels[:, 3] > 0]
    assert len(touching) > 20, "the pad does not press the box"
    cloud = PointCloudCamera(model).cropped_points(data)
    centre_xy = target[:2]
    on_top = cloud[(np.abs(cloud[:, :2] - centre_xy) < half[:2] - 0.005).all(axis=1) & (cloud[:, 2] < target[2] + 0.005)]
    assert len(on_top) > 50
    top_z = np.median(on_top[:, 2])
    assert np.abs(touching[:, 2] - top_z).max() < 0.002
    assert (np.abs(touching[:, :2] - centre_xy) <= half[:2]).all()


def test_gel_law_is_zero_at_rest_monotonic_and_bounded_by_the_gel():
    gel = GelLaw()
    forces = np.linspace(0, 30, 301)
    depth = gel.depth_mm(forces)
    assert depth[0] == 0.0
    assert np.all(np.diff(depth) > 0)
    assert depth[-1] < gel.gel_thickness_mm
    assert gel.depth_mm(gel.full_scale_force_n) == pytest.approx(gel.full_scale_depth_mm)
    assert gel.depth_mm(-1.0) == 0.0


@pytest.mark.parametrize(
    "kwargs, match",
    [(dict(rows=0), "rows"), (dict(cols=1), "cols"), (dict(rows=15.5), "rows"), (dict(rows="16"), "rows"), (dict(reach_mm=0), "reach_mm")],
)
def test_invalid_tactile_config_is_a_clear_error(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        TactileConfig(**kwargs)


def test_gel_law_rejects_a_full_scale_beyond_the_gel():
    with pytest.raises(ConfigError, match="full_scale_depth_mm"):
        GelLaw(full_scale_depth_mm=3.0)


def test_resolution_sets_the_map_shape():
    model, data, robot = indenter_scene(0.06)
    sensor = TactileSensor(model, [robot], TactileConfig(rows=32, cols=8))
    press(model, data, robot, 2.0)
    reading = sensor.read(data)
    assert reading.deformation_mm.shape == (3, 32, 8)
    assert reading.points.shape == (3 * 32 * 8, 4)
    assert reading.peak_mm[INDEX] > 0
