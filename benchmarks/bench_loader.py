"""Training-window throughput: the in-memory loader against LeRobotDataset's delta_timestamps reads.

    python benchmarks/bench_loader.py DATASET_DIR [--seconds 20]

Both read the same windows (2 observation steps of state, point cloud and tactile points; 16
actions) from the same LeRobot dataset; prints samples per second of each and their ratio
(target >= 100x).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from vihateleop_policy.data import WindowDataset, WindowSpec


def measure(root: str, seconds: float) -> dict:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    spec = WindowSpec()
    t0 = time.perf_counter()
    fast = WindowDataset(root, spec)
    load_s = time.perf_counter() - t0
    reference = LeRobotDataset("local/bench", root=root, delta_timestamps=spec.delta_timestamps(fast.fps), video_backend="pyav")
    rng = np.random.default_rng(0)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds / 2:
        reference[int(rng.integers(len(fast)))]
        n += 1
    lerobot_rate = n / (time.perf_counter() - t0)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds / 2:
        fast.batch(rng.integers(len(fast), size=64))
        n += 64
    fast_rate = n / (time.perf_counter() - t0)
    return {
        "dataset": root,
        "frames": len(fast),
        "load_s": round(load_s, 2),
        "lerobot_samples_per_s": round(lerobot_rate, 1),
        "in_memory_samples_per_s": round(fast_rate, 1),
        "ratio": round(fast_rate / lerobot_rate, 1),
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dataset")
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    print(json.dumps(measure(args.dataset, args.seconds), indent=2))
