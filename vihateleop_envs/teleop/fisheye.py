"""Undistortion of the wrist-mounted fisheye hand camera (OpenCV's fisheye model).

The camera (OV5647 behind a 160-degree lens in the paper) is calibrated once with
`cv2.fisheye.calibrate`, giving the intrinsic matrix K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
(pixels) and the equidistant-model coefficients D = (k1, k2, k3, k4): a ray at angle theta from
the optical axis lands at radius r_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
in normalised coordinates. Undistortion inverts this to the pinhole image of a new camera matrix
P (by default K itself, or `balanced_camera_matrix` to choose how much of the wide field to keep),
so that MediaPipe sees a rectilinear hand. The tracker process runs this before MediaPipe (see
`inputs.py`); nothing here depends on MediaPipe.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from vihateleop_envs.errors import ConfigError


@dataclass(frozen=True)
class FisheyeIntrinsics:
    """Calibrated fisheye intrinsics.

    Attributes:
        fx, fy, cx, cy: focal lengths and principal point (pixels).
        distortion: (k1, k2, k3, k4) of OpenCV's fisheye model.
        width, height: the calibrated image size (pixels).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, float, float, float]
    width: int
    height: int

    def __post_init__(self) -> None:
        if not (self.fx > 0 and self.fy > 0):
            raise ConfigError(f"fisheye focal lengths must be > 0, got fx={self.fx!r}, fy={self.fy!r}")
        if len(self.distortion) != 4 or not np.all(np.isfinite(self.distortion)):
            raise ConfigError(f"fisheye distortion must be 4 finite numbers (k1..k4), got {self.distortion!r}")
        if not (isinstance(self.width, int) and isinstance(self.height, int) and self.width > 0 and self.height > 0):
            raise ConfigError(f"fisheye image size must be positive integers, got {self.width!r} x {self.height!r}")

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def D(self) -> np.ndarray:
        return np.asarray(self.distortion, dtype=float).reshape(4, 1)

    @classmethod
    def from_json(cls, path: str | Path) -> "FisheyeIntrinsics":
        """Load {"fx", "fy", "cx", "cy", "distortion": [k1..k4], "width", "height"}."""
        data = json.loads(Path(path).read_text())
        try:
            return cls(
                float(data["fx"]), float(data["fy"]), float(data["cx"]), float(data["cy"]),
                tuple(float(k) for k in data["distortion"]), int(data["width"]), int(data["height"]),
            )  # fmt: skip
        except (KeyError, TypeError, ValueError) as err:
            raise ConfigError(f"{path}: not a fisheye intrinsics file ({err})") from err


class FisheyeUndistorter:
    """Undistorts points and images of one calibrated fisheye camera.

    Args:
        intrinsics: the calibration.
        new_camera_matrix: P of the undistorted image (default: K).
        iterations: fixed-point iterations of the inverse distortion (OpenCV's criteria).
    """

    def __init__(self, intrinsics: FisheyeIntrinsics, new_camera_matrix: np.ndarray | None = None, iterations: int = 50):
        self.intrinsics = intrinsics
        self.P = intrinsics.K if new_camera_matrix is None else np.asarray(new_camera_matrix, dtype=float)
        if self.P.shape != (3, 3):
            raise ConfigError(f"new_camera_matrix must be 3 x 3, got {self.P.shape}")
        self._criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, int(iterations), 1e-10)
        self._maps: tuple[np.ndarray, np.ndarray] | None = None

    @staticmethod
    def balanced_camera_matrix(intrinsics: FisheyeIntrinsics, balance: float = 0.0) -> np.ndarray:
        """OpenCV's new camera matrix: balance 0 keeps only valid pixels, 1 the whole field."""
        size = (intrinsics.width, intrinsics.height)
        return cv2.fisheye.estimateNewCameraMatrixForUndistortRectify(
            intrinsics.K, intrinsics.D, size, np.eye(3), balance=float(balance)
        )

    def undistort_points(self, pixels: np.ndarray) -> np.ndarray:
        """Distorted pixel coordinates (N, 2) -> pixel coordinates in the undistorted image (N, 2).

        Valid for pixels inside the lens's field of view (rays less than 90 degrees off-axis have
        a pinhole image; with a 160-degree lens the image corners often lie outside the field).
        """
        pts = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
        out = cv2.fisheye.undistortPoints(
            pts, self.intrinsics.K, self.intrinsics.D, R=np.eye(3), P=self.P, criteria=self._criteria
        )
        return out.reshape(-1, 2)

    def distort_points(self, pixels: np.ndarray) -> np.ndarray:
        """Undistorted-image pixel coordinates (N, 2) -> distorted pixels (N, 2) (the forward model)."""
        pts = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        rays = np.column_stack([pts, np.ones(len(pts))]) @ np.linalg.inv(self.P).T
        normalised = (rays[:, :2] / rays[:, 2:]).reshape(-1, 1, 2)
        out = cv2.fisheye.distortPoints(normalised, self.intrinsics.K, self.intrinsics.D)
        return out.reshape(-1, 2)

    def undistort_image(self, image: np.ndarray) -> np.ndarray:
        """The rectilinear image (same size), bilinear; the remap tables are built once."""
        h, w = image.shape[:2]
        if (w, h) != (self.intrinsics.width, self.intrinsics.height):
            raise ConfigError(
                f"image is {w} x {h}, the calibration is {self.intrinsics.width} x {self.intrinsics.height}"
            )
        if self._maps is None:
            self._maps = cv2.fisheye.initUndistortRectifyMap(
                self.intrinsics.K, self.intrinsics.D, np.eye(3), self.P, (w, h), cv2.CV_16SC2
            )
        return cv2.remap(image, self._maps[0], self._maps[1], interpolation=cv2.INTER_LINEAR)
