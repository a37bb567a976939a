"""Env steps per second per task, with the default observations, in one process and 2 async envs.

    python benchmarks/bench_envs.py [--steps 100] [--tasks PegInHole CubeStack ...]

The robot holds its home posture (idle steps: the objects rest, no grasp). Each task prints the
step rate of `env.step`, of raw physics (25 mj_step calls) on the same model, their ratio
(env step / physics), and the aggregate rate of two envs in `AsyncVectorEnv`.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import mujoco
import numpy as np

import vihateleop_envs


def measure(task: str, steps: int) -> dict:
    env = gym.make(vihateleop_envs.env_id(task)).unwrapped
    env.reset(seed=0)
    home = env.home_targets()
    for _ in range(5):
        env.step(home)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(home)
    env_s = (time.perf_counter() - t0) / steps
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(env.model, env.data, nstep=env.n_substeps)
    physics_s = (time.perf_counter() - t0) / steps
    env.close()

    envs = gym.make_vec(vihateleop_envs.env_id(task), num_envs=2, vectorization_mode="async",
                        vector_kwargs={"context": "spawn"})
    envs.reset(seed=[0, 1])
    actions = np.stack([home, home])
    envs.step(actions)
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(actions)
    async_rate = 2 * steps / (time.perf_counter() - t0)
    envs.close()
    return {
        "task": task,
        "env_steps_per_s": round(1 / env_s, 1),
        "physics_steps_per_s": round(1 / physics_s, 1),
        "env_over_physics": round(env_s / physics_s, 2),
        "async2_steps_per_s": round(async_rate, 1),
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--tasks", nargs="*", default=sorted(vihateleop_envs.TASKS))
    args = parser.parse_args()
    rows = [measure(task, args.steps) for task in args.tasks]
    print(json.dumps(rows, indent=2))
    print("| task | env steps/s | physics steps/s | env / physics | 2 async envs, steps/s |")
    print("| --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['task']} | {r['env_steps_per_s']} | {r['physics_steps_per_s']} | {r['env_over_physics']} | {r['async2_steps_per_s']} |")
