"""Evaluation throughput: episodes per minute, local backend with 1 and 2 workers, Ray with 2 CPUs.

    python benchmarks/bench_eval.py --policy results/benchmark/PegInHole_operator/policies/vision_s0 \\
        [--task PegInHole] [--episodes 4] [--no-ray] [--cores-per-machine 16]

Episodes run to their end as they would in a report (a failing policy runs to the time limit,
the slow case), on the same seeds for every backend. Prints episodes/min and episode steps/s for
each, their ratios to one local worker (the steps ratio is the fair one: the batch sizes round
differently, so the same seeds can give episodes of other lengths; `vihateleop_policy/rollout.py`),
and an estimate of a 600-episode table (3 tasks x 2 modalities x 100) on N Ray machines: the
measured cost of one episode on one core, divided by the cores, times the measured parallel
efficiency of the Ray run here (its speed-up over one worker / its CPUs). The Ray time includes
starting the private Ray instance (seconds), which a long-lived cluster pays once.
"""

from __future__ import annotations

import argparse
import json
import time

from vihateleop_policy.evaluation import resolve
from vihateleop_policy.rollout import run_episodes

TABLE_EPISODES = 600


def _rate(checkpoint, task: str, episodes: int, workers: int, backend: str) -> dict:
    t0 = time.perf_counter()
    results = run_episodes(checkpoint, task, episodes, seed=5000, workers=workers, progress=False, backend=backend)
    minutes = (time.perf_counter() - t0) / 60
    steps = sum(r.n_steps for r in results)
    return {"episodes_per_min": round(episodes / minutes, 2), "mean_steps": steps / episodes,
            "episode_steps_per_s": round(steps / (60 * minutes), 1)}  # fmt: skip


def measure(policy: str, task: str | None, episodes: int, ray: bool, cores_per_machine: int) -> dict:
    checkpoint, config = resolve(policy)
    task = task or config["task"]
    rates = {"local_1": _rate(checkpoint, task, episodes, 1, "local"), "local_2": _rate(checkpoint, task, episodes, 2, "local")}
    if ray:
        rates["ray_2"] = _rate(checkpoint, task, episodes, 2, "ray")
    one = rates["local_1"]
    result = {"policy": policy, "task": task, "episodes": episodes, "backends": rates,
              "step_speedup_over_local_1": {k: round(r["episode_steps_per_s"] / one["episode_steps_per_s"], 2) for k, r in rates.items()}}  # fmt: skip
    if ray:
        efficiency = result["step_speedup_over_local_1"]["ray_2"] / 2
        core_minutes_per_episode = one["mean_steps"] / one["episode_steps_per_s"] / 60
        result["table_estimate"] = {
            "episodes": TABLE_EPISODES, "core_minutes_per_episode": round(core_minutes_per_episode, 3),
            "parallel_efficiency": round(efficiency, 2), "cores_per_machine": cores_per_machine,
            "minutes_on_machines": {n: round(TABLE_EPISODES * core_minutes_per_episode / (n * cores_per_machine * efficiency), 1)
                                    for n in (1, 4, 16)},
        }  # fmt: skip
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", required=True)
    parser.add_argument("--task")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--no-ray", action="store_true", help="skip the Ray backend")
    parser.add_argument("--cores-per-machine", type=int, default=16, help="for the cluster estimate")
    args = parser.parse_args()
    print(json.dumps(measure(args.policy, args.task, args.episodes, not args.no_ray, args.cores_per_machine), indent=2))
