"""Scene point cloud from the front RGB-D camera (a RealSense D455), by ray casting.

Sensors
-------
The camera is a pinhole with the D455 depth stream's field of view (87 x 58 degrees) and
resolution (848 x 480); every `pixel_stride`-th pixel casts one ray with `mujoco.mj_multiRay` against
the collision geometry: task objects and table (geom group 0), LEAP collision geoms and pads (4),
and capsules fitted to the FR3 collision meshes (5; rays against the meshes themselves cost 30x
more). Hits are cropped to the workspace box (world frame, metres; its floor lies
above the table top, so table and floor drop out) and reduced to `num_points` by farthest-point
sampling (fpsample's bucket QuickFPS, started from the first point so that it is deterministic).

Cast where the objects are: only pixels that can see something inside the crop box are cast. A
pixel can only produce a cropped-in hit on a geom whose bounding box meets the crop box, so the
pixels cast are the union of the image rectangles of (geom AABB intersected with the crop box)
over all geoms but the background (`background_geoms`, by default the table and floor, which
lie outside the box). The result is identical to casting every pixel and cropping (tested), at a
fraction of the rays: at stride 2 a pixel spans 3.6 mm at 1 m, so a 24 mm tube standing 5 cm
out of its hole gets well over 30 points before sampling.

Frames and units: points in metres, world frame (the robot base frame of the single-arm scene;
the midway frame of the bimanual one). If fewer than `num_points` points survive the crop, the
cloud holds all of them in farthest-point order, repeated cyclically (no fake points), so its
first k points are an FPS sample of k whatever the count; an empty crop gives the crop box centre.

Colour: an RGB-D camera registers colour to depth, so each point also carries the RGB (0-1) of the
surface its ray hit: the geom's flat colour (its material's where it has one), without lighting or
texture (`read_coloured`; black for the empty-crop fill). The cubes of CubeStack differ only in
colour; an xyz cloud cannot tell which one goes at the bottom.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import fpsample
import mujoco
import numpy as np

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.scene import GROUP_RAY_PROXY, GROUP_SCENE

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class PointCloudConfig:
    """Depth camera and point cloud settings.

    Attributes:
        num_points: N, points after farthest-point sampling.
        camera: name of the model camera (MuJoCo convention: looks along -z, +y up).
        image_size: (rows, cols) of the depth image the pixels come from (D455: 480 x 848).
        fov_deg: (horizontal, vertical) field of view.
        pixel_stride: cast every k-th pixel in both directions where task objects are.
        robot_pixel_stride: the same where only the robot is (a multiple of pixel_stride).
        crop_min_m, crop_max_m: workspace box (world frame) the cloud is cropped to.
        max_range_m: rays stop here (the D455 range is about 6 m; the table is within 2 m).
        background_geoms: geoms known to lie outside the crop box (never worth a ray).
        foveate: cast only where the crop box can hold a hit (False: cast the whole image).
    """

    num_points: int = 512
    camera: str = "front"
    image_size: tuple[int, int] = (480, 848)
    fov_deg: tuple[float, float] = (87.0, 58.0)
    pixel_stride: int = 2
    robot_pixel_stride: int = 4
    crop_min_m: tuple[float, float, float] = (0.2, -0.4, 0.004)
    crop_max_m: tuple[float, float, float] = (0.9, 0.4, 0.5)
    max_range_m: float = 3.0
    background_geoms: tuple[str, ...] = ("table", "floor")
    foveate: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.num_points, (int, np.integer)) or isinstance(self.num_points, bool) or self.num_points < 1:
            raise ConfigError(f"num_points must be a positive integer, got {self.num_points!r}")
        if not isinstance(self.pixel_stride, (int, np.integer)) or self.pixel_stride < 1:
            raise ConfigError(f"pixel_stride must be a positive integer, got {self.pixel_stride!r}")
        if self.robot_pixel_stride % self.pixel_stride or self.robot_pixel_stride < self.pixel_stride:
            raise ConfigError(
                f"robot_pixel_stride ({self.robot_pixel_stride}) must be a multiple of pixel_stride ({self.pixel_stride})"
            )
        rows, cols = self.image_size
        if rows // self.pixel_stride < 2 or cols // self.pixel_stride < 2:
            raise ConfigError(f"image_size {self.image_size} is too small for pixel_stride {self.pixel_stride}")
        if not all(0 < f < 180 for f in self.fov_deg):
            raise ConfigError(f"fov_deg must lie in (0, 180), got {self.fov_deg}")
        if not np.all(np.asarray(self.crop_min_m) < np.asarray(self.crop_max_m)):
            raise ConfigError(f"crop_min_m {self.crop_min_m} must be below crop_max_m {self.crop_max_m} on every axis")


@dataclass(frozen=True)
class _Layer:
    groups: tuple[int, ...]
    stride: int
    """Lattice spacing of this layer's own pixels, in units of the fine grid."""


class PointCloudCamera:
    """Ray-cast depth camera producing the `point_cloud` observation."""

    def __init__(self, model: mujoco.MjModel, config: PointCloudConfig | None = None):
        self.config = c = config or PointCloudConfig()
        self._model = model
        self.camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, c.camera)
        if self.camera_id < 0:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise ConfigError(f"camera {c.camera!r} does not exist; available: {names}")
        self.grid_shape = (c.image_size[0] // c.pixel_stride, c.image_size[1] // c.pixel_stride)
        rows, cols = self.grid_shape
        # Focal lengths in grid pixels; the principal point at the image centre.
        self._fx = (cols / 2) / np.tan(np.radians(c.fov_deg[0]) / 2)
        self._fy = (rows / 2) / np.tan(np.radians(c.fov_deg[1]) / 2)
        jj, ii = np.meshgrid(np.arange(cols) + 0.5, np.arange(rows) + 0.5)
        rays = np.stack([(jj - cols / 2) / self._fx, -(ii - rows / 2) / self._fy, -np.ones_like(jj)], axis=-1)
        self._rays_cam = rays / np.linalg.norm(rays, axis=-1, keepdims=True)  # (rows, cols, 3)
        self._crop_min = np.asarray(c.crop_min_m, float)
        self._crop_max = np.asarray(c.crop_max_m, float)
        background = set()
        for name in c.background_geoms:
            gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
            if gid < 0:
                raise ConfigError(f"background geom {name!r} does not exist in the model")
            background.add(gid)
        robot_stride = c.robot_pixel_stride // c.pixel_stride if c.foveate else 1
        self._layers = [
            _Layer(groups=(GROUP_SCENE,), stride=1),
            _Layer(groups=(GROUP_RAY_PROXY,), stride=robot_stride),
        ]
        visible = model.geom_rgba[:, 3] > 0
        candidates, candidate_layer = [], []
        for k, layer in enumerate(self._layers):
            for g in np.flatnonzero(visible & np.isin(model.geom_group, layer.groups)):
                if g not in background:
                    candidates.append(g)
                    candidate_layer.append(k)
        self._candidates = np.asarray(candidates, dtype=np.int64)
        self._candidate_layer = np.asarray(candidate_layer, dtype=np.int64)
        self._geomgroup = np.zeros(6, np.uint8)
        self._geomgroup[[g for layer in self._layers for g in layer.groups]] = 1
        self._lattice = []
        for layer in self._layers:
            lattice = np.zeros((rows, cols), bool)
            lattice[layer.stride // 2 :: layer.stride, layer.stride // 2 :: layer.stride] = True
            self._lattice.append(lattice)
        self._corner_unit = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
        self._rect_max = np.array([rows, rows, cols, cols])
        all_rows, all_cols = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
        self._all_rows, self._all_cols = all_rows.ravel(), all_cols.ravel()
        matid = model.geom_matid
        self._geom_rgb = np.where((matid >= 0)[:, None], model.mat_rgba[np.maximum(matid, 0), :3], model.geom_rgba[:, :3])
        self._geom_rgb = self._geom_rgb.astype(np.float32)
        self.last_num_rays = 0
        self.last_num_cropped = 0

    def camera_pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Camera position and rotation (columns: camera x, y, z) in the world frame."""
        return data.cam_xpos[self.camera_id].copy(), data.cam_xmat[self.camera_id].reshape(3, 3).copy()

    def _rects(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Grid-pixel rectangles [r0, r1) x [c0, c1), (G', 4) int, covering the candidate geoms'
        world AABBs intersected with the crop box (empty intersections dropped), and the layer of
        each; a box reaching behind the camera covers the whole grid."""
        rows, cols = self.grid_shape
        geoms = self._candidates
        aabb = self._model.geom_aabb[geoms]  # (G, 6): centre, half-size in the geom frame
        R = data.geom_xmat[geoms].reshape(-1, 3, 3)
        centre = data.geom_xpos[geoms] + np.einsum("gij,gj->gi", R, aabb[:, :3])
        half = np.einsum("gij,gj->gi", np.abs(R), aabb[:, 3:])
        low = np.maximum(centre - half, self._crop_min)
        high = np.minimum(centre + half, self._crop_max)
        inside = np.all(low <= high, axis=1)
        low, high, layer = low[inside], high[inside], self._candidate_layer[inside]
        corners = low[:, None, :] + self._corner_unit[None] * (high - low)[:, None, :]  # (G', 8, 3)
        cam_pos, cam_R = self.camera_pose(data)
        p_cam = (corners - cam_pos) @ cam_R
        depth = -p_cam[..., 2]
        behind = np.any(depth <= 1e-3, axis=1)
        depth = np.where(depth <= 1e-3, 1.0, depth)
        col = cols / 2 + self._fx * p_cam[..., 0] / depth
        row = rows / 2 - self._fy * p_cam[..., 1] / depth
        rects = np.empty((len(low), 4))
        rects[:, 0] = row.min(1) - 0.5
        rects[:, 1] = row.max(1) + 1.5
        rects[:, 2] = col.min(1) - 0.5
        rects[:, 3] = col.max(1) + 1.5
        rects[behind] = [0, rows, 0, cols]
        rects = np.minimum(np.maximum(rects, 0), self._rect_max).astype(np.int64)
        return rects, layer

    def sampled_pixels(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Grid (row, col) indices of the pixels whose rays make up the cloud, (K,) each.

        Each layer (task objects and table; robot) contributes the pixels of its own lattice that
        can see one of its geoms inside the crop box.
        """
        if not self.config.foveate:
            return self._all_rows, self._all_cols
        rects, layer = self._rects(data)
        if len(rects) == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        r_lo, r_hi = rects[:, 0].min(), rects[:, 1].max()
        c_lo, c_hi = rects[:, 2].min(), rects[:, 3].max()
        window = np.zeros((r_hi - r_lo, c_hi - c_lo), bool)
        for (a, b, c, d), k in zip(rects.tolist(), layer.tolist()):
            window[a - r_lo : b - r_lo, c - c_lo : d - c_lo] |= self._lattice[k][a:b, c:d]
        rr, cc = np.nonzero(window)
        return rr + r_lo, cc + c_lo

    def cropped_hits(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """All ray hits inside the crop box before sampling: points (M, 3) float64, world frame,
        and the geom each hit, (M,) int."""
        rr, cc = self.sampled_pixels(data)
        n = len(rr)
        self.last_num_rays = n
        if n == 0:
            self.last_num_cropped = 0
            return np.zeros((0, 3)), np.zeros(0, np.int64)
        cam_pos, cam_R = self.camera_pose(data)
        dirs = np.ascontiguousarray(self._rays_cam[rr, cc] @ cam_R.T)
        geomid = np.empty(n, np.int32)
        dist = np.empty(n)
        mujoco.mj_multiRay(
            self._model, data, cam_pos, dirs.ravel(), self._geomgroup, 1, -1,
            geomid, dist, None, n, self.config.max_range_m,
        )  # fmt: skip
        hit = geomid >= 0
        points = cam_pos + dirs[hit] * dist[hit, None]
        keep = np.all((points >= self._crop_min) & (points <= self._crop_max), axis=1)
        self.last_num_cropped = int(keep.sum())
        return points[keep], geomid[hit][keep].astype(np.int64)

    def cropped_points(self, data: mujoco.MjData) -> np.ndarray:
        """All ray hits inside the crop box, (M, 3) float64, world frame, before sampling."""
        return self.cropped_hits(data)[0]

    def read_coloured(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """The `point_cloud` and `point_cloud_rgb` observations: (num_points, 3) float32 each,
        world frame (m) and the colour of the surface each point lies on (0-1)."""
        points, geoms = self.cropped_hits(data)
        n = self.config.num_points
        if len(points) == 0:
            centre = (self._crop_min + self._crop_max) / 2
            return farthest_point_sample(points, n, fallback=centre), np.zeros((n, 3), np.float32)
        order = farthest_point_order(points, n)
        return points[order].astype(np.float32), self._geom_rgb[geoms[order]]

    def read(self, data: mujoco.MjData) -> np.ndarray:
        """The `point_cloud` observation: (num_points, 3) float32, world frame."""
        return self.read_coloured(data)[0]


def farthest_point_order(points: np.ndarray, num_points: int) -> np.ndarray:
    """Indices (num_points,) into a non-empty `points` (M, 3) that make a deterministic
    farthest-point sample in selection order: every prefix is itself a farthest-point sample.
    With M <= num_points all points are put in farthest-point order and the order is repeated
    cyclically (a scan-order repeat would make a prefix a strip of the image)."""
    m = len(points)
    if m == 0:
        raise ValueError("farthest_point_order needs at least one point")
    pts = np.ascontiguousarray(points, dtype=np.float32)
    if m <= num_points:
        order = np.asarray(fpsample.fps_sampling(pts, m, start_idx=0), dtype=np.int64) if m > 1 else np.zeros(1, np.int64)
        return order[np.arange(num_points) % m]
    return np.asarray(fpsample.bucket_fps_kdline_sampling(pts, num_points, 3, start_idx=0), dtype=np.int64)  # KD-tree height 3: fastest below ~5k points


def farthest_point_sample(points: np.ndarray, num_points: int, fallback: np.ndarray | None = None) -> np.ndarray:
    """Deterministic farthest-point sampling to exactly `num_points` points, (num_points, 3) float32,
    in selection order (`farthest_point_order`); an empty input gives `fallback` (zeros if None)
    with a warning.
    """
    if len(points) == 0:
        logger.warning("point cloud is empty after cropping; filling it with the crop box centre")
        fill = np.zeros(3) if fallback is None else np.asarray(fallback, float)
        return np.tile(fill.astype(np.float32), (num_points, 1))
    return np.ascontiguousarray(points, dtype=np.float32)[farthest_point_order(points, num_points)]
