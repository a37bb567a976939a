"""Observation encoders: visual-tactile point fusion, a DP3-style point encoder, a state MLP."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

POINT_FEATURES = 6
"""Per fused point: x, y, z (normalised), one-hot visual, one-hot tactile, deformation (normalised)."""


def fuse_points(
    visual_xyz: Tensor,
    tactile_xyzd: Tensor | None,
    workspace_min: Tensor,
    workspace_max: Tensor,
    deformation_full_scale_mm: float,
) -> Tensor:
    """One point set per observation: (B, N, 3) visual + (B, M, 4) tactile -> (B, N + M, 6).

    xyz' = 2 (xyz - lo) / (hi - lo) - 1 with one (lo, hi) for both kinds of points; type one-hot
    [1, 0] visual, [0, 1] tactile; deformation / full scale (0 for visual points). No padding:
    the visual cloud is already farthest-point sampled to N points by the sensor.
    """
    scale = 2.0 / (workspace_max - workspace_min)

    def xyz(p: Tensor) -> Tensor:
        return (p - workspace_min) * scale - 1.0

    B, N, _ = visual_xyz.shape
    visual = torch.cat([xyz(visual_xyz), visual_xyz.new_tensor([1.0, 0.0, 0.0]).expand(B, N, 3)], dim=-1)
    if tactile_xyzd is None:
        return visual
    M = tactile_xyzd.shape[1]
    kind = tactile_xyzd.new_tensor([0.0, 1.0]).expand(B, M, 2)
    tactile = torch.cat([xyz(tactile_xyzd[..., :3]), kind, tactile_xyzd[..., 3:4] / deformation_full_scale_mm], dim=-1)
    return torch.cat([visual, tactile], dim=1)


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


class PointEncoder(nn.Module):
    """Per-point MLP (Linear + LayerNorm + ReLU per width), max-pool over points, projection.

    (B, P, 6) -> (B, out_dim). Max-pooling makes it invariant to the order of the points.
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
