"""How many of the policy's cloud points fall on each object: the camera's budget per object.

    .venv/bin/python scripts/object_points.py datasets/lerobot/CubeStack_operator_150 [--points 128 256 512]
        [--every 97] [--half-size-mm 30] [--json out.json]

The policy encodes the first `num_visual_points` points of each recorded cloud (a farthest-point
sample, `vihateleop_envs.sensors.point_cloud`). For every `--every`-th frame this counts the
points among the first n that lie within an axis-aligned box of `--half-size-mm` around each
object's recorded centre (`observation.environment_state`, the env's privileged state; base
frame, the cloud's frame), and prints the median count per object and the fraction of frames
with none, for each n. Objects are the task's `privileged_bodies`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from vihateleop_envs.demos.dataset_check import PROVENANCE_FILE, dataset_provenance
from vihateleop_envs.tasks import privileged_layout
from vihateleop_policy.configuration_vitac import ENV_STATE, POINT_CLOUD
from vihateleop_policy.data import WindowDataset, WindowSpec
from vihateleop_policy.report import write_json


def object_points(dataset: Path, points: list[int], every: int = 97, half_size_m: float = 0.03) -> dict:
    from vihateleop_envs.tasks import task_class

    info = json.loads((dataset / "meta" / "info.json").read_text())
    task = dataset_provenance(dataset).get("task")
    if task is None:
        raise SystemExit(f"{dataset} does not say which task it holds (no task in its {PROVENANCE_FILE})")
    if ENV_STATE not in info["features"]:
        raise SystemExit(f"{dataset} has no {ENV_STATE} (the objects' poses); collect it with the privileged state recorded")
    data = WindowDataset(dataset, WindowSpec(n_obs_steps=1, horizon=1, observation_keys=(POINT_CLOUD, ENV_STATE)))
    frames = np.arange(0, len(data.arrays[POINT_CLOUD]), every)
    cloud, env_state = data.arrays[POINT_CLOUD][frames], data.arrays[ENV_STATE][frames]
    bodies = list(task_class(task).privileged_bodies)
    centres = np.stack([env_state[:, privileged_layout(task, body)[0]] for body in bodies], axis=1)  # (frames, bodies, 3)
    result = {"dataset": str(dataset), "task": task, "frames": len(frames), "half_size_mm": 1000 * half_size_m, "points": {}}
    for n in points:
        inside = np.abs(cloud[:, None, :n] - centres[:, :, None]).max(axis=-1) < half_size_m  # (frames, bodies, n)
        counts = inside.sum(axis=-1)
        result["points"][n] = {body: {"median": float(np.median(counts[:, j])), "frames_with_none": float((counts[:, j] == 0).mean())}
                               for j, body in enumerate(bodies)}  # fmt: skip
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dataset", type=Path)
    parser.add_argument("--points", type=int, nargs="+", default=[128, 256, 512])
    parser.add_argument("--every", type=int, default=97, help="every k-th frame")
    parser.add_argument("--half-size-mm", type=float, default=30.0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    result = object_points(args.dataset, args.points, args.every, args.half_size_mm / 1000)
    for n, per_body in result["points"].items():
        print(f"first {n} points: " + ", ".join(f"{b} {v['median']:g} (none in {100 * v['frames_with_none']:.0f}%)" for b, v in per_body.items()))
    if args.json:
        write_json(args.json, result)


if __name__ == "__main__":
    main()
