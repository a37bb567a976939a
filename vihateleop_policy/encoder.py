"""Observation encoders: visual-tactile point fusion, per-pad contact features, a DP3-style point
encoder, MLPs for state and contact features."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

POINT_FEATURES = 6
"""Per fused point: x, y, z (normalised), one-hot visual, one-hot tactile, deformation (normalised)."""
COLOUR_FEATURES = 3
"""Per fused point with colours: r, g, b (0-1; 0 for taxels), after the `POINT_FEATURES`."""
HAND_FRAME_FEATURES = 3
"""Per point with `hand_frame_points`: its offset from the hand over the scale, after the others."""


def fuse_points(
    visual_xyz: Tensor,
    tactile_xyzd: Tensor | None,
    workspace_min: Tensor,
    workspace_max: Tensor,
    deformation_full_scale_mm: float,
    visual_rgb: Tensor | None = None,
) -> Tensor:
    """One point set per observation: (B, N, 3) visual + (B, M, 4) tactile -> (B, N + M, 6),
    or (B, N + M, 9) with the visual points' colours `visual_rgb` (B, N, 3).

    xyz' = 2 (xyz - lo) / (hi - lo) - 1 with one (lo, hi) for both kinds of points; type one-hot
    [1, 0] visual, [0, 1] tactile; deformation / full scale (0 for visual points); rgb as given
    (0 for taxels). No padding: the visual cloud is already farthest-point sampled to N points by
    the sensor.
    """
    scale = 2.0 / (workspace_max - workspace_min)

    def xyz(p: Tensor) -> Tensor:
        return (p - workspace_min) * scale - 1.0

    B, N, _ = visual_xyz.shape
    visual = [xyz(visual_xyz), visual_xyz.new_tensor([1.0, 0.0, 0.0]).expand(B, N, 3)]
    visual = torch.cat(visual + ([visual_rgb] if visual_rgb is not None else []), dim=-1)
    if tactile_xyzd is None:
        return visual
    M = tactile_xyzd.shape[1]
    kind = tactile_xyzd.new_tensor([0.0, 1.0]).expand(B, M, 2)
    tactile = [xyz(tactile_xyzd[..., :3]), kind, tactile_xyzd[..., 3:4] / deformation_full_scale_mm]
    if visual_rgb is not None:
        tactile.append(tactile_xyzd.new_zeros(B, M, COLOUR_FEATURES))
    return torch.cat([visual, torch.cat(tactile, dim=-1)], dim=1)


def hand_centre(taxels: Tensor) -> Tensor:
    """(B, M, 4) taxels -> (B, 3): the mean of their positions (base frame, m), the centre of the
    pads, which sits between the fingertips; deformation is not read."""
    return taxels[..., :3].mean(dim=1)


def pool_taxels(taxels: Tensor, grid: tuple[int, int, int], k: int) -> Tensor:
    """(B, P*H*W, 4) taxels in row-major pad grids -> (B, P*(H/k)*(W/k), 4): xyz mean, deformation max."""
    if k == 1:
        return taxels
    B = taxels.shape[0]
    P, H, W = grid
    blocks = taxels.reshape(B, P, H // k, k, W // k, k, 4)
    xyz = blocks[..., :3].mean(dim=(3, 5))
    deformation = blocks[..., 3:].amax(dim=(3, 5))
    return torch.cat([xyz, deformation], dim=-1).reshape(B, -1, 4)


CONTACT_FEATURES = 5
"""Per pad: contact centroid x, y, z (normalised like the cloud), mean deformation, contact area."""
CONTACT_OFFSET_FEATURES = 3
"""Per pad, with `contact_offset_scale_mm`: the centroid's offset from the pad centre, x, y, z."""
CONTACT_MOMENT_FEATURES = 6
"""Per pad, with `contact_moments`: the contact patch's second moments xx, xy, xz, yy, yz, zz."""


def contact_features(
    taxels: Tensor,
    grid: tuple[int, int, int],
    workspace_min: Tensor,
    workspace_max: Tensor,
    deformation_full_scale_mm: float,
    contact_threshold_mm: float = 0.05,
    prior_mm: float = 0.05,
    offset_scale_mm: float | None = None,
    moments: bool = False,
) -> Tensor:
    """Where and how hard each pad is touched: (B, P*H*W, 4) taxels -> (B, P, CONTACT_FEATURES),
    (B, P, CONTACT_FEATURES + CONTACT_OFFSET_FEATURES) with `offset_scale_mm`, and
    CONTACT_MOMENT_FEATURES more per pad with `moments` (which needs `offset_scale_mm`).

    For pad p with taxel positions x_i (m) and deformations d_i (mm), i = 1..n (n = H W):

        centroid_p = (sum_i d_i x_i + prior_mm * mean_i x_i) / (sum_i d_i + prior_mm)
        mean_p     = sum_i d_i / (n * deformation_full_scale_mm)
        area_p     = #{i : d_i > contact_threshold_mm} / n
        offset_p   = 1000 (centroid_p - mean_i x_i) / offset_scale_mm     (with offset_scale_mm)
        moment_p   = 1e6 sum_i d_i r_i r_i^T / ((sum_i d_i + prior_mm) offset_scale_mm^2),
                     r_i = x_i - centroid_p, its six entries on and above the diagonal (with moments)

    The centroid is the deformation-weighted contact point; the small prior pulls it to the pad
    centre when nothing touches, so it moves smoothly from the pad centre to the contact patch
    at first touch instead of jumping (or dividing by zero). It is mapped to [-1, 1] with the
    same workspace transform as the cloud (`fuse_points`), so a policy can relate contacts to
    visual points by differences. The offset is where on the pad the contact lies (base-frame
    axes, zero without contact): an object's position in the hand is the mean of the touching
    pads' offsets plus a term of the grasp's geometry, linear in these features, whereas from the
    centroid alone it takes the hand's forward kinematics. The moments are the patch's shape
    and orientation (base-frame axes, zero without contact): an object pressed along a line, a
    tube's side, leaves a band whose long axis is the object's axis, so the moments say how the
    object is tilted in the grasp, and with the offsets where its centre lies, away from the
    contact by the grasp's lever arm. Taxels must come in row-major pad grids (the sensor's order).
    """
    if moments and offset_scale_mm is None:
        raise ValueError("contact moments are scaled by offset_scale_mm: give it too")
    B = taxels.shape[0]
    P, H, W = grid
    pads = taxels.reshape(B, P, H * W, 4)
    xyz, d = pads[..., :3], pads[..., 3].clamp_min(0.0)
    weight = d.sum(-1, keepdim=True)
    centre = xyz.mean(-2)
    centroid_m = ((d.unsqueeze(-1) * xyz).sum(-2) + prior_mm * centre) / (weight + prior_mm)
    centroid = (centroid_m - workspace_min) * (2.0 / (workspace_max - workspace_min)) - 1.0
    mean = weight / (H * W * deformation_full_scale_mm)
    area = (d > contact_threshold_mm).float().mean(-1, keepdim=True)
    features = [centroid, mean, area]
    if offset_scale_mm is not None:
        features.append((centroid_m - centre) * (1000.0 / offset_scale_mm))
    if moments:
        r = xyz - centroid_m.unsqueeze(-2)
        second = torch.einsum("bpn,bpni,bpnj->bpij", d, r, r) / (weight + prior_mm).unsqueeze(-1)
        upper = torch.triu_indices(3, 3, device=taxels.device)
        features.append(second[..., upper[0], upper[1]] * (1e6 / offset_scale_mm**2))
    return torch.cat(features, dim=-1)


class ContactEncoder(nn.Module):
    """(B, P, F) per-pad contact features -> (B, out_dim), an MLP over all pads."""

    def __init__(self, num_pads: int, out_dim: int, features_per_pad: int = CONTACT_FEATURES):
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(num_pads * features_per_pad, out_dim), nn.ReLU(), nn.Linear(out_dim, out_dim))

    def forward(self, features: Tensor) -> Tensor:
        return self.mlp(features.flatten(1))


class PointEncoder(nn.Module):
    """Per-point MLP (Linear + LayerNorm + ReLU per width), max-pool over points, projection.

    (B, P, in_dim) -> (B, out_dim). Max-pooling makes it invariant to the order of the points.
    """

    def __init__(self, dims: Sequence[int], out_dim: int, in_dim: int = POINT_FEATURES):
        super().__init__()
        layers: list[nn.Module] = []
        width = in_dim
        for d in dims:
            layers += [nn.Linear(width, d), nn.LayerNorm(d), nn.ReLU()]
            width = d
        self.mlp = nn.Sequential(*layers)
        self.project = nn.Sequential(nn.Linear(width, out_dim), nn.LayerNorm(out_dim))

    def forward(self, points: Tensor) -> Tensor:
        return self.project(self.mlp(points).max(dim=1).values)


class StateEncoder(nn.Module):
    """(B, S) joint positions (normalised) -> (B, out_dim)."""

    def __init__(self, state_dim: int, out_dim: int):
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(state_dim, out_dim), nn.ReLU(), nn.Linear(out_dim, out_dim))

    def forward(self, state: Tensor) -> Tensor:
        return self.mlp(state)
