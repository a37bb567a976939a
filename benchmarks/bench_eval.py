"""Evaluation throughput: episodes per minute with 1 and 2 worker processes.

    python benchmarks/bench_eval.py --policy runs/PegInHole_visual_tactile [--task PegInHole] [--episodes 4]

Episodes run to their end as they would in a report (a failing policy runs to the time limit,
the slow case). Prints episodes/min and episode steps/s for each worker count and the speed-ups
of 2 over 1; the steps ratio is the fair one, since the two batch sizes round differently and the
same seeds can then give episodes of other lengths (`vihateleop_policy/rollout.py`).
"""

from __future__ import annotations

import argparse
import json
import time

from vihateleop_policy.evaluation import resolve
from vihateleop_policy.rollout import run_episodes


def measure(policy: str, task: str | None, episodes: int) -> dict:
    checkpoint, config = resolve(policy)
    task = task or config["task"]
    rates = {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        results = run_episodes(checkpoint, task, episodes, seed=5000, workers=workers, progress=False)
        minutes = (time.perf_counter() - t0) / 60
        steps = sum(r.n_steps for r in results)
        rates[workers] = {"episodes_per_min": round(episodes / minutes, 2), "mean_steps": steps / episodes,
                          "episode_steps_per_s": round(steps / (60 * minutes), 1)}  # fmt: skip
    return {"policy": policy, "task": task, "episodes": episodes, "workers": rates,
            "speedup_2_over_1": round(rates[2]["episodes_per_min"] / rates[1]["episodes_per_min"], 2),
            "step_speedup_2_over_1": round(rates[2]["episode_steps_per_s"] / rates[1]["episode_steps_per_s"], 2)}  # fmt: skip


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", required=True)
    parser.add_argument("--task")
    parser.add_argument("--episodes", type=int, default=4)
    args = parser.parse_args()
    print(json.dumps(measure(args.policy, args.task, args.episodes), indent=2))
