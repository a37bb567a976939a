"""The ray-cast point cloud: geometry, crop, farthest-point sampling, foveation, resolution."""

import mujoco
import numpy as np
import pytest
from scene_helpers import add_box, compile_with, cube_scene

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.grasping import execute_pinch_grasp, plan_pinch_grasp
from vihateleop_envs.scene import build_scene_spec
from vihateleop_envs.sensors import PointCloudCamera, PointCloudConfig, farthest_point_sample

BOX_HALF = np.array([0.04, 0.03, 0.05])
BOX_POS = np.array([0.55, -0.08, 0.05])
BOX_YAW = np.radians(30)


@pytest.fixture(scope="module")
def box_scene():
    spec = build_scene_spec()
    add_box(spec, "box", BOX_HALF, BOX_POS, free=False, yaw_rad=BOX_YAW)
    return compile_with(spec)


@pytest.fixture(scope="module")
def grasp_scene():
    model, data, robot = cube_scene()
    execute_pinch_grasp(model, data, robot, plan_pinch_grasp(model, robot, [0.5, 0.0, 0.03], 0.05), hold_s=0.2)
    return model, data, robot


def _box_local(points):
    c, s = np.cos(BOX_YAW), np.sin(BOX_YAW)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return (points - BOX_POS) @ R


def test_points_of_a_known_box_lie_on_its_faces(box_scene):
    model, data, _ = box_scene
    points = PointCloudCamera(model).cropped_points(data)
    local = _box_local(points)
    near_box = np.all(np.abs(local) < BOX_HALF + 0.02, axis=1)
    assert near_box.sum() > 300
    # Distance of each point to the box surface: on a face, one coordinate sits at its half size.
    outside = np.abs(local[near_box]) - BOX_HALF
    assert np.all(outside.max(axis=1) > -1e-4) and np.all(outside <= 1e-4)
    on_top = np.abs(local[near_box][:, 2] - BOX_HALF[2]) < 1e-4
    on_front = np.abs(local[near_box][:, 0] - BOX_HALF[0]) < 1e-4  # the face towards the camera (+x)
    assert on_top.sum() > 100 and on_front.sum() > 100


def test_each_point_carries_the_colour_of_the_surface_it_lies_on(grasp_scene):
    """The grasped cube is blue (scene_helpers), the hand dark grey, the arm light grey."""
    model, data, _ = grasp_scene
    camera = PointCloudCamera(model)
    cloud, rgb = camera.read_coloured(data)
    np.testing.assert_array_equal(cloud, camera.read(data))
    assert rgb.shape == cloud.shape and rgb.dtype == np.float32
    cube = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "cube")
    local = (cloud - data.geom_xpos[cube]) @ data.geom_xmat[cube].reshape(3, 3)
    on_cube = np.all(np.abs(local) < model.geom_size[cube] + 1e-4, axis=1)
    assert 20 < on_cube.sum() < len(cloud)
    np.testing.assert_allclose(rgb[on_cube], np.broadcast_to(model.geom_rgba[cube, :3], rgb[on_cube].shape), atol=1e-6)
    others = {tuple(np.round(c, 3)) for c in rgb[~on_cube]}
    assert others and tuple(np.round(model.geom_rgba[cube, :3], 3)) not in others


def test_crop_removes_table_and_floor(box_scene):
    model, data, _ = box_scene
    config = PointCloudConfig()
    points = PointCloudCamera(model, config).cropped_points(data)
    assert np.all(points >= np.array(config.crop_min_m)) and np.all(points <= np.array(config.crop_max_m))
    assert points[:, 2].min() > 0.003  # nothing on the table top (z = 0)
    uncropped = PointCloudCamera(model, PointCloudConfig(crop_min_m=(0.2, -0.4, -1.0), foveate=False)).cropped_points(data)
    assert (np.abs(uncropped[:, 2]) < 1e-6).sum() > 1000, "without the crop the table would be in the cloud"


@pytest.mark.parametrize("n", [64, 512, 1024])
def test_fps_returns_exactly_n_distinct_points_from_the_cloud(grasp_scene, n):
    model, data, _ = grasp_scene
    camera = PointCloudCamera(model, PointCloudConfig(num_points=n))
    dense = camera.cropped_points(data)
    assert len(dense) > n
    cloud = camera.read(data)
    assert cloud.shape == (n, 3) and cloud.dtype == np.float32
    assert len(np.unique(cloud, axis=0)) == n
    # Every sampled point is one of the cast points.
    d = np.linalg.norm(cloud[:, None, :] - dense[None, :, :].astype(np.float32), axis=2).min(axis=1)
    assert d.max() < 1e-6


def test_fps_spreads_points_and_repeats_when_short():
    rng = np.random.default_rng(0)
    clustered = np.concatenate([rng.normal(0, 0.001, (2000, 3)), [[1.0, 0, 0], [0, 1.0, 0]]])
    picked = farthest_point_sample(clustered, 8)
    assert any(np.allclose(p, [1.0, 0, 0]) for p in picked) and any(np.allclose(p, [0, 1.0, 0]) for p in picked)
    short = farthest_point_sample(clustered[:3], 7)
    assert short.shape == (7, 3) and len(np.unique(short, axis=0)) == 3
    np.testing.assert_array_equal(farthest_point_sample(clustered, 50), farthest_point_sample(clustered, 50))


def test_short_clouds_come_in_farthest_point_order():
    """Fewer hits than points: every prefix is still spread out (policies take the first k)."""
    line = np.stack([np.linspace(0.0, 1.0, 40), np.zeros(40), np.zeros(40)], axis=1)  # scan order along x
    cloud = farthest_point_sample(line, 64)
    assert cloud.shape == (64, 3)
    np.testing.assert_array_equal(cloud[40:], cloud[:24])  # the FPS order repeats
    assert len(np.unique(cloud[:40], axis=0)) == 40
    # The first four points of an FPS order over a segment span it: both ends and near the middle.
    xs = np.sort(cloud[:4, 0])
    assert xs[0] == 0.0 and xs[-1] == 1.0 and np.ptp(cloud[:4, 0]) == 1.0
    assert np.abs(np.diff(xs)).min() > 0.2, xs
    np.testing.assert_array_equal(farthest_point_sample(line[:1], 3), np.repeat(line[:1], 3, axis=0).astype(np.float32))


def test_foveated_cast_equals_casting_every_pixel(grasp_scene):
    model, data, _ = grasp_scene
    same_strides = PointCloudConfig(robot_pixel_stride=2)
    fov = PointCloudCamera(model, same_strides)
    full = PointCloudCamera(model, PointCloudConfig(robot_pixel_stride=2, foveate=False))
    a, b = fov.cropped_points(data), full.cropped_points(data)
    assert fov.last_num_rays < 0.2 * full.last_num_rays
    np.testing.assert_allclose(np.unique(a, axis=0), np.unique(b, axis=0), atol=1e-9)
    # With the coarser robot lattice the cloud is a subset of the full cast.
    coarse = PointCloudCamera(model).cropped_points(data)
    d = np.linalg.norm(coarse[:, None, :] - b[None], axis=2).min(axis=1)
    assert d.max() < 1e-9 and len(coarse) < len(b)


@pytest.mark.parametrize("xy", [(0.35, 0.2), (0.8, -0.25), (0.55, 0.0)])
def test_smallest_object_carries_at_least_30_points(xy):
    """A 24 mm tube (the peg) standing 5 cm out of the table, anywhere in the workspace."""
    spec = build_scene_spec()
    body = spec.worldbody.add_body(name="tube", pos=[*xy, 0.025])
    body.add_geom(name="tube", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.012, 0.025, 0], rgba=[0.9, 0.5, 0.1, 1])
    model, data, _ = compile_with(spec)
    points = PointCloudCamera(model).cropped_points(data)
    radial = np.linalg.norm(points[:, :2] - np.array(xy), axis=1)
    on_tube = (radial < 0.0125) & (points[:, 2] < 0.0505)
    assert on_tube.sum() >= 30, on_tube.sum()


def test_readings_are_deterministic(grasp_scene):
    model, data, _ = grasp_scene
    camera = PointCloudCamera(model)
    np.testing.assert_array_equal(camera.read(data), camera.read(data))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(num_points=0), "num_points"),
        (dict(num_points=12.5), "num_points"),
        (dict(pixel_stride=0), "pixel_stride"),
        (dict(pixel_stride=2, robot_pixel_stride=3), "multiple"),
        (dict(crop_min_m=(1, 0, 0), crop_max_m=(0, 1, 1)), "crop_min_m"),
        (dict(fov_deg=(190, 50)), "fov_deg"),
    ],
)
def test_invalid_point_cloud_config_is_a_clear_error(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        PointCloudConfig(**kwargs)


def test_unknown_camera_lists_the_cameras(box_scene):
    with pytest.raises(ConfigError, match="front"):
        PointCloudCamera(box_scene[0], PointCloudConfig(camera="wrist"))
