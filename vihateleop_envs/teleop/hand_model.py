"""LEAP Hand forward kinematics and Jacobians on a hand-only MuJoCo model, per side.

The model is the hand subtree of the scene (`build_scene_spec`), pads included, copied into a
spec of its own with the palm at the world origin, so the world frame *is* the palm frame and
forward kinematics never touches an arm or a task object.

Palm frame (the Menagerie `palm` body)
--------------------------------------
Measured on the model at q = 0 (flat hand): the fingers point along +x; the palm (pad side)
faces -z, so +z points out of the back of the hand; the thumb lies on +y for the right hand and
on -y for the left. Relative to the `wrist` site the left hand is the right one reflected
through the xz plane: the fingers are identical parts, so a left finger mirrors the right one
when its abduction (`*_rot`) angle is negated (tested to 0.2 mm).

Retargeting points (sites added to this model only)
---------------------------------------------------
Element names carry the prefix `kin:` (`kin:right/if_pad`), so they never pass for scene names.

- `<side>/th_pad`, `<side>/if_pad`, `<side>/mf_pad`: the scene's pad sites (centre of the outer
  pad face, z axis the outward pad normal).
- `<side>/rf_face`: the ring finger has no pad; this site sits where a pad face would be on
  `rf_ds` (the index pad's spec, `PADS["if"]`), its z axis the outward normal of the fingertip
  face (-x of `rf_ds`), like the other fingers' pads.
- `<side>/wrist`: where a human wrist lies on this hand: `wrist_offset_m` behind the middle
  finger's MCP joint along -x, at the MCP joints' height, on the middle finger's line (the y of
  its pad in the flat hand; each LEAP finger runs 15 mm to -y of its MCP motor in both models).
  An adult wrist lies about 95 mm behind the middle MCP, 0.15 m after the retargeting scale 1.6.
  The default 0.18 m is a calibration: it minimised the wrist-to-tip direction errors on the
  recorded human frames of `shared/data/human_hand` (mean over thumb, index, middle, ring:
  0.10 m 9.5 deg, 0.15 m 4.3 deg, 0.18 m 3.6 deg, 0.22 m 5.0 deg), the LEAP thumb sitting
  further forward on the palm than a human's.

`kinematics(q)` returns, in the palm frame, the positions of (wrist, th, if, mf, rf), the
outward normals n of (th, if, mf, rf), and their Jacobians
    J_p = d p / d q   (3 x 16, from mj_jacSite),
    J_n = d n / d q = -[n]_x J_r   (J_r the site's rotational Jacobian: dn = omega x n),
in joint order `HAND_JOINTS`. Through the Python bindings on this machine, FK costs about 18 us
and FK with the five Jacobians about 60 us; pytorch-kinematics takes 1.2 ms and 5.5 ms at batch 1
(`benchmarks/bench_teleop.py`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.rotations import mat_to_quat
from vihateleop_envs.scene import HAND_JOINTS, PADS, R_DS_PAD, SceneConfig, Side, build_scene_spec

POINTS: tuple[str, ...] = ("wrist", "th", "if", "mf", "rf")
"""Retargeting points, in the order of `HandKinematics.positions_m`."""
TIPS: tuple[str, ...] = ("th", "if", "mf", "rf")
"""Fingertips, in the order of `HandKinematics.normals`."""
_TIP_SITES = {"th": "th_pad", "if": "if_pad", "mf": "mf_pad", "rf": "rf_face"}
DEFAULT_WRIST_OFFSET_M = 0.18
"""The `wrist` site's distance behind the middle-finger MCP (module docstring)."""
_PREFIX = "kin:"
"""Name prefix of every element of the hand-only model (`kin:right/if_pad`, ...)."""


@dataclass(frozen=True)
class HandKinematics:
    """Forward kinematics of one hand posture, palm frame, metres.

    Attributes:
        positions_m: (5, 3) wrist, thumb, index, middle, ring points (`POINTS`).
        normals: (4, 3) outward unit normals of the thumb, index, middle, ring tips (`TIPS`).
        jac_positions: (5, 3, 16) d positions / d q, or None when not asked for.
        jac_normals: (4, 3, 16) d normals / d q, or None.
    """

    positions_m: np.ndarray
    normals: np.ndarray
    jac_positions: np.ndarray | None = None
    jac_normals: np.ndarray | None = None


def build_hand_spec(side: Side, wrist_offset_m: float = DEFAULT_WRIST_OFFSET_M, menagerie_root=None) -> mujoco.MjSpec:
    """A spec holding only one LEAP hand (with pads), the palm at the world origin, plus the
    `wrist` and `rf_face` sites described in the module docstring."""
    scene = build_scene_spec(SceneConfig(bimanual=side == "left", menagerie_root=menagerie_root))
    spec = mujoco.MjSpec()
    spec.modelname = f"leap_{side}_kinematics"
    spec.option.impratio = scene.option.impratio
    spec.option.integrator = scene.option.integrator
    spec.option.cone = scene.option.cone
    spec.worldbody.add_frame().attach_body(scene.body(f"{side}/palm"), _PREFIX, "")
    palm = spec.body(f"{_PREFIX}{side}/palm")
    palm.pos = [0.0, 0.0, 0.0]
    palm.quat = [1.0, 0.0, 0.0, 0.0]
    ring = PADS["if"]
    normal_ds = R_DS_PAD[:, 2]
    spec.body(f"{_PREFIX}{side}/rf_ds").add_site(
        name=f"{_PREFIX}{side}/rf_face", pos=np.asarray(ring.centre_ds_m) + ring.protrusion_m * normal_ds,
        quat=mat_to_quat(R_DS_PAD), size=[0.002, 0, 0], group=5,
    )  # fmt: skip
    # The wrist lies on the middle finger's line: the y of its pad at q = 0 (each LEAP finger
    # runs 15 mm to -y of its MCP motor in both models, so the MCP body's y is not that line).
    flat = spec.compile()
    flat_data = mujoco.MjData(flat)
    mujoco.mj_kinematics(flat, flat_data)
    mf_pad_y = float(flat_data.site_xpos[flat.site(f"{_PREFIX}{side}/mf_pad").id][1])
    mcp = np.asarray(spec.body(f"{_PREFIX}{side}/mf_bs").pos, dtype=float)
    wrist = np.array([mcp[0] - wrist_offset_m, mf_pad_y, mcp[2]])
    palm.add_site(name=f"{_PREFIX}{side}/wrist", pos=wrist, size=[0.003, 0, 0], group=5)
    return spec


class LeapHandModel:
    """Kinematics of one LEAP Hand in its palm frame (see the module docstring).

    Args:
        side: "right" or "left".
        wrist_offset_m: distance of the `wrist` site behind the middle-finger MCP (m).
        menagerie_root: Menagerie folder (None: $MENAGERIE_ROOT or the package cache).
    """

    def __init__(self, side: Side = "right", wrist_offset_m: float = DEFAULT_WRIST_OFFSET_M, menagerie_root=None):
        if side not in ("right", "left"):
            raise ConfigError(f"side must be 'right' or 'left', got {side!r}")
        if not 0.0 <= wrist_offset_m <= 0.4:
            raise ConfigError(f"wrist_offset_m must lie in [0, 0.4] m, got {wrist_offset_m!r}")
        self.side: Side = side
        self.wrist_offset_m = float(wrist_offset_m)
        self.model = build_hand_spec(side, wrist_offset_m, menagerie_root).compile()
        self.data = mujoco.MjData(self.model)
        joint_ids = [self.model.joint(f"{_PREFIX}{side}/{j}").id for j in HAND_JOINTS]
        self._qpos_adr = self.model.jnt_qposadr[joint_ids].copy()
        self._dof_adr = self.model.jnt_dofadr[joint_ids].copy()
        self.q_low = self.model.jnt_range[joint_ids, 0].copy()
        self.q_high = self.model.jnt_range[joint_ids, 1].copy()
        for arr in (self.q_low, self.q_high):
            arr.setflags(write=False)
        names = ["wrist"] + [_TIP_SITES[t] for t in TIPS]
        self._site_ids = np.array([self.model.site(f"{_PREFIX}{side}/{n}").id for n in names])
        self._jacp = np.zeros((3, self.model.nv))
        self._jacr = np.zeros((3, self.model.nv))
        self._identity_dofs = bool(np.array_equal(self._dof_adr, np.arange(len(HAND_JOINTS))))

    @property
    def n_joints(self) -> int:
        return len(HAND_JOINTS)

    def clip(self, q: np.ndarray) -> np.ndarray:
        """Joint positions clipped to the limits."""
        return np.clip(q, self.q_low, self.q_high)

    def kinematics(self, q: np.ndarray, jacobians: bool = True) -> HandKinematics:
        """Points, normals and (optionally) their Jacobians at hand posture `q` (16,), rad."""
        m, d = self.model, self.data
        if self._identity_dofs:
            d.qpos[:] = q
        else:
            d.qpos[self._qpos_adr] = q
        mujoco.mj_kinematics(m, d)
        sites = self._site_ids
        positions = d.site_xpos[sites]
        normals = d.site_xmat[sites[1:], 2::3]  # third column of each row-major 3x3: the z axis
        if not jacobians:
            return HandKinematics(positions, normals)
        mujoco.mj_comPos(m, d)
        n_sites = len(sites)
        if self._identity_dofs:
            # mj_jacSite writes straight into the (contiguous) slices of the result arrays
            jac_p = np.empty((n_sites, 3, self.n_joints))
            jac_r = np.empty((n_sites - 1, 3, self.n_joints))
            mujoco.mj_jacSite(m, d, jac_p[0], None, int(sites[0]))
            for k in range(1, n_sites):
                mujoco.mj_jacSite(m, d, jac_p[k], jac_r[k - 1], int(sites[k]))
        else:
            jac_p = np.empty((n_sites, 3, self.n_joints))
            jac_r = np.empty((n_sites - 1, 3, self.n_joints))
            for k in range(n_sites):
                mujoco.mj_jacSite(m, d, self._jacp, self._jacr, int(sites[k]))
                jac_p[k] = self._jacp[:, self._dof_adr]
                if k:
                    jac_r[k - 1] = self._jacr[:, self._dof_adr]
        # d n = omega x n = S omega with S = -[n]_x (np.cross costs ~50 us here; this ~5 us)
        skew = np.zeros((n_sites - 1, 3, 3))
        skew[:, _SKEW_ROWS, _SKEW_COLS] = normals[:, _SKEW_SRC] * _SKEW_SIGN
        return HandKinematics(positions, normals, jac_p, skew @ jac_r)


# S = -[n]_x = [[0, nz, -ny], [-nz, 0, nx], [ny, -nx, 0]]: entries (row, col) <- sign * n[src]
_SKEW_ROWS = np.array([0, 0, 1, 1, 2, 2])
_SKEW_COLS = np.array([1, 2, 0, 2, 0, 1])
_SKEW_SRC = np.array([2, 1, 2, 0, 1, 0])
_SKEW_SIGN = np.array([1.0, -1.0, -1.0, 1.0, 1.0, -1.0])
