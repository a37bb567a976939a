"""How a CubeStack policy's placings fail: which cube it lifts, where it sets the blue cube down.

    python scripts/cube_failures.py POLICY [--episodes 20] [--seed 5000] [--blend-steps 4] [--json out.json]
    python scripts/cube_failures.py --demos datasets/lerobot/CubeStack_operator_150

Rolls the policy out (batch of one, as `evaluate.py --workers 1` does) on seeds `seed ..` with the
ground-truth poses recorded (the env's privileged state; the policy does not see it) and
classifies each episode by what happened to the blue cube, the first to place:

- `wrong_cube`: the first cube lifted 2 cm was not blue;
- `never_lifted`: blue never rose 2 cm;
- `set_on_red`: blue ended on red within the task's 8 mm (its `stacked` term);
- `off_target`: blue came to rest lifted off the table (on red's edge, tilted) or on the table,
  more than 8 mm from red's axis: `blue_final_offset_mm` says how far;
- `still_held`: blue still in the hand at the end.

Also per episode: the closest blue came to red's axis while within 1 cm of its stacked height
(`closest_low_mm`: a descent that missed), and the seconds blue spent over red (within 3 cm of
its axis) more than 1 cm above its stacked height (`hover_s`: hovering without setting down),
and the median horizontal offset of blue's centre from the pinch point while it is carried
(`in_hand_offset_mm`: how far off centre the policy took hold). `--demos DATASET` prints the
same offset for the demonstrations of a LeRobot dataset recorded with the ground truth
(`observation.environment_state`): the per-episode medians' quartiles.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

CUBE_M = 0.05
LIFT_M = 0.02
HELD_M = 0.04
"""A cube whose centre is this close to the pinch point is in the hand."""


def positions(states: np.ndarray) -> dict[str, np.ndarray]:
    """The pinch point and the three cubes' centres (T, 3) from CubeStack privileged states."""
    from vihateleop_policy.probe import privileged_layout

    out = {"pinch": states[:, 0:3]}
    for name in ("red", "blue", "yellow"):
        out[name] = states[:, privileged_layout("CubeStack", f"{name}_cube")[0]]
    return out


def carried(pinch: np.ndarray, cube: np.ndarray) -> np.ndarray:
    """Frames in which the cube is in the hand and lifted 2 cm off the table."""
    return (np.linalg.norm(pinch - cube, axis=1) < HELD_M) & (cube[:, 2] > CUBE_M / 2 + LIFT_M)


def in_hand_offset_mm(pinch: np.ndarray, cube: np.ndarray, frames: np.ndarray) -> float:
    """Median horizontal offset (mm) of the cube's centre from the pinch point over `frames`."""
    return float(np.median(np.linalg.norm((cube - pinch)[frames, :2], axis=1))) * 1e3


def classify(states: np.ndarray, dt_s: float) -> dict:
    """One episode's privileged states (T, K): its blue cube's fate (module docstring)."""
    p = positions(states)
    pinch, red, blue = p["pinch"], p["red"], p["blue"]
    lifted = {name: np.flatnonzero(p[name][:, 2] > CUBE_M / 2 + LIFT_M) for name in ("red", "blue", "yellow")}
    first = min((idx[0], name) for name, idx in lifted.items() if len(idx)) if any(len(i) for i in lifted.values()) else None
    offset = np.linalg.norm(blue[:, :2] - red[:, :2], axis=1)
    height = blue[:, 2] - (red[:, 2] + CUBE_M)  # blue's centre above its stacked height
    low = np.abs(height) < 0.01
    in_hand = np.linalg.norm(pinch - blue, axis=1) < HELD_M
    held = carried(pinch, blue)
    final_offset = float(offset[-1])
    if first is not None and first[1] != "blue":
        outcome = "wrong_cube"
    elif not len(lifted["blue"]):
        outcome = "never_lifted"
    elif in_hand[-1]:
        outcome = "still_held"
    elif final_offset < 0.008 and abs(height[-1]) < 0.005:
        outcome = "set_on_red"
    else:
        outcome = "off_target"
    return {
        "outcome": outcome,
        "first_lifted": first[1] if first else None,
        "blue_final_offset_mm": round(final_offset * 1e3, 1),
        "blue_final_height_mm": round(float(height[-1]) * 1e3, 1),
        "closest_low_mm": round(float(offset[low].min()) * 1e3, 1) if low.any() else None,
        "hover_s": round(float(np.sum((offset < 0.03) & (height > 0.01) & in_hand)) * dt_s, 2),
        "in_hand_offset_mm": round(in_hand_offset_mm(pinch, blue, held), 1) if held.any() else None,
    }


def demo_in_hand_offsets(dataset: Path) -> dict:
    """Per-episode median horizontal offset (mm) of the carried blue cube from the pinch point."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    table = LeRobotDataset(f"local/{dataset.name}", root=dataset).hf_dataset.with_format(
        "numpy", columns=["observation.environment_state", "episode_index"])[:]  # fmt: skip
    p, episode = positions(np.asarray(table["observation.environment_state"])), np.asarray(table["episode_index"])
    held = carried(p["pinch"], p["blue"])
    medians = np.array([in_hand_offset_mm(p["pinch"], p["blue"], held & (episode == e)) for e in np.unique(episode) if (held & (episode == e)).any()])
    q25, q50, q75, q90 = np.percentile(medians, [25, 50, 75, 90])
    return {"dataset": str(dataset), "episodes": len(medians), "in_hand_offset_mm": {"p25": round(q25, 1), "median": round(q50, 1),
            "p75": round(q75, 1), "p90": round(q90, 1), "max": round(float(medians.max()), 1)}}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", type=Path, nargs="?")
    parser.add_argument("--demos", type=Path, help="a LeRobot dataset: the demonstrations' in-hand offsets instead")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=5000)
    parser.add_argument("--blend-steps", type=int)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    if args.demos is not None:
        print(json.dumps(demo_in_hand_offsets(args.demos)))
        return
    if args.policy is None:
        parser.error("give a POLICY, or --demos DATASET")

    import gymnasium as gym
    import torch
    from tqdm import tqdm

    import vihateleop_envs
    from vihateleop_envs.files import write_text_atomic
    from vihateleop_policy.rollout import PolicyRunner, RolloutSettings

    torch.set_num_threads(1)
    runner = PolicyRunner(args.policy, 1, settings=RolloutSettings(blend_steps=args.blend_steps))
    env = gym.make(vihateleop_envs.env_id("CubeStack"), include_privileged_state=True)
    dt_s = float(env.unwrapped.control_dt_s)
    rows = []
    for seed in tqdm(range(args.seed, args.seed + args.episodes), desc="episodes"):
        obs, _ = env.reset(seed=seed)
        runner.reset([seed])
        states, success = [obs["privileged_state"]], False
        while True:
            obs, _, terminated, truncated, info = env.step(runner.act({k: v[None] for k, v in obs.items()})[0])
            states.append(obs["privileged_state"])
            success = success or bool(info.get("is_success", False))
            if terminated or truncated:
                break
        rows.append({"seed": seed, "success": success, **classify(np.asarray(states), dt_s)})
        print(json.dumps(rows[-1]), flush=True)
    env.close()
    summary = {"policy": str(args.policy), "episodes": len(rows), "outcomes": dict(Counter(r["outcome"] for r in rows)),
               "median_off_target_offset_mm": float(np.median([r["blue_final_offset_mm"] for r in rows if r["outcome"] == "off_target"] or [np.nan])),
               "median_hover_s": float(np.median([r["hover_s"] for r in rows])),
               "median_in_hand_offset_mm": float(np.median([r["in_hand_offset_mm"] for r in rows if r["in_hand_offset_mm"] is not None] or [np.nan]))}  # fmt: skip
    print(json.dumps(summary))
    if args.json:
        command = f"python scripts/cube_failures.py {args.policy} --episodes {args.episodes} --seed {args.seed}"
        command += f" --blend-steps {args.blend_steps}" if args.blend_steps is not None else ""
        write_text_atomic(args.json, json.dumps({"command": command, **summary, "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
