"""What an object-anchor rule makes of PegInHole's demonstrations: which object anchors the hover
over the target hole and the insertion, and how exactly the hole block's observed centroid places
the hole.

    python scripts/peg_anchors.py datasets/lerobot/PegInHole_operator \\
        --config configs/policy/experiments/peg-flange-anchored-held-3d-moments.yaml [--episodes 12] [--json out.json]

The rule is the config's (`object_anchor_*`; objects in its colour order, here the tube then the
block), applied to each demonstration's point clouds as at training (`vihateleop_policy/anchors.py`,
latched where the config latches). From the ground truth (`observation.environment_state`: the
tube's pose, the target hole and its rim):

- `hover` / `insertion`: the frames with the tube within 1 cm of the target hole's axis and its
  bottom above the rim / below it, counted by the object that anchors them: the tube is the object
  the hand holds, so anchoring on it is anchoring on the hand;
- `tube_to_pinch_mm` while the tube is carried (3 cm or more above its start): how far its
  observed centroid is from the rule's pinch point (the hand hides the tube's top; a lifted object
  counts as held within the rule's `held_m`);
- `block_error_mm` in the hover: the block's anchor centroid (latched if the rule latches) against
  the block's true centre (midway between the holes), its mean bias, the median frame's spread
  about it and the median episode's mean offset from it, against the 1.5 mm radial clearance.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

TUBE, BLOCK = 0, 1


def analyse(dataset: Path, config: Path, episodes: int) -> dict:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from vihateleop_envs.tasks import privileged_layout
    from vihateleop_envs.tasks.peg_in_hole import TUBE_HALF_LENGTH_M
    from vihateleop_policy.action_space import FlangeKinematics
    from vihateleop_policy.anchors import choose_anchors, latched_column, object_centroids, pinch_reference
    from vihateleop_policy.configuration_vitac import ViTacDiffusionConfig
    from vihateleop_policy.train_config import load_run_config

    policy = {k: v for k, v in load_run_config(config)[0].items() if k.startswith("object_anchor_")}
    rule = ViTacDiffusionConfig(action_space="flange", n_obs_steps=1, point_colour=True, scene_context=True, **policy).anchor_rule
    if rule is None or rule.n_objects != 2:
        raise SystemExit(f"{config}: needs object_anchor_colours for PegInHole's tube and block")
    columns = ["observation.environment_state", "observation.state", "observation.point_cloud", "observation.point_cloud_rgb", "episode_index"]
    table = LeRobotDataset(f"local/{dataset.name}", root=dataset).hf_dataset.with_format("numpy", columns=columns)
    episode, kinematics = np.asarray(table["episode_index"]), FlangeKinematics()
    tube_at, target_at = privileged_layout("PegInHole", "tube")
    anchors: dict[str, Counter] = {"hover": Counter(), "insertion": Counter()}
    to_pinch, errors = [], []
    for e in np.unique(episode)[:episodes]:
        rows = table[np.flatnonzero(episode == e)]
        truth = np.asarray(rows["observation.environment_state"])
        cloud, rgb = np.asarray(rows["observation.point_cloud"]), np.asarray(rows["observation.point_cloud_rgb"])
        tube, target, rim = truth[:, tube_at], truth[:, target_at], truth[0, target_at.stop]  # the rim's height follows the hole
        block_centre = (tube[0, :2] + target[0]) / 2  # the tube starts in the other hole
        flange = kinematics.state(np.asarray(rows["observation.state"], dtype=float), arm_joints=False)
        seen = object_centroids(cloud, rgb, rule)[0]
        latched = latched_column(cloud, rgb, np.zeros(len(cloud), dtype=int), rule, flange_pose=flange) if rule.latch_fraction else None
        start = (np.repeat(cloud[:1], len(cloud), 0), np.repeat(rgb[:1], len(cloud), 0))
        onehot = choose_anchors(cloud, rgb, *start, flange, rule, latched=latched)[1]
        names = np.array(["tube", "block", "none"])[np.where(onehot.any(1), onehot.argmax(1), 2)]
        over = np.linalg.norm(tube[:, :2] - target, axis=1) < 0.01
        bottom = tube[:, 2] - TUBE_HALF_LENGTH_M
        hover, insertion = over & (bottom >= rim), over & (bottom < rim)
        anchors["hover"].update(names[hover])
        anchors["insertion"].update(names[insertion])
        carried = np.flatnonzero(tube[:, 2] - tube[0, 2] > 0.03)
        to_pinch.append(np.linalg.norm(seen[carried, TUBE] - pinch_reference(flange[carried], rule), axis=1))
        if hover.any():
            block = (latched if latched is not None else seen)[hover, BLOCK, :2]
            errors.append(1000 * (block - block_centre))
    bias = np.concatenate(errors).mean(0)
    spread = np.linalg.norm(np.concatenate(errors) - bias, axis=1)
    per_episode = np.array([np.linalg.norm(x.mean(0) - bias) for x in errors])
    pinch = 1000 * np.concatenate(to_pinch)
    return {
        "dataset": str(dataset), "config": str(config), "episodes": len(errors), "held_m": rule.held_m,
        "latch_fraction": rule.latch_fraction,
        "hover": dict(anchors["hover"]), "insertion": dict(anchors["insertion"]),
        "tube_to_pinch_mm": {"median": round(float(np.median(pinch)), 1), "p10": round(float(np.percentile(pinch, 10)), 1),
                             "p90": round(float(np.percentile(pinch, 90)), 1)},
        "block_error_mm": {"bias": np.round(bias, 1).tolist(), "frame_spread_median": round(float(np.median(spread)), 1),
                           "episode_offset_median": round(float(np.median(per_episode)), 1),
                           "episode_offset_p90": round(float(np.percentile(per_episode, 90)), 1)},
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset", type=Path, help="a PegInHole LeRobot dataset recorded with the ground truth")
    parser.add_argument("--config", type=Path, required=True, help="a policy config with object_anchor_* settings")
    parser.add_argument("--episodes", type=int, default=12, help="the first N demonstrations")
    parser.add_argument("--json", type=Path, help="also write the summary here")
    args = parser.parse_args(argv)
    summary = analyse(args.dataset, args.config, args.episodes)
    print(json.dumps(summary, indent=2))
    if args.json:
        from vihateleop_envs.files import write_text_atomic

        write_text_atomic(args.json, json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
