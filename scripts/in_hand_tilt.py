"""What limits touch's estimate of a held tube's in-hand offset? The tube's tilt in the grasp.

    .venv/bin/python scripts/in_hand_tilt.py datasets/lerobot/PegInHole_operator [--json out.json]

The in-hand offset (the tube's centre minus the pinch point, `vihateleop_policy.probe`) is probed
from the raw per-pad contact features on the held frames, with the probe tool's frames, split
and ridge probe, for these feature sets:

- the contact features with the offsets (`encoder.contact_features(offset_scale_mm=12)`);
- the same with the joint state, and with each pad's axes in the base frame (its rows', columns'
  and normal's directions, taken from the taxel grid): what the hand's pose adds;
- the same with the tube's true orientation (quaternion and its pairwise products; ground truth,
  a diagnostic only): how much of the rest the tube's tilt explains;
- the same with the contact patches' second moments (`moments=True`): what touch itself shows of
  the tilt.

It also prints the tube's tilt from vertical (degrees) over the held frames. Errors are the
probe's horizontal RMS in mm on the held-out episodes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from vihateleop_envs.tasks import privileged_layout
from vihateleop_policy.configuration_vitac import ENV_STATE, STATE, TACTILE_POINTS
from vihateleop_policy.data import WindowDataset, WindowSpec
from vihateleop_policy.encoder import CONTACT_FEATURES, CONTACT_OFFSET_FEATURES, contact_features
from vihateleop_policy.probe import PAD_HALF_LENGTH_MM, held_frames, probe


def pad_axes(taxels: torch.Tensor, grid: tuple[int, int, int]) -> torch.Tensor:
    """(B, P*H*W, 4) taxels in row-major pad grids -> (B, P, 9): each pad's row, column and normal
    unit vectors in the base frame."""
    P, H, W = grid
    xyz = taxels.reshape(len(taxels), P, H, W, 4)[..., :3]
    rows = torch.nn.functional.normalize(xyz[:, :, 1, 0] - xyz[:, :, 0, 0], dim=-1)
    cols = torch.nn.functional.normalize(xyz[:, :, 0, 1] - xyz[:, :, 0, 0], dim=-1)
    return torch.cat([rows, cols, torch.cross(rows, cols, dim=-1)], dim=-1)


def tilt_deg(quat_wxyz: np.ndarray) -> np.ndarray:
    """Angle between a body's z axis and the vertical, degrees."""
    w, x, y, z = quat_wxyz.T
    return np.degrees(np.arccos(np.clip(np.abs(1 - 2 * (x**2 + y**2)), 0.0, 1.0)))


def analyse(dataset: Path, max_frames: int = 4000, test_fraction: float = 0.2, seed: int = 0) -> dict:
    info = json.loads((dataset / "meta" / "info.json").read_text())["features"]
    grid = tuple(info["observation.tactile"]["shape"])
    data = WindowDataset(dataset, WindowSpec(n_obs_steps=1, horizon=1, observation_keys=(STATE, ENV_STATE, TACTILE_POINTS)))
    episode, env_state = data.arrays["episode_index"], data.arrays[ENV_STATE]
    tube, _ = privileged_layout("PegInHole", "tube")
    held = np.flatnonzero(held_frames(env_state, episode, tube))
    if len(held) > max_frames:  # the probe tool's sample of the same frames
        held = np.sort(np.random.default_rng(seed).choice(held, max_frames, replace=False))
    episodes = np.unique(episode[held])
    test = np.isin(episode[held], episodes[int(round(len(episodes) * (1 - test_fraction))) :])
    target = env_state[held][:, tube] - env_state[held][:, :3]
    quat = env_state[held][:, tube.stop : tube.stop + 4]
    taxels = torch.from_numpy(data.arrays[TACTILE_POINTS][held]).float()
    unit = torch.ones(3)
    features = contact_features(taxels, grid, -unit, unit, 1.0, offset_scale_mm=PAD_HALF_LENGTH_MM, moments=True).flatten(1)
    per_pad = features.reshape(len(held), grid[0], -1)
    offsets = per_pad[..., : CONTACT_FEATURES + CONTACT_OFFSET_FEATURES].flatten(1).numpy()  # the moments come last
    quat_products = (quat[:, :, None] * quat[:, None, :]).reshape(len(held), -1)
    sets = {
        "contact features + offsets": offsets,
        "+ joint state": np.concatenate([offsets, data.arrays[STATE][held]], axis=1),
        "+ pad axes": np.concatenate([offsets, pad_axes(taxels, grid).flatten(1).numpy()], axis=1),
        "+ true tube orientation (diagnostic)": np.concatenate([offsets, quat, quat_products], axis=1),
        "+ contact moments": features.numpy(),
    }
    tilt = tilt_deg(quat)
    return {
        "dataset": str(dataset), "frames": int(len(held)),
        "spread_xy_mm": float(np.sqrt(np.mean(np.sum((target[test, :2] - target[~test, :2].mean(0)) ** 2, axis=1))) * 1e3),
        "tilt_deg": {"median": float(np.median(tilt)), "p90": float(np.percentile(tilt, 90))},
        "in_hand_offset_xy_mm": {name: probe(x, target, episode[held], test)["xy"] for name, x in sets.items()},
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dataset", type=Path, help="a PegInHole LeRobot dataset with observation.environment_state")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    if not (args.dataset / "meta" / "info.json").is_file():
        print(f"in_hand_tilt: {args.dataset} is not a LeRobot dataset (no meta/info.json)", file=sys.stderr)
        return 2
    result = analyse(args.dataset)
    print(f"{result['frames']} held frames; in-hand offset spread {result['spread_xy_mm']:.2f} mm (xy); "
          f"tube tilt median {result['tilt_deg']['median']:.1f} deg, 90th percentile {result['tilt_deg']['p90']:.1f}")  # fmt: skip
    for name, error in result["in_hand_offset_xy_mm"].items():
        print(f"  {name:40s} {error:.2f} mm")
    if args.json:
        from vihateleop_policy.report import write_json

        write_json(args.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
