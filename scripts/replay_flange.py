"""Replay recorded demonstrations in closed loop, once with their joint targets and once through the
flange action space: does acting in flange poses, decoded by the teleoperation's IK, lose anything?

    python scripts/replay_flange.py datasets/raw/CubeStack_operator_haptics_150 [--episodes 10] [--json out.json]

For each of the first successful episodes: reset its env with the episode's seed, step the
recorded joint targets (the baseline; the simulation is deterministic, so it should succeed as
the demonstration did), then reset again and step the same targets read as flange actions
(`FlangeKinematics.actions`) and decoded step by step from the robot's observed joints
(`FlangeActionDecoder`), as a flange-space policy's rollout would. Prints per episode both
outcomes and the decoded run's largest arm-joint difference from the recorded targets; with
`--json` writes them and the totals.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def replay(env, seed: int, actions: np.ndarray, decoder=None, kinematics=None) -> tuple[bool, np.ndarray]:
    """Success of stepping `actions` from the episode's start, and the joint targets sent."""
    obs, _ = env.reset(seed=seed)
    flange = kinematics.actions(actions) if decoder is not None else None
    if decoder is not None:
        decoder.reset()
    sent, success = [], False
    for t in range(len(actions)):
        target = actions[t] if decoder is None else decoder.decode(flange[t : t + 1], obs["agent_pos"][None])[0]
        sent.append(target)
        obs, _, terminated, truncated, info = env.step(target.astype(np.float32))
        success = success or bool(info.get("is_success", False))
        if terminated or truncated:
            break
    return success, np.asarray(sent)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("raw", type=Path)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    import gymnasium as gym

    import vihateleop_envs  # noqa: F401  (registers the envs)
    from vihateleop_envs.demos.format import list_episodes, read_episode
    from vihateleop_envs.files import write_text_atomic
    from vihateleop_policy.action_space import FlangeActionDecoder, FlangeKinematics

    kinematics, decoder = FlangeKinematics(), FlangeActionDecoder(1)
    rows, env, task = [], None, None
    for path in list_episodes(args.raw):
        if len(rows) == args.episodes:
            break
        episode = read_episode(path)
        if not episode.success:
            continue
        if env is None:
            task = episode.meta["task"]
            env = gym.make(episode.meta["env_id"], **episode.meta["env_kwargs"])
        seed, actions = int(episode.meta["seed"]), episode.arrays["action"].astype(np.float64)
        joints_ok, _ = replay(env, seed, actions)
        flange_ok, sent = replay(env, seed, actions, decoder, kinematics)
        n = len(sent)
        row = {"episode": path.name, "seed": seed, "steps": len(actions), "joint_replay_success": joints_ok,
               "flange_replay_success": flange_ok, "ik_failures": int(decoder.ik_failures[0]),
               "max_arm_joint_difference_mrad": round(float(np.abs(sent[:, :7] - actions[:n, :7]).max()) * 1e3, 2)}  # fmt: skip
        rows.append(row)
        print(json.dumps(row), flush=True)
    if env is not None:
        env.close()
    totals = {"task": task, "episodes": len(rows), "joint_replay_successes": sum(r["joint_replay_success"] for r in rows),
              "flange_replay_successes": sum(r["flange_replay_success"] for r in rows)}  # fmt: skip
    print(json.dumps(totals))
    if args.json:
        write_text_atomic(args.json, json.dumps({"command": f"python scripts/replay_flange.py {args.raw} --episodes {args.episodes}",
                                                 **totals, "rows": rows}, indent=2) + "\n")  # fmt: skip


if __name__ == "__main__":
    main()
