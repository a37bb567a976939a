"""Fisheye undistortion of the hand camera against OpenCV's own forward model."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.fisheye import FisheyeIntrinsics, FisheyeUndistorter

# An estimate of a 640 x 480 OV5647 behind a ~160 degree lens (equidistant-like), not a calibration.
INTRINSICS = FisheyeIntrinsics(fx=215.0, fy=214.0, cx=322.5, cy=238.7, distortion=(-0.035, 0.012, -0.006, 0.001), width=640, height=480)


HALF_FOV_RAD = np.radians(80.0)


def _field_pixels(n: int = 30) -> np.ndarray:
    """Distorted pixels of rays filling the lens's 160-degree field, those inside the image.

    (Image corners lie beyond 80 degrees off-axis with this lens: no ray lands there.)
    """
    theta, phi = np.meshgrid(np.linspace(0.0, HALF_FOV_RAD, n), np.linspace(0.0, 2 * np.pi, 2 * n, endpoint=False))
    normalised = np.stack([np.tan(theta) * np.cos(phi), np.tan(theta) * np.sin(phi)], axis=-1).reshape(-1, 1, 2)
    pixels = cv2.fisheye.distortPoints(normalised, INTRINSICS.K, INTRINSICS.D).reshape(-1, 2)
    inside = (pixels[:, 0] >= 0) & (pixels[:, 0] < 640) & (pixels[:, 1] >= 0) & (pixels[:, 1] < 480)
    return pixels[inside]


@pytest.mark.parametrize("balance", [None, 0.0, 1.0])
def test_undistortion_round_trips_through_cv2_distort_points(balance):
    P = None if balance is None else FisheyeUndistorter.balanced_camera_matrix(INTRINSICS, balance)
    undistorter = FisheyeUndistorter(INTRINSICS, P)
    pixels = _field_pixels()  # out to 80 degrees off-axis
    undistorted = undistorter.undistort_points(pixels)
    rays = np.column_stack([undistorted, np.ones(len(undistorted))]) @ np.linalg.inv(undistorter.P).T
    normalised = (rays[:, :2] / rays[:, 2:]).reshape(-1, 1, 2)
    back = cv2.fisheye.distortPoints(normalised, INTRINSICS.K, INTRINSICS.D).reshape(-1, 2)
    error_px = np.linalg.norm(back - pixels, axis=1)
    print(f"\nfisheye round trip (balance {balance}): max {error_px.max():.2e} px over {len(pixels)} points to 80 deg")
    assert len(pixels) > 1000
    assert error_px.max() < 0.5
    np.testing.assert_allclose(undistorter.distort_points(undistorted), pixels, atol=0.5)


def test_undistorted_image_puts_a_dot_where_the_points_go():
    undistorter = FisheyeUndistorter(INTRINSICS)
    image = np.zeros((480, 640), np.uint8)
    dot = np.array([[470.0, 345.0]])  # off-centre, where distortion is strong
    cv2.circle(image, tuple(int(v) for v in dot[0]), 3, 255, -1)
    out = undistorter.undistort_image(image)
    ys, xs = np.nonzero(out > 128)
    centroid = np.array([xs.mean(), ys.mean()])
    expected = undistorter.undistort_points(dot)[0]
    assert np.linalg.norm(expected - dot[0]) > 10.0  # the distortion is real here
    assert np.linalg.norm(centroid - expected) < 2.0
    with pytest.raises(ConfigError):
        undistorter.undistort_image(np.zeros((10, 10), np.uint8))


def test_intrinsics_file(tmp_path):
    path = tmp_path / "camera.json"
    path.write_text('{"fx": 215, "fy": 214, "cx": 322.5, "cy": 238.7, "distortion": [-0.035, 0.012, -0.006, 0.001], "width": 640, "height": 480}')
    assert FisheyeIntrinsics.from_json(path) == INTRINSICS
    path.write_text('{"fx": 215}')
    with pytest.raises(ConfigError):
        FisheyeIntrinsics.from_json(path)
    with pytest.raises(ConfigError):
        FisheyeIntrinsics(0.0, 1.0, 0.0, 0.0, (0, 0, 0, 0), 640, 480)
