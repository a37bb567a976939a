"""Translation augmentation: each training window's scene moved in the table plane.

A hundred demonstrations show each object at a hundred places; a policy that maps them to where
the hand must go by interpolating between those episodes places a cube between two training
layouts between theirs. Moving the whole scene of a window by one shift d = (dx, dy, 0), drawn
uniformly from [-r, r]^2,

    cloud points x -> x + d,   taxel positions -> + d,   flange positions p_t, a_t -> + d,

keeps every relation the task depends on (cube to cube, hand to cube, pad to cube) and changes only
where in the base frame it happens, so the demonstrations teach the same reach and place at
places between their own. It is the scene a robot moved by d on its table would see: its own arm
moves with it, so its joint angles are left out of the state (`flange_state_arm_joints: false`),
as they would give the true place away. Rotations (flange axes), hand joints, colours and
deformations are unchanged. Only with `action_space: flange`, whose actions are positions in the
base frame (the world frame of the single-arm scene, the cloud's frame); joint targets do not
move with the scene. On CubeStack (+-4 cm) it did not bring the policies' grasps closer to the
cube's centre (results/benchmark/README.md, "How the policies take hold of the cube").
"""

from __future__ import annotations

import torch
from torch import Tensor

from vihateleop_policy.configuration_vitac import ACTION, LATCHED_CENTROIDS, POINT_CLOUD, SCENE_CLOUD, STATE, TACTILE_POINTS


def draw_shifts(n: int, radius_m: float, generator: torch.Generator | None = None) -> Tensor:
    """(n, 3) shifts, uniform in [-radius_m, radius_m]^2 in x and y, 0 in z (m)."""
    shift = torch.zeros(n, 3)
    shift[:, :2] = (torch.rand(n, 2, generator=generator) * 2 - 1) * radius_m
    return shift


def shift_scene(batch: dict[str, Tensor], shift_m: Tensor) -> dict[str, Tensor]:
    """A copy of a raw (unnormalised) flange-space training batch with window b's scene moved by
    `shift_m[b]` (B, 3): cloud xyz and the scene context's, taxel xyz, latched anchor centroids,
    and the flange position, the first three columns of `observation.state` and `action`."""
    out = dict(batch)
    for key in (POINT_CLOUD, SCENE_CLOUD, TACTILE_POINTS, LATCHED_CENTROIDS):
        if key in batch:
            points = batch[key].clone()  # (B, T, N, C) windows, (B, N, C) the episode's first cloud, (B, K, 3)
            points[..., :3] += shift_m.view(-1, *([1] * (points.dim() - 2)), 3).to(points.dtype)
            out[key] = points
    for key in (STATE, ACTION):
        values = batch[key].clone()
        values[..., :3] += shift_m.view(-1, 1, 3).to(values.dtype)
        out[key] = values
    return out


def widen_positions(stats: dict[str, dict[str, Tensor]], keys: tuple[str, ...], radius_m: float) -> dict[str, dict[str, Tensor]]:
    """Min-max statistics with the x and y ranges of the flange position (columns 0, 1) of `keys`
    widened by `radius_m` each way, so that shifted windows normalise within [-1, 1] too."""
    out = dict(stats)
    for key in keys:
        low, high = stats[key]["min"].clone(), stats[key]["max"].clone()
        low[:2] -= radius_m
        high[:2] += radius_m
        out[key] = {**stats[key], "min": low, "max": high}
    return out
