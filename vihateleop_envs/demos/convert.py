"""`vihateleop-convert`: raw demonstrations -> a LeRobot dataset (v3 layout), and `--check`.

    vihateleop-convert datasets/raw/peg_in_hole datasets/lerobot/peg_in_hole [--only-success]
        [--repo-id local/peg_in_hole] [--with-images] [--skip-bad] [--overwrite]
    vihateleop-convert --check datasets/lerobot/peg_in_hole

The dataset is written with LeRobot's own `LeRobotDataset.create` / `add_frame` / `save_episode`
/ `finalize` (fps from the episodes' control period, 20 Hz; images stored as images, no videos),
into a hidden folder beside the destination that is renamed into place only when everything is
written: an interrupted run leaves no dataset that looks complete, and running again starts clean.

Features (shapes fixed per dataset, from the first episode):

| feature | shape | from the raw episode |
| --- | --- | --- |
| observation.state | (A,) | observation.agent_pos, names = joint names |
| observation.point_cloud | (N, 3) | observation.point_cloud |
| observation.point_cloud_rgb | (N, 3) | observation.point_cloud_rgb (when recorded) |
| observation.tactile | (P, H, W) | observation.tactile |
| observation.tactile_points | (P*H*W, 4) | observation.tactile_points |
| observation.pad_force | (P,) | pad_force_n |
| observation.images.front | (h, w, 3) image | observation.pixels, with `--with-images` |
| observation.environment_state | (K,) | observation.privileged_state (ground truth for diagnostics, when recorded) |
| action | (A,) | action, names = joint names |
| next.reward | (1,) | reward |
| next.success | (1,) bool | is_success |
| operator.wrist_pose, operator.keypoints, operator.engaged, haptics.duty | as raw | teleop demos only |

Each episode's task string is the env's `task_description`. LeRobot computes the statistics,
per channel (last axis): x, y, z for the point cloud, r, g, b for its colours, x, y, z, deformation for the taxels.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np

from vihateleop_envs.demos.dataset_check import PROVENANCE_FILE, check, dataset_provenance
from vihateleop_envs.demos.format import CorruptEpisodeError, Episode, list_episodes, read_episode
from vihateleop_envs.demos.operators.mistakes import mistaken_steps
from vihateleop_envs.errors import MissingExtraError, ViHaTeleopError
from vihateleop_envs.extras import require
from vihateleop_envs.files import UnsafeOutputError, check_output
from vihateleop_envs.scene import ARM_JOINTS, HAND_JOINTS
from vihateleop_envs.tasks import task_class

logger = logging.getLogger("vihateleop.convert")

RAW_TO_FEATURE = {
    "observation.agent_pos": "observation.state",
    "observation.point_cloud": "observation.point_cloud",
    "observation.point_cloud_rgb": "observation.point_cloud_rgb",
    "observation.tactile": "observation.tactile",
    "observation.tactile_points": "observation.tactile_points",
    "pad_force_n": "observation.pad_force",
    "observation.pixels": "observation.images.front",
    "observation.privileged_state": "observation.environment_state",
    "action": "action",
    "reward": "next.reward",
    "is_success": "next.success",
    "operator.wrist_pose": "operator.wrist_pose",
    "operator.keypoints": "operator.keypoints",
    "operator.engaged": "operator.engaged",
    "haptics.duty": "haptics.duty",
}
_DIM_NAMES = {
    "observation.point_cloud": ["point", "xyz"],
    "observation.point_cloud_rgb": ["point", "rgb"],
    "observation.tactile": ["pad", "row", "col"],
    "observation.tactile_points": ["taxel", "xyz_deformation"],
    "observation.images.front": ["height", "width", "channels"],
    "operator.wrist_pose": ["arm", "xyz_qwxyz"],
    "operator.keypoints": ["arm", "keypoint", "xyz"],
    "operator.engaged": ["arm"],
    "haptics.duty": ["arm", "finger"],
}


class ConversionError(ViHaTeleopError):
    """The raw demos cannot be converted (bad or inconsistent episodes, no episodes)."""


def joint_names(n_joints: int) -> list[str]:
    sides = ["right"] if n_joints == 23 else ["right", "left"]
    return [f"{side}/{j}" for side in sides for j in ARM_JOINTS + HAND_JOINTS]


def task_description(task: str) -> str:
    from vihateleop_envs.tasks import task_class

    return task_class(task).task_description


def lerobot_features(episode: Episode, with_images: bool) -> dict[str, dict[str, Any]]:
    """LeRobot feature spec for episodes shaped like `episode`."""
    features: dict[str, dict[str, Any]] = {}
    for raw_key, key in RAW_TO_FEATURE.items():
        if raw_key not in episode.arrays or (raw_key == "observation.pixels" and not with_images):
            continue
        value = episode.arrays[raw_key]
        shape = tuple(value.shape[1:]) or (1,)
        if raw_key == "observation.pixels":
            features[key] = {"dtype": "image", "shape": shape, "names": _DIM_NAMES[key]}
            continue
        dtype = "bool" if value.dtype == bool else "float32"
        if key in ("observation.state", "action"):
            names = joint_names(shape[0])
        elif key == "observation.pad_force":
            names = [f"{side}/{f}_pad" for side in (["right"] if shape[0] == 3 else ["right", "left"]) for f in ("th", "if", "mf")]
        else:
            names = _DIM_NAMES.get(key)
        features[key] = {"dtype": dtype, "shape": shape, "names": names}
    return features


def _frames(episode: Episode, features: dict[str, dict[str, Any]], task: str):
    for t in range(episode.n_steps):
        frame: dict[str, Any] = {"task": task}
        for raw_key, key in RAW_TO_FEATURE.items():
            if key not in features:
                continue
            value = episode.arrays[raw_key][t]
            if features[key]["dtype"] == "image":
                frame[key] = value
            elif np.ndim(value) == 0:  # a scalar per step (reward, done flags) is a (1,) feature
                frame[key] = np.asarray([value], dtype=features[key]["dtype"])
            else:
                frame[key] = np.asarray(value, dtype=features[key]["dtype"])
        yield frame


def _signature(episode: Episode) -> dict[str, Any]:
    return {
        "task": episode.meta["task"],
        "shapes": {k: tuple(v.shape[1:]) for k, v in sorted(episode.arrays.items())},
    }


def _load(paths: list[Path], skip_bad: bool, only_success: bool) -> tuple[list[Path], dict[str, Any] | None, dict[str, int]]:
    """Validate every raw episode before anything is written; returns the ones to convert."""
    kept, reference, counts = [], None, {"bad": 0, "unsuccessful": 0}
    for path in paths:
        try:
            episode = read_episode(path)
            signature = _signature(episode)
            if reference is None:
                reference = signature
            elif signature != reference:
                diff = {k: (reference["shapes"].get(k), v) for k, v in signature["shapes"].items() if reference["shapes"].get(k) != v}
                missing = sorted(set(reference["shapes"]) - set(signature["shapes"]))
                raise CorruptEpisodeError(
                    path, f"inconsistent with the first episode (task {signature['task']!r} vs {reference['task']!r}, "
                    f"shapes {diff}, missing {missing})"
                )  # fmt: skip
        except CorruptEpisodeError as err:
            if not skip_bad:
                raise ConversionError(f"bad raw episode: {err} (use --skip-bad to leave such episodes out)") from err
            logger.warning("skipping bad episode: %s", err)
            counts["bad"] += 1
            continue
        if only_success and not episode.success:
            counts["unsuccessful"] += 1
            continue
        kept.append(path)
    return kept, reference, counts


def convert(
    raw_dir: Path | str,
    out_dir: Path | str,
    *,
    repo_id: str | None = None,
    only_success: bool = False,
    with_images: bool = False,
    skip_bad: bool = False,
    overwrite: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Convert a folder of raw episodes into a LeRobot dataset at `out_dir`; returns a summary."""
    require("dataset", "converting demonstrations to a LeRobot dataset")
    raw_dir, out_dir = Path(raw_dir), Path(out_dir)
    paths = list_episodes(raw_dir)
    if not paths:
        raise ConversionError(f"no episode files (episode_NNNNNN.npz) in {raw_dir}")
    try:  # --overwrite replaces only a dataset this converter wrote, never the raw folder or around it
        check_output(out_dir, [raw_dir], replace=overwrite, is_own=lambda p: bool(dataset_provenance(p)), what="LeRobot dataset")
    except UnsafeOutputError as exc:
        raise ConversionError(str(exc)) from exc
    kept, _, counts = _load(paths, skip_bad, only_success)
    if not kept:
        raise ConversionError(f"no episodes left to convert in {raw_dir} ({counts})")
    first = read_episode(kept[0])
    repo_id = repo_id or f"local/{out_dir.name}"
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    for stale in out_dir.parent.glob(f".{out_dir.name}.partial-*"):
        logger.warning("removing %s left by an interrupted conversion", stale)
        shutil.rmtree(stale)
    staging = out_dir.parent / f".{out_dir.name}.partial-{os.getpid()}"
    try:
        frames, seeds, sources, mistakes = _write_dataset(staging, repo_id, kept, first, lerobot_features(first, with_images), raw_dir.name,
                                                          progress)  # fmt: skip
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    task, control_dt_s = first.meta["task"], float(first.meta["control_dt_s"])
    _write_provenance(staging, raw_dir, kept, counts, task, seeds, sources, control_dt_s, mistakes)
    _publish(staging, out_dir)
    return {"out": str(out_dir), "repo_id": repo_id, "episodes": len(kept), "frames": frames, "skipped": counts, "task": task}


def _write_dataset(root: Path, repo_id: str, kept: list[Path], first: Episode, features: dict[str, dict[str, Any]], name: str,
                   progress: bool) -> tuple[int, list[int], list[str], dict[str, list[list[int]]]]:  # fmt: skip
    """The kept episodes as a LeRobot dataset at `root`, at the control rate of the first of them
    (`first`, already read); returns (frames, episode seeds, episode sources, the operators'
    mistaken steps by dataset episode index, for the episodes that have any)."""
    import datasets as hf_datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from tqdm import tqdm

    hf_datasets.disable_progress_bars()
    description = task_description(first.meta["task"])
    control_dt_s = float(first.meta["control_dt_s"])
    robot_type = "fr3_leap_bimanual" if first.arrays["action"].shape[1] == 46 else "fr3_leap"
    dataset = LeRobotDataset.create(
        repo_id, fps=round(1.0 / control_dt_s), features=features, root=root, robot_type=robot_type, use_videos=False, video_backend="pyav"
    )
    frames, seeds, sources, mistakes = 0, [], [], {}
    try:
        for path in tqdm(kept, desc=f"converting {name}", unit="ep", disable=not progress):
            episode = read_episode(path)
            if episode.meta["control_dt_s"] != control_dt_s:
                raise ConversionError(f"{path} runs at control_dt_s {episode.meta['control_dt_s']}, {kept[0].name} at {control_dt_s}: "
                                      "one dataset has one frame rate")  # fmt: skip
            for frame in _frames(episode, features, description):
                dataset.add_frame(frame)
            dataset.save_episode()
            frames += episode.n_steps
            seeds.append(int(episode.meta["seed"]))
            sources.append(episode.meta["source"])
            spans = mistaken_steps(episode.meta.get("operator_events") or [], control_dt_s)
            if spans:
                mistakes[str(len(seeds) - 1)] = spans
    finally:
        dataset.finalize()
    return frames, seeds, sources, mistakes


def _publish(staging: Path, out_dir: Path) -> None:
    """Rename the finished dataset into place (replacing an old one only once the new one is whole)."""
    if out_dir.exists():
        old = out_dir.parent / f".{out_dir.name}.old-{os.getpid()}"
        os.replace(out_dir, old)
        os.replace(staging, out_dir)
        shutil.rmtree(old)
    else:
        os.replace(staging, out_dir)


def _write_provenance(root: Path, raw_dir: Path, kept: list[Path], counts: dict[str, int], task: str, seeds: list[int], sources: list[str],
                      control_dt_s: float, mistakes: dict[str, list[list[int]]]) -> None:  # fmt: skip
    """meta/vihateleop_source.json: which raw episodes made the dataset (relative names only), the
    control period, the task's point-cloud crop box (what the policy's clouds span) and, where
    the operators made mistakes, their steps (`operator_mistakes`: dataset episode index ->
    [first, last] frame spans, `operators.mistakes`)."""
    env = task_class(task)
    record = {"task": task, "raw_folder": raw_dir.name, "episodes": [p.name for p in kept], "seeds": seeds,
              "sources": sorted(set(sources)), "skipped": counts, "control_dt_s": control_dt_s,
              "crop_min_m": list(env.crop_min_m), "crop_max_m": list(env.crop_max_m)}  # fmt: skip
    if mistakes:  # absent without: a dataset converted again from the same episodes keeps its fingerprint
        record["operator_mistakes"] = mistakes
    (root / PROVENANCE_FILE).write_text(json.dumps(record, indent=2))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="vihateleop-convert", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("raw_dir", nargs="?", type=Path, help="folder of raw episode files")
    parser.add_argument("out_dir", nargs="?", type=Path, help="where the LeRobot dataset goes")
    parser.add_argument("--check", type=Path, metavar="DIR", help="validate an existing LeRobot dataset and exit")
    parser.add_argument("--repo-id", help="dataset repo id (default local/<out_dir name>)")
    parser.add_argument("--only-success", action="store_true", help="leave out failed episodes")
    parser.add_argument("--with-images", action="store_true", help="include the front camera images (if recorded)")
    parser.add_argument("--skip-bad", action="store_true", help="skip corrupt or inconsistent episodes with a warning")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing dataset at out_dir")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        require("dataset", "vihateleop-convert")
    except MissingExtraError as err:
        print(f"vihateleop-convert: {err}", file=sys.stderr)
        return 2
    if args.check:
        report = check(args.check)
        print(json.dumps(report, indent=2))
        return 0 if report["ok"] else 1
    if args.raw_dir is None or args.out_dir is None:
        parser.error("give RAW_DIR and OUT_DIR, or --check DIR")
    try:
        summary = convert(
            args.raw_dir, args.out_dir, repo_id=args.repo_id, only_success=args.only_success,
            with_images=args.with_images, skip_bad=args.skip_bad, overwrite=args.overwrite,
        )  # fmt: skip
    except ConversionError as err:
        print(f"vihateleop-convert: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # an output folder that cannot be created or written
        print(f"vihateleop-convert: cannot write {args.out_dir}: {err.strerror or err}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
