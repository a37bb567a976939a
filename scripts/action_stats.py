"""How regular are a dataset's demonstrations? A Markdown table, one row per LeRobot dataset.

    .venv/bin/python scripts/action_stats.py datasets/lerobot/PegInHole_expert datasets/lerobot/PegInHole_operator

Columns: episodes; frames; episode length in seconds (mean, sd, min-max); the high-frequency part
of the action targets, i.e. the RMS per joint of `action - lowpass_actions(action, cutoff)` in
mrad, for the 7 arm and the 16 hand joints (tremor, tracker noise, IK and retargeting jitter that
no observation predicts); and the RMS per joint of the frame-to-frame step in mrad (the motion
the policy has to reproduce).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from vihateleop_policy.data import WindowDataset, WindowSpec, lowpass_actions

ARM_JOINTS = 7


def row(root: Path, cutoff_hz: float) -> str:
    data = WindowDataset(root, WindowSpec(n_obs_steps=1, horizon=1, observation_keys=("observation.state",)))
    action, episode = data.arrays["action"].astype(np.float64), data.arrays["episode_index"]
    lengths_s = np.bincount(episode)[np.unique(episode)] / data.fps
    residual = action - lowpass_actions(action, episode, data.fps, cutoff_hz)
    same = episode[1:] == episode[:-1]
    step = np.diff(action, axis=0)[same]

    def mrad(x: np.ndarray) -> str:
        return f"{1e3 * np.sqrt(np.mean(x**2)):.2f}"

    return (
        f"| {root.name} | {len(lengths_s)} | {len(episode)} | {lengths_s.mean():.1f} ± {lengths_s.std():.1f} "
        f"({lengths_s.min():.1f}-{lengths_s.max():.1f}) | {mrad(residual[:, :ARM_JOINTS])} | {mrad(residual[:, ARM_JOINTS:])} "
        f"| {mrad(step[:, :ARM_JOINTS])} | {mrad(step[:, ARM_JOINTS:])} |"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("datasets", nargs="+", type=Path, help="LeRobot dataset folders")
    parser.add_argument("--cutoff-hz", type=float, default=3.0, help="split between deliberate motion and noise")
    args = parser.parse_args(argv)
    print(f"| Dataset | Episodes | Frames | Length [s] | Arm > {args.cutoff_hz:g} Hz [mrad] | Hand > {args.cutoff_hz:g} Hz [mrad] "
          "| Arm step [mrad] | Hand step [mrad] |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for root in args.datasets:
        print(row(root, args.cutoff_hz))
    return 0


if __name__ == "__main__":
    sys.exit(main())
