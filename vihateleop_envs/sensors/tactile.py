"""9DTact-like tactile proxy: per-pad deformation maps (mm), peak per pad, taxel points.

Sensors
-------
Each pad is read like the real 9DTact, by a camera behind the gel: a pinhole `focal_mm` behind
the pad face casts one ray through the centre of each of the H x W taxels (rows along the pad
length, pad x; columns across it, pad y). A ray's hit gives the gap g_ij (mm) between the
undeformed gel surface and whatever lies in front of it, measured along the pad normal; the
pad's own finger is excluded, so the sensor never sees itself.

MuJoCo's penetration depth is not a gel law (it depends on the mass of what touches), so the
magnitude comes from force instead. The pad's normal force F (N) is the sum over contacts on the
distal link whose contact point lies on the sensing face (within `sensing_margin_mm` of the pad
rectangle and `face_band_mm` of its plane) of the force component pushing into the pad. The gel
law (`GelLaw`) maps F to the peak deformation delta_peak, and the gap map shapes it as a rigid
indenter pressed delta_peak into the gel:

    delta_ij = clip(delta_peak - (g_ij - min_kl g_kl), 0, delta_peak),   taxels with g_ij < reach.

The map is therefore zero without contact force, its maximum is delta_peak (monotonic in F), and
it peaks where the object is closest to the pad, i.e. at the contact. When force is felt but no
ray sees the toucher (a contact on the very rim of the pad), delta_peak is placed as a cone of
radius two taxels at the force-weighted contact centroid.

Frames and units
----------------
Maps in mm, forces in N. `points` are taxel centres on the undeformed pad face in the world frame
(the robot base frame of a single-arm scene; the midway frame of a bimanual one), with the
taxel's deformation (mm) as a fourth column. Rate: whenever `read` is called (20 Hz in the envs).
Rays are cast only for pads that feel force, so a pad out of contact costs nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import mujoco
import numpy as np

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.robot import ArmHand
from vihateleop_envs.scene import COLLISION_GROUPS
from vihateleop_envs.sensors.gel import GelLaw


@dataclass(frozen=True)
class TactileConfig:
    """Tactile proxy settings.

    Attributes:
        rows: taxels along the pad length (H).
        cols: taxels across the pad (W).
        focal_mm: distance of the ray origin behind the pad face (inside the fingertip).
        reach_mm: gaps beyond this count as no contact for the shape.
        sensing_margin_mm: contacts this far outside the pad rectangle still press the gel.
        face_band_mm: contacts this far from the pad plane (either side) count as on the face.
        gel: force -> peak deformation law.
    """

    rows: int = 16
    cols: int = 16
    focal_mm: float = 18.0
    reach_mm: float = 4.0
    sensing_margin_mm: float = 1.0
    face_band_mm: float = 3.0
    gel: GelLaw = field(default_factory=GelLaw)

    def __post_init__(self) -> None:
        for name in ("rows", "cols"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or not 2 <= value <= 128:
                raise ConfigError(f"tactile {name} must be an integer in [2, 128], got {value!r}")
        for name in ("focal_mm", "reach_mm", "face_band_mm"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"tactile {name} must be > 0, got {getattr(self, name)!r}")
        if self.sensing_margin_mm < 0:
            raise ConfigError(f"tactile sensing_margin_mm must be >= 0, got {self.sensing_margin_mm!r}")


@dataclass(frozen=True)
class TactileReading:
    deformation_mm: np.ndarray
    """(P, H, W) float32 deformation maps."""
    force_n: np.ndarray
    """(P,) normal force on each pad's sensing face."""
    points: np.ndarray
    """(P * H * W, 4) float32: taxel xyz (m, world frame) and deformation (mm)."""

    @property
    def peak_mm(self) -> np.ndarray:
        """(P,) maximum deformation per pad (drives the haptics)."""
        return self.deformation_mm.reshape(len(self.force_n), -1).max(axis=1)


class TactileSensor:
    """All pads of the given arm-hands, in order (per arm: thumb, index, middle)."""

    def __init__(self, model: mujoco.MjModel, robots: Sequence[ArmHand], config: TactileConfig | None = None):
        self.config = config or TactileConfig()
        self._model = model
        self.pad_site_ids = np.concatenate([r.pad_site_ids for r in robots])
        self.pad_geom_ids = np.concatenate([r.pad_geom_ids for r in robots])
        self.pad_body_ids = np.concatenate([r.pad_body_ids for r in robots])
        self.n_pads = len(self.pad_site_ids)
        c = self.config
        half_len = model.geom_size[self.pad_geom_ids, 0]
        half_wid = model.geom_size[self.pad_geom_ids, 1]
        if not (np.allclose(half_len, half_len[0]) and np.allclose(half_wid, half_wid[0])):
            raise ConfigError("all pads must have the same size")
        self.half_size_m = np.array([half_len[0], half_wid[0]])
        # Taxel centres in the pad frame (z = 0 on the face), row-major (rows along pad x).
        u = (np.arange(c.rows) + 0.5) / c.rows * 2 * half_len[0] - half_len[0]
        v = (np.arange(c.cols) + 0.5) / c.cols * 2 * half_wid[0] - half_wid[0]
        uu, vv = np.meshgrid(u, v, indexing="ij")
        self.taxels_pad_m = np.stack([uu.ravel(), vv.ravel(), np.zeros(uu.size)], axis=1)
        self.taxel_pitch_m = np.array([u[1] - u[0], v[1] - v[0]])
        focal = c.focal_mm / 1000
        rays = self.taxels_pad_m + np.array([0.0, 0.0, focal])
        self._rays_pad = rays / np.linalg.norm(rays, axis=1, keepdims=True)
        self._ray_cos = self._rays_pad[:, 2]  # component along the pad normal
        self._cutoff_m = (focal + c.reach_mm / 1000) / self._ray_cos.min()
        self._geomgroup = np.zeros(6, np.uint8)
        self._geomgroup[list(COLLISION_GROUPS)] = 1
        n = c.rows * c.cols
        self._geomid = np.zeros(n, np.int32)
        self._dist = np.zeros(n)
        self._pad_index_of_body = np.full(model.nbody, -1, np.int64)
        self._pad_index_of_body[self.pad_body_ids] = np.arange(self.n_pads)

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.n_pads, self.config.rows, self.config.cols)

    def pad_forces(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Normal force (N) on each pad's sensing face and its force-weighted centroid (pad frame, m).

        With elliptic friction cones (the scene's setting) a contact's first `condim` constraint
        rows hold its force in the contact frame: normal, then the two tangents; this is what
        `mj_contactForce` returns, read here for all contacts at once.
        """
        force = np.zeros(self.n_pads)
        centroid = np.zeros((self.n_pads, 3))
        ncon = data.ncon
        if ncon == 0:
            return force, centroid
        contact = data.contact
        bodies = self._model.geom_bodyid[contact.geom[:ncon]]  # (ncon, 2)
        pad_index = self._pad_index_of_body[bodies]  # (ncon, 2), -1 where not a pad body
        con, side = np.nonzero(pad_index >= 0)
        if len(con) == 0:
            return force, centroid
        pads = pad_index[con, side]
        sites = self.pad_site_ids[pads]
        R = data.site_xmat[sites].reshape(-1, 3, 3)
        p_pad = np.einsum("kji,kj->ki", R, contact.pos[con] - data.site_xpos[sites])
        margin = np.append(self.half_size_m + self.config.sensing_margin_mm / 1000, self.config.face_band_mm / 1000)
        on_face = np.all(np.abs(p_pad) <= margin, axis=1) & (contact.efc_address[con] >= 0)
        if not on_face.any():
            return force, centroid
        con, side, pads, R, p_pad = con[on_face], side[on_face], pads[on_face], R[on_face], p_pad[on_face]
        adr = contact.efc_address[con]
        dim = contact.dim[con]
        f_contact = np.zeros((len(con), 3))
        f_contact[:, 0] = data.efc_force[adr]
        tangential = dim >= 3
        f_contact[tangential, 1] = data.efc_force[adr[tangential] + 1]
        f_contact[tangential, 2] = data.efc_force[adr[tangential] + 2]
        frame = contact.frame[con].reshape(-1, 3, 3)  # rows: normal (geom1 -> geom2), tangents
        f_on_geom2 = np.einsum("kij,ki->kj", frame, f_contact)
        f_on_pad = np.where((side == 1)[:, None], f_on_geom2, -f_on_geom2)
        pressing = np.maximum(0.0, -np.einsum("ki,ki->k", f_on_pad, R[:, :, 2]))
        np.add.at(force, pads, pressing)
        np.add.at(centroid, pads, pressing[:, None] * p_pad)
        felt = force > 0
        centroid[felt] /= force[felt, None]
        return force, centroid

    def read(self, data: mujoco.MjData) -> TactileReading:
        """Deformation maps, pad forces and taxel points for the current state (after mj_forward/step)."""
        c = self.config
        P, n = self.n_pads, c.rows * c.cols
        force, centroid = self.pad_forces(data)
        peak = c.gel.depth_mm(force)
        deformation = np.zeros((P, n))
        focal = c.focal_mm / 1000
        for k in np.flatnonzero(peak > 0):
            site = self.pad_site_ids[k]
            R = data.site_xmat[site].reshape(3, 3)
            origin = data.site_xpos[site] - focal * R[:, 2]
            rays = self._rays_pad @ R.T
            mujoco.mj_multiRay(
                self._model, data, origin, rays.ravel(), self._geomgroup, 1, int(self.pad_body_ids[k]),
                self._geomid, self._dist, None, n, self._cutoff_m,
            )  # fmt: skip
            hit = self._geomid >= 0
            gap_mm = np.full(n, np.inf)
            gap_mm[hit] = (self._dist[hit] * self._ray_cos[hit] - focal) * 1000
            near = gap_mm < c.reach_mm
            if near.any():
                deformation[k] = np.clip(peak[k] - (gap_mm - gap_mm[near].min()), 0.0, peak[k])
                deformation[k, ~near] = 0.0
            else:
                radius = 2 * self.taxel_pitch_m.max()
                r = np.linalg.norm(self.taxels_pad_m[:, :2] - centroid[k, :2], axis=1)
                deformation[k] = peak[k] * np.clip(1 - r / radius, 0.0, 1.0)
        R_all = data.site_xmat[self.pad_site_ids].reshape(P, 3, 3)
        taxels_world = data.site_xpos[self.pad_site_ids][:, None, :] + np.einsum("pij,nj->pni", R_all, self.taxels_pad_m)
        points = np.concatenate([taxels_world.reshape(P * n, 3), deformation.reshape(P * n, 1)], axis=1)
        return TactileReading(
            deformation_mm=deformation.reshape(P, c.rows, c.cols).astype(np.float32),
            force_n=force,
            points=points.astype(np.float32),
        )
