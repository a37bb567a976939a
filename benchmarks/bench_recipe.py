"""Learning per CPU-second: training time to a fixed held-out open-loop error, one recipe against another.

    python benchmarks/bench_recipe.py --dataset datasets/lerobot/PegInHole_operator \\
        [--recipes configs/policy/experiments/cpu-small-v0.yaml configs/policy/cpu-small.yaml] [--target-mrad 8] \\
        [--max-steps 3000] [--every 250] [--holdout-episodes 5]

Each recipe trains from the same seed on all but the last `--holdout-episodes` episodes; every
`--every` steps the EMA policy's open-loop arm error on the held-out episodes is measured
(`vihateleop_policy/validation.py`, not timed). Reported per recipe: training seconds (one torch
thread) until the error first falls below `--target-mrad`, the error curve, and the ratio of the
first recipe's time to the others'. Both recipes run in this one process, one after the other, so
the ratio compares them on the same machine under the same load.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

from vihateleop_policy.training import Trainer, TrainConfig, load_run_config


def time_to_target(dataset: str, recipe: str, target_mrad: float, max_steps: int, every: int, holdout: int, modality: str) -> dict:
    policy, train = load_run_config(recipe)
    config = dataclasses.replace(TrainConfig(), **train, steps=max_steps, epochs=None, holdout_episodes=holdout, num_threads=1,
                                 checkpoint_every=max_steps)  # fmt: skip
    with tempfile.TemporaryDirectory() as out:
        trainer = Trainer(dataset, Path(out) / "run", modality, policy, config, "cpu")
        trained_s, curve, reached = 0.0, [], None
        while trainer.step < max_steps:
            start = time.perf_counter()
            for _ in range(every):
                trainer.train_step()
            trained_s += time.perf_counter() - start
            row = trainer.validate()
            curve.append({"step": trainer.step, "train_s": round(trained_s, 1), "arm_mrad": round(row["arm_mrad"], 3)})
            print(f"{Path(recipe).name}: step {trainer.step}, {trained_s:.0f} s, held-out arm error {row['arm_mrad']:.2f} mrad "
                  f"(holding still {row['arm_hold_still_mrad']:.2f})", flush=True)  # fmt: skip
            if row["arm_mrad"] <= target_mrad:
                reached = {"step": trainer.step, "train_s": round(trained_s, 1)}
                break
    return {"recipe": recipe, "reached": reached, "curve": curve, "hold_still_mrad": row["arm_hold_still_mrad"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--recipes", nargs="+", default=["configs/policy/experiments/cpu-small-v0.yaml", "configs/policy/cpu-small.yaml"])
    parser.add_argument("--modality", default="visual_tactile")
    parser.add_argument("--target-mrad", type=float, default=8.0)
    parser.add_argument("--max-steps", type=int, default=3000)
    parser.add_argument("--every", type=int, default=250)
    parser.add_argument("--holdout-episodes", type=int, default=5)
    args = parser.parse_args()
    rows = [time_to_target(args.dataset, r, args.target_mrad, args.max_steps, args.every, args.holdout_episodes, args.modality)
            for r in args.recipes]  # fmt: skip
    base = rows[0]["reached"]
    for row in rows:
        reached = row["reached"]
        label = f"{reached['train_s']:.0f} s (step {reached['step']})" if reached else f"not within {args.max_steps} steps"
        ratio = f", x{base['train_s'] / reached['train_s']:.2f} faster than {Path(rows[0]['recipe']).name}" if base and reached else ""
        print(f"{Path(row['recipe']).name}: {args.target_mrad} mrad after {label}{ratio}")
    print(json.dumps({"dataset": args.dataset, "target_mrad": args.target_mrad, "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
