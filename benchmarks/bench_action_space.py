"""What acting in the flange space costs at rollout: decoding a flange action through the
teleoperation's IK, per control step, against one env step.

    python benchmarks/bench_action_space.py [--steps 400] [--task PegInHole]

A smooth arm trajectory (home plus slow sinusoids of 0.2 rad on every joint, 20 Hz) is read as
flange actions (`FlangeKinematics.actions`) and decoded step by step by `FlangeActionDecoder`, as
a rollout does (IK warm-started from the last command); the same joint targets drive the env for
the baseline. Prints one JSON object: median and p95 decode time, the median env step, their
ratio, and the decoded flange's largest position error. Target: decoding < 10% of an env step.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--task", default="PegInHole")
    args = parser.parse_args()

    import gymnasium as gym

    import vihateleop_envs
    from vihateleop_envs.scene import arm_home_rad
    from vihateleop_policy.action_space import FlangeActionDecoder, FlangeKinematics

    env = gym.make(vihateleop_envs.env_id(args.task))
    env.reset(seed=0)
    hand = env.unwrapped.home_targets()[7:]
    t_s = np.arange(args.steps) / 20.0
    phases = np.linspace(0.0, np.pi, 7)
    arm = arm_home_rad("right") + 0.2 * np.sin(2 * np.pi * 0.1 * t_s[:, None] + phases)
    joints = np.concatenate([arm, np.repeat(hand[None], args.steps, axis=0)], axis=1)
    kinematics = FlangeKinematics()
    flange = kinematics.actions(joints)
    decoder = FlangeActionDecoder(1)
    decode_s, decoded = np.empty(args.steps), np.empty_like(joints)
    state = joints[:1]
    for k in range(args.steps):
        t0 = time.perf_counter()
        decoded[k] = decoder.decode(flange[k : k + 1], state)[0]
        decode_s[k] = time.perf_counter() - t0
    step_s = np.empty(args.steps)
    for k in range(args.steps):
        t0 = time.perf_counter()
        env.step(joints[k])
        step_s[k] = time.perf_counter() - t0
    env.close()
    error_m = np.linalg.norm(kinematics.poses(decoded[:, :7])[:, :3] - flange[:, :3], axis=1)
    print(json.dumps({
        "bench": "flange_decode", "task": args.task, "steps": args.steps,
        "decode_median_ms": round(float(np.median(decode_s)) * 1e3, 3), "decode_p95_ms": round(float(np.percentile(decode_s, 95)) * 1e3, 3),
        "env_step_median_ms": round(float(np.median(step_s)) * 1e3, 3),
        "decode_per_env_step": round(float(np.median(decode_s) / np.median(step_s)), 4),
        "max_position_error_mm": round(float(error_m.max()) * 1e3, 3), "ik_failures": int(decoder.ik_failures[0]),
    }))  # fmt: skip


if __name__ == "__main__":
    main()
