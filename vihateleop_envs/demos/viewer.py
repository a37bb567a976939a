"""`vihateleop-view`: look at one episode of a converted dataset in the Rerun viewer.

    vihateleop-view datasets/lerobot/PegInHole_operator --episode 3              # opens the viewer
    vihateleop-view datasets/lerobot/PegInHole_operator --episode 3 --save ep3.rrd   # headless: a file

What is logged, on the `frame` timeline (seconds on `time`), in the robot base frame (metres):
- `world/point_cloud`: the camera cloud, in its recorded colours (grey for a dataset recorded
  without them); `world/tactile_points`: the taxels, coloured by
  deformation (inferno, 0 to `--full-scale-mm`), a little larger than the cloud's points;
- `tactile/<pad>`: each pad's deformation map as an image (same colours);
- `joints/<name>/state` and `joints/<name>/action`: joint position and target (rad), one plot per
  joint with both lines;
- `haptics/<finger>`: the vibration duty sent to the operator (teleoperated demos only).

Open a saved file with `rerun ep3.rrd` (the viewer ships with `rerun-sdk`). Needs the `viewer`
extra (`pip install "vihateleop-sim[viewer]"`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from vihateleop_envs.errors import MissingExtraError
from vihateleop_envs.extras import require

PAD_NAMES = ("thumb", "index", "middle")
FINGERS = ("thumb", "index", "middle")


def _colours(deformation_mm: np.ndarray, full_scale_mm: float) -> np.ndarray:
    """uint8 RGB of each deformation value (inferno colour map over [0, full scale])."""
    from matplotlib import colormaps

    return (colormaps["inferno"](np.clip(deformation_mm / full_scale_mm, 0, 1))[..., :3] * 255).astype(np.uint8)


def load_episode(root: str | Path, episode: int) -> tuple[dict[str, np.ndarray], dict, float]:
    """(columns of the episode as NumPy arrays, the feature spec, fps) of a LeRobot dataset."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from vihateleop_envs.demos.dataset_check import local_file_problems

    root = Path(root)
    problems = local_file_problems(root)
    if problems:
        raise FileNotFoundError("; ".join(problems))
    total = json.loads((root / "meta" / "info.json").read_text())["total_episodes"]
    if not 0 <= episode < total:
        raise ValueError(f"{root} has episodes 0-{total - 1}, not {episode}")
    dataset = LeRobotDataset(f"local/{root.name}", root=root, episodes=[episode], video_backend="pyav")
    numeric = [k for k, f in dataset.meta.features.items() if f["dtype"] not in ("image", "video", "string")]
    columns = dataset.hf_dataset.with_format("numpy", columns=numeric)[:]
    rows = columns["episode_index"] == episode
    return {k: np.asarray(v)[rows] for k, v in columns.items()}, dataset.meta.features, float(dataset.meta.fps)


def log_episode(columns: dict[str, np.ndarray], features: dict, fps: float, full_scale_mm: float = 2.5) -> int:
    """Log an episode's frames to the current Rerun recording; returns the number of frames."""
    import rerun as rr

    names = features["observation.state"]["names"]
    grid = tuple(features["observation.tactile"]["shape"]) if "observation.tactile" in columns else None
    pads = [f"{side}_{pad}" for side in ("right", "left") for pad in PAD_NAMES][: grid[0] if grid else 0]
    for t, frame_index in enumerate(columns["frame_index"]):
        rr.set_time("frame", sequence=int(frame_index))
        rr.set_time("time", duration=float(frame_index) / fps)
        cloud_rgb = columns["observation.point_cloud_rgb"][t] if "observation.point_cloud_rgb" in columns else [0.59, 0.63, 0.69]
        rr.log("world/point_cloud", rr.Points3D(columns["observation.point_cloud"][t], colors=cloud_rgb, radii=0.002))
        if "observation.tactile_points" in columns:
            taxels = columns["observation.tactile_points"][t]
            rr.log("world/tactile_points", rr.Points3D(taxels[:, :3], colors=_colours(taxels[:, 3], full_scale_mm), radii=0.0012))
        if grid:
            for p, pad in enumerate(pads):
                rr.log(f"tactile/{pad}", rr.Image(_colours(columns["observation.tactile"][t][p], full_scale_mm)))
        for j, name in enumerate(names):
            rr.log(f"joints/{name}/state", rr.Scalars(float(columns["observation.state"][t][j])))
            rr.log(f"joints/{name}/action", rr.Scalars(float(columns["action"][t][j])))
        if "haptics.duty" in columns:
            for arm, side in enumerate(("right", "left")[: columns["haptics.duty"].shape[1]]):
                for f, finger in enumerate(FINGERS):
                    rr.log(f"haptics/{side}_{finger}", rr.Scalars(float(columns["haptics.duty"][t][arm][f])))
    return len(columns["frame_index"])


def view(root: str | Path, episode: int, save: str | Path | None = None, full_scale_mm: float = 2.5) -> int:
    """Log one episode into a new recording, saved to `save` or streamed to a spawned viewer."""
    import rerun as rr

    columns, features, fps = load_episode(root, episode)
    rr.init(f"vihateleop/{Path(root).name}/episode_{episode}", spawn=save is None)
    if save is not None:
        rr.save(str(save))
    frames = log_episode(columns, features, fps, full_scale_mm)
    rr.disconnect()
    return frames


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="vihateleop-view", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dataset", help="a LeRobot dataset folder (vihateleop-convert output)")
    parser.add_argument("--episode", type=int, default=0)
    parser.add_argument("--save", help="write a .rrd file instead of opening the viewer (machines without a display)")
    parser.add_argument("--full-scale-mm", type=float, default=2.5, help="deformation at the top of the colour map")
    args = parser.parse_args(argv)
    try:
        require("viewer", "vihateleop-view")
    except MissingExtraError as err:
        print(f"vihateleop-view: {err}", file=sys.stderr)
        return 2
    try:
        frames = view(args.dataset, args.episode, args.save, args.full_scale_mm)
    except (FileNotFoundError, ValueError) as err:
        print(f"vihateleop-view: {err}", file=sys.stderr)
        return 2
    print(f"episode {args.episode}: {frames} frames" + (f" written to {args.save}" if args.save else " sent to the viewer"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
