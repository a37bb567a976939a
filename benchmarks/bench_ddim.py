"""DDIM steps at inference: chunk latency and evaluation throughput, few steps against 10.

    python benchmarks/bench_ddim.py --policy runs/peg_vt [--steps 2 10] [--episodes 4] [--workers 2]

For each number of DDIM steps: the latency of one fresh action chunk (the traced, frozen U-Net,
batch 1, median of 50 on real observations of the policy's task) and episodes/min over the same
`--episodes` episodes (seeds 5000..., run to their end as in a report), with their successes.
Prints the ratios of the first setting against the last (default 2 against 10).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from vihateleop_policy.evaluation import resolve
from vihateleop_policy.rollout import PolicyRunner, RolloutSettings, run_episodes


def chunk_latency_ms(checkpoint: Path, task: str, steps: int, repeats: int = 50) -> float:
    import gymnasium as gym

    import vihateleop_envs

    runner = PolicyRunner(checkpoint, 1, settings=RolloutSettings(inference_steps=steps))
    env = gym.make(vihateleop_envs.env_id(task), include_privileged_state=runner.policy.config.privileged_state)
    obs, _ = env.reset(seed=5000)
    batch = {k: np.asarray(v)[None] for k, v in obs.items()}
    times = []
    for _ in range(repeats):
        runner.reset([5000])  # empty queues: every call samples a new chunk
        start = time.perf_counter()
        runner.act(batch)
        times.append(time.perf_counter() - start)
    env.close()
    return float(np.median(times) * 1e3)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", required=True, help="run folder or checkpoint")
    parser.add_argument("--task")
    parser.add_argument("--steps", type=int, nargs="+", default=[2, 10])
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    checkpoint, config = resolve(args.policy)
    task = args.task or config["task"]
    rows = {}
    for steps in args.steps:
        latency = chunk_latency_ms(checkpoint, task, steps)
        start = time.perf_counter()
        results = run_episodes(checkpoint, task, args.episodes, seed=5000, workers=args.workers, progress=False,
                               settings=RolloutSettings(inference_steps=steps))  # fmt: skip
        minutes = (time.perf_counter() - start) / 60
        rows[steps] = {"chunk_ms": round(latency, 2), "episodes_per_min": round(args.episodes / minutes, 2),
                       "successes": sum(r.success for r in results), "episodes": args.episodes}  # fmt: skip
        print(f"DDIM {steps:3d} steps: chunk {latency:6.1f} ms, {rows[steps]['episodes_per_min']:5.2f} episodes/min, "
              f"{rows[steps]['successes']}/{args.episodes} succeed")  # fmt: skip
    first, last = rows[args.steps[0]], rows[args.steps[-1]]
    ratios = {"chunk_latency": round(first["chunk_ms"] / last["chunk_ms"], 3),
              "episodes_per_min": round(first["episodes_per_min"] / last["episodes_per_min"], 3)}  # fmt: skip
    print(f"{args.steps[0]} vs {args.steps[-1]} steps: chunk latency x{ratios['chunk_latency']}, episodes/min x{ratios['episodes_per_min']}")
    print(json.dumps({"policy": args.policy, "task": task, "rows": rows, "ratios": ratios}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
