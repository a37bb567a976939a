"""Contact change: how each pad's touch changed over the last fraction of a second.

A policy that reads one observation step knows where and how hard the pads touch now, not how
that is changing. A jammed push is a change: the tube stops while the hand goes on, the pinch
slides down it and the index loses its bearing. In PegInHole's demonstrations the index's felt
duty over 0.2 s drops by 25-83% from the 0.3 s before in 8 of 9 jams, and by at most 13% in 32
of 41 clean pushes; it is the cue the synthetic operators with haptics on stop on
(`--push-slip-drop`). The contact branch can be given that change beside the current contact
features, from the taxels of `k` steps ago.

For pad p with taxel deformations d_{p,i} (mm), summed w_p = sum_i d_{p,i}, and contact centroid
c_p (m; `encoder.contact_features`, which pulls it to the pad centre without contact):

    lagged(t)     = taxels(max(t - k, t_0))        t_0 the episode's first step
    change_p(t)   = (w_p(t) - w_p(lagged)) / (w_p(t) + w_p(lagged) + prior_mm)      in (-1, 1)
    motion_p(t)   = (c_p(t) - c_p(lagged)) / scale_m

`change` is -1 where a contact was lost, +1 where one was made, 0 for steady touch (and without
any), whatever the grip's strength; `motion` is how far the pad's contact (or the pad itself)
moved, which one observation step does not show either. At an episode's start the lag reaches
back to its first step, as the data loader clamps its windows, so both are 0 there.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import torch
from torch import Tensor

CONTACT_CHANGE_FEATURES = 4
"""Per pad: the contact centroid's motion over the lag x, y, z (over scale_m) and the relative change of its summed deformation."""


def lagged_frames(episode_index: np.ndarray, k: int) -> np.ndarray:
    """(N,) episode index per frame, frames in order within each episode -> (N,) the frame `k`
    steps back, clamped to the episode's first."""
    if k < 1:
        raise ValueError(f"the lag must be >= 1 step, got {k}")
    episode_index = np.asarray(episode_index)
    n = len(episode_index)
    starts = np.flatnonzero(np.r_[True, episode_index[1:] != episode_index[:-1]])
    first = np.repeat(starts, np.diff(np.r_[starts, n]))
    return np.maximum(np.arange(n) - k, first)


def add_lagged_column(dataset, config) -> None:
    """Give a `WindowDataset` each frame's taxels of `config.contact_change_steps` steps back (`LAGGED_TAXELS`)."""
    from vihateleop_policy.configuration_vitac import LAGGED_TAXELS, TACTILE_POINTS

    a = dataset.arrays
    dataset.add_frame_column(LAGGED_TAXELS, a[TACTILE_POINTS][lagged_frames(a["episode_index"], config.contact_change_steps)])


def contact_change(now: Tensor, then: Tensor, taxels_now: Tensor, taxels_then: Tensor, grid: tuple[int, int, int],
                   workspace_min: Tensor, workspace_max: Tensor, scale_m: float, prior_mm: float = 0.05) -> Tensor:  # fmt: skip
    """Per-pad contact features now and of the lagged taxels (B, P, F), whose first three are the
    normalised contact centroid (`encoder.contact_features`), and both taxel sets (B, P*H*W, 4)
    -> (B, P, CONTACT_CHANGE_FEATURES): each centroid's motion over `scale_m` (m) and the relative
    change of each pad's summed deformation (module docstring)."""
    P = grid[0]
    w_now = taxels_now[..., 3].clamp_min(0.0).reshape(len(taxels_now), P, -1).sum(-1, keepdim=True)
    w_then = taxels_then[..., 3].clamp_min(0.0).reshape(len(taxels_then), P, -1).sum(-1, keepdim=True)
    metres_per_unit = (workspace_max - workspace_min) / 2.0
    motion = (now[..., :3] - then[..., :3]) * metres_per_unit / scale_m
    return torch.cat([motion, (w_now - w_then) / (w_now + w_then + prior_mm)], dim=-1)


class TaxelHistory:
    """The lagged taxels of a batch of episodes run side by side, one observation at a time, as
    `lagged_frames` gives them to the data loader."""

    def __init__(self, k: int):
        if k < 1:
            raise ValueError(f"the lag must be >= 1 step, got {k}")
        self._recent: deque[Tensor] = deque(maxlen=k + 1)

    def reset(self) -> None:
        self._recent.clear()

    def update(self, taxels: Tensor) -> Tensor:
        """This step's taxels (B, M, 4) -> those of k steps back (the episode's first while it is younger)."""
        if not self._recent:
            self._recent.extend([taxels] * (self._recent.maxlen - 1))
        self._recent.append(taxels)
        return self._recent[0]
