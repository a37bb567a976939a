"""Grasp memory: the touch of the episode's first grasp, kept to the episode's end.

Where a task takes an object from one place to another whose position follows from the first
(PegInHole's tube comes out of one hole of a block and goes into the other, 16 cm away), the
touch of the grasp says where the object was taken from, to the precision of the pads: their
taxels lie in the arm's base frame. A policy that sees only the current observation has lost
that by the time it needs it, over the other hole with the hand and the tube hiding the block.
The memory keeps the taxels of the moment the grasp settled and gives them to the policy at
every later step, next to the current ones.

For pad p with taxel deformations d_{p,i}(t) (mm) at step t:

    touching_p(t) = sum_i d_{p,i}(t) >= threshold_mm
    held(t)       = #{p : touching_p(t)} >= min_pads
    t*            = the first t with held(t - settle_steps + 1), ..., held(t) all true
    memory(t)     = taxels(t*) for t >= t*, zeros before (no position, no deformation)

With `relative` (`grasp_displacement`) the policy reads instead, per pad, how far its contact
centroid c_p has moved since then, and whether a grasp is remembered at all:

    displacement_p(t) = (c_p(t) - c_p(t*)) / scale_m  for t >= t*, 0 before;   remembered(t) = [t >= t*]

The grasp's own place differs from episode to episode, and with a few dozen demonstrations it
names each of them, which a network can fit instead of learning from it where the goal is; the
displacement to the goal is the same in every episode (the spacing of PegInHole's holes), so it
names none.

Only the first grasp is kept: a grip that loosens and closes again as the tube meets the rim
does not move it. The policy reads the memory through the same contact features as the current
taxels (`encoder.contact_features`): before t* they are those of untouched pads at the origin,
which no grasp produces. With touch off (`evaluate.py --touch-off`) nothing is ever held, so the
memory stays empty.

Measured on PegInHole's 50 operator demonstrations: a ridge probe reads the tube's offset from
the target hole from the current contact features and the memory's to 1.37 mm (2.89 from the
current ones alone), yet policies trained with the memory inserted less often (two seeds, 36% and
30% against 48% and 40%; results/benchmark/README.md, "The grasp memory"): the information is
there and the network does not learn to use it from so few episodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

GRASP_DISPLACEMENT_FEATURES = 4
"""Per pad with `relative`: the contact centroid's displacement since the grasp x, y, z, and whether a grasp is remembered."""


@dataclass(frozen=True)
class GraspRule:
    """When a grasp counts as settled (module docstring).

    Args:
        threshold_mm: a pad touches when its taxels' deformations sum to at least this (mm).
        min_pads: the pads that must touch for the object to be held.
        settle_steps: consecutive held steps before the taxels are kept.
    """

    threshold_mm: float = 5.0
    min_pads: int = 2
    settle_steps: int = 10

    def __post_init__(self) -> None:
        if not self.threshold_mm > 0:
            raise ValueError(f"grasp_memory_threshold_mm must be > 0, got {self.threshold_mm}")
        if self.min_pads < 1 or self.settle_steps < 1:
            raise ValueError(f"grasp_memory_min_pads and grasp_memory_settle_steps must be >= 1, got {self.min_pads}, {self.settle_steps}")


def held(taxels: np.ndarray, pads: int, rule: GraspRule) -> np.ndarray:
    """(..., P*H*W, 4) taxels in pad order -> (...,) bool: whether at least `rule.min_pads` pads touch."""
    deformation = np.clip(taxels[..., 3], 0.0, None).reshape(*taxels.shape[:-2], pads, -1)
    return (deformation.sum(-1) >= rule.threshold_mm).sum(-1) >= rule.min_pads


class GraspLatch:
    """The memory of a batch of episodes run side by side, one observation at a time."""

    def __init__(self, rule: GraspRule, pads: int):
        self.rule = rule
        self.pads = pads
        self.memory: np.ndarray | None = None
        self._held_for: np.ndarray | None = None
        self._kept: np.ndarray | None = None

    def reset(self) -> None:
        self.memory = self._held_for = self._kept = None

    def update(self, taxels: np.ndarray) -> np.ndarray:
        """This step's taxels (B, M, 4) -> the memory (B, M, 4) after it."""
        taxels = np.asarray(taxels, dtype=np.float32)
        if self.memory is None:
            self.memory = np.zeros_like(taxels)
            self._held_for = np.zeros(len(taxels), dtype=np.int64)
            self._kept = np.zeros(len(taxels), dtype=bool)
        self._held_for = np.where(held(taxels, self.pads, self.rule), self._held_for + 1, 0)
        keep = ~self._kept & (self._held_for >= self.rule.settle_steps)
        self.memory[keep] = taxels[keep]
        self._kept |= keep
        return self.memory.copy()


def grasp_displacement(now: Tensor, then: Tensor, memory: Tensor, workspace_min: Tensor, workspace_max: Tensor,
                       scale_m: float) -> Tensor:  # fmt: skip
    """Per-pad contact features now and of the remembered taxels (B, P, F), whose first three are
    the normalised contact centroid (`encoder.contact_features`), and the remembered taxels
    (B, P*H*W, 4) -> (B, P, GRASP_DISPLACEMENT_FEATURES): each centroid's displacement since the
    grasp over `scale_m` (m), zero where no grasp is remembered, and that flag."""
    remembered = (memory[..., 3] > 0).any(-1).to(now.dtype)[:, None, None]  # (B, 1, 1)
    metres_per_unit = (workspace_max - workspace_min) / 2.0
    moved = (now[..., :3] - then[..., :3]) * metres_per_unit / scale_m * remembered
    return torch.cat([moved, remembered.expand(-1, now.shape[1], 1)], dim=-1)


def grasp_frames(taxels: np.ndarray, episode_index: np.ndarray, pads: int, rule: GraspRule) -> np.ndarray:
    """Recorded episodes (N, M, 4) taxels, frames in order within each episode -> (N,) for every
    frame the index of the frame its memory holds (t*), -1 before its episode's grasp settled."""
    is_held = held(taxels, pads, rule)
    out = np.full(len(taxels), -1, dtype=np.int64)
    starts = np.flatnonzero(np.r_[True, episode_index[1:] != episode_index[:-1]])
    for start, end in zip(starts, np.r_[starts[1:], len(taxels)]):
        run = 0
        for t in range(start, end):
            run = run + 1 if is_held[t] else 0
            if run >= rule.settle_steps:
                out[t:end] = t
                break
    return out


def grasp_column(taxels: np.ndarray, episode_index: np.ndarray, pads: int, rule: GraspRule, rows: np.ndarray | None = None) -> np.ndarray:
    """(N, M, 4) recorded taxels -> (N, M, 4) float32, each frame's memory (`GraspLatch` on the
    episode); with `rows` (indices or a boolean mask over the N frames) only those frames' memories."""
    frames = grasp_frames(taxels, episode_index, pads, rule)
    if rows is not None:
        frames = frames[rows]
    out = np.zeros((len(frames), *taxels.shape[1:]), dtype=np.float32)
    kept = frames >= 0
    out[kept] = taxels[frames[kept]]
    return out


def add_grasp_column(dataset, config) -> None:
    """Give a `WindowDataset` its frames' memories (`GRASP_TAXELS`) under `config`'s grasp rule."""
    from vihateleop_policy.configuration_vitac import GRASP_TAXELS, TACTILE_POINTS

    a = dataset.arrays
    dataset.add_frame_column(GRASP_TAXELS, grasp_column(a[TACTILE_POINTS], a["episode_index"], config.tactile_grid[0], config.grasp_rule))
