"""Open-loop error on held-out demonstrations: a cheap, deterministic check of what a policy learnt.

For held-out frames t, the policy samples an action chunk from the observations the demonstrator
had, and the executed part of it (the `n_action_steps` targets from t on) is compared with what the
demonstrator sent next. Reported per arm and hand joint group as the mean absolute error in mrad
(for flange actions the flange position's in mm), over the targets that lie inside their episode.
A low error is necessary for closed-loop success, not sufficient (compounding errors and the
states a policy visits on its own are not measured).

Holding still (predicting the current joint positions for every target) is the baseline printed
beside it: an error near that one means the policy has learnt little.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from vihateleop_policy.action_space import ARM_JOINTS, POSE_DIM
from vihateleop_policy.action_space import JOINTS as JOINTS_PER_ARM
from vihateleop_policy.anchors import expand
from vihateleop_policy.configuration_vitac import ACTION, STATE


def error_groups(action_dim: int, action_space: str = "joints") -> dict[str, tuple[np.ndarray, str]]:
    """Column indices of each reported group of the action and its unit: the arm and hand joints
    (right arm first, 23 per arm; mrad), or for flange actions the flange position (mm) and the
    hand joints (mrad; the rotation's columns are not reported). Joint actions of another size
    (not an FR3 + LEAP robot) form one group, "joints"."""
    if action_space == "flange":
        return {"flange": (np.arange(3), "mm"), "hand": (np.arange(POSE_DIM, action_dim), "mrad")}
    if action_dim % JOINTS_PER_ARM:
        return {"joints": (np.arange(action_dim), "mrad")}
    arms = action_dim // JOINTS_PER_ARM
    arm = np.concatenate([np.arange(a * JOINTS_PER_ARM, a * JOINTS_PER_ARM + ARM_JOINTS) for a in range(arms)])
    hand = np.setdiff1d(np.arange(action_dim), arm)
    return {"arm": (arm, "mrad"), "hand": (hand, "mrad")}


def holdout_frames(episode_index: np.ndarray, episodes: int, every: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """(training frames, validation frames): the last `episodes` episodes held out, every
    `every`-th of their frames used for validation."""
    ids = np.unique(episode_index)
    if not 0 <= episodes < len(ids):
        raise ValueError(f"cannot hold out {episodes} of {len(ids)} episodes (at least one must stay for training)")
    held = np.isin(episode_index, ids[len(ids) - episodes :]) if episodes else np.zeros(len(episode_index), bool)
    return np.flatnonzero(~held), np.flatnonzero(held)[::every]


@torch.no_grad()
def open_loop_error(policy, preprocessor, postprocessor, batch: dict[str, torch.Tensor], seed: int = 0,
                    compand_m: float = 0.0) -> dict[str, Any]:  # fmt: skip
    """Mean absolute error per group (`error_groups`: mrad, mm) of the executed chunk, and of holding still.

    `batch` holds raw (unnormalised) windows as `WindowDataset.batch` returns them; the sampling
    noise comes from a generator seeded with `seed`, so the figure is reproducible. With
    `compand_m` s > 0 the flange positions are anchored positions companded with scale s
    (`anchors.compand`): they are expanded back to metres before they are compared.
    """
    config = policy.config
    inputs = {k: v for k, v in batch.items() if k in config.batch_keys}
    noise = torch.randn((len(batch[ACTION]), config.horizon, config.output_features[ACTION].shape[0]),
                        generator=torch.Generator().manual_seed(seed))  # fmt: skip
    chunk = postprocessor(policy.model.generate_actions(preprocessor(inputs), noise.to(policy.config.device))).cpu().numpy()
    start = config.n_obs_steps - 1
    wanted = batch[ACTION][:, start : start + config.n_action_steps].numpy()
    valid = ~batch[f"{ACTION}_is_pad"][:, start : start + config.n_action_steps].numpy()
    current = batch[STATE][:, -1:].numpy()
    if config.action_space == "flange" and compand_m > 0:
        chunk, wanted, current = (np.concatenate([expand(a[..., :3], compand_m), a[..., 3:]], axis=-1) for a in (chunk, wanted, current))
    out: dict[str, Any] = {"frames": int(len(wanted))}
    for name, (columns, unit) in error_groups(wanted.shape[-1], config.action_space).items():
        err = np.abs(chunk[..., columns] - wanted[..., columns])[valid]
        still = np.abs(np.broadcast_to(current[..., columns], wanted[..., columns].shape) - wanted[..., columns])[valid]
        out[f"{name}_{unit}"] = float(err.mean() * 1e3)
        out[f"{name}_hold_still_{unit}"] = float(still.mean() * 1e3)
    return out
