"""How far a flange-space CubeStack policy's reach follows the cube it sees, on the way down to it.

    python scripts/descent_sensitivity.py POLICY [--dataset DATASET] [--frames 300] [--shift-mm 10] [--json out.json]

POLICY: a run folder or an exported policy (a run's final/ folder needs --dataset).

On demonstration frames where the pinch point is 25-80 mm above blue's centre and within 40 mm of
its axis, before blue is lifted (the operators' look-and-correct descent), blue's points are moved
by `shift` along x, then along y, first in the current cloud only, then in the episode's first
cloud (the scene context) too (and, for a policy with the privileged state, only blue's true
position in it; and, as a check, everything: cloud, scene, taxels and the flange state, the whole
scene moved, which the reach should follow whole), and the policy's chunk is sampled from the same noise with and
without the move. Reported per case: the executed part's flange target displacement along the
shift as a fraction of it (1: the reach follows the cube as the operators' does; 0: it ignores
where the cube is), the median over frames. An object-anchored policy's positions are taken from
the cube its rule picks in the moved cloud, as at rollout (`vihateleop_policy/anchors.py`). Blue's points are found by their colour
(`blue_points_seen`: how many of them, on average, are among the points the policy reads).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from vihateleop_envs.tasks.cube_stack import COLOURS

BLUE_RGB = COLOURS["blue"][:3]
"""blue_cube's flat colour, which its points carry in the cloud (`point_cloud.read_coloured`)."""


def descent_frames(env_state: np.ndarray) -> np.ndarray:
    """Indices of the frames of the descent onto blue (module docstring), blue still on the table."""
    from vihateleop_envs.tasks import privileged_layout

    pinch, blue = env_state[:, 0:3], env_state[:, privileged_layout("CubeStack", "blue_cube")[0]]
    above = pinch[:, 2] - blue[:, 2]
    near = np.linalg.norm((pinch - blue)[:, :2], axis=1) < 0.04
    resting = blue[:, 2] < 0.03
    return np.flatnonzero((above > 0.025) & (above < 0.08) & near & resting)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", type=Path)
    parser.add_argument("--dataset", type=Path, help="default: the one the policy was trained on")
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--shift-mm", type=float, default=10.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    import torch
    from lerobot.policies.factory import make_pre_post_processors

    from vihateleop_envs.files import write_text_atomic
    from vihateleop_envs.tasks import privileged_layout
    from vihateleop_policy.anchors import anchor_batch
    from vihateleop_policy.augmentation import shift_scene
    from vihateleop_policy.configuration_vitac import ENV_STATE, POINT_CLOUD, POINT_RGB, SCENE_CLOUD, SCENE_RGB, STATE, TACTILE_POINTS
    from vihateleop_policy.evaluation import resolve
    from vihateleop_policy.modeling_vitac import ViTacDiffusionPolicy
    from vihateleop_policy.probe import policy_windows

    torch.set_num_threads(1)
    checkpoint, config = resolve(args.policy)
    policy = ViTacDiffusionPolicy.from_pretrained(checkpoint).eval()
    c = policy.config
    if c.action_space != "flange" or not c.point_colour:
        raise SystemExit("descent_sensitivity: a flange-space policy that reads the cloud's colours is needed")
    pre, post = make_pre_post_processors(c, pretrained_path=str(checkpoint))
    if args.dataset is None and "dataset" not in config:
        raise SystemExit(f"descent_sensitivity: {args.policy} does not say which dataset trained it (a run's final/ "
                         "folder): give the run folder, an exported policy or --dataset")  # fmt: skip
    dataset = args.dataset or Path(config["dataset"])
    keys = (STATE, ENV_STATE, POINT_CLOUD, POINT_RGB) + ((TACTILE_POINTS,) if c.reads_taxels else ())
    data = policy_windows(c, dataset, keys)
    frames = descent_frames(data.arrays[ENV_STATE])
    rng = np.random.default_rng(args.seed)
    frames = np.sort(rng.choice(frames, min(args.frames, len(frames)), replace=False))
    start, stop = c.n_obs_steps - 1, c.n_obs_steps - 1 + c.n_action_steps
    blue_state = privileged_layout("CubeStack", "blue_cube")[0]

    def reach(batch: dict) -> np.ndarray:
        """Mean flange target position (B, 3) of the executed part of the chunk, from fixed noise."""
        B = len(batch[STATE])
        anchor = np.zeros((B, 3))
        if c.anchor_rule is not None:  # positions relative to the cube chosen from this (moved) cloud
            batch, anchor = anchor_batch(batch, c.anchor_rule)
        noise = torch.randn((B, c.horizon, c.output_features["action"].shape[0]), generator=torch.Generator().manual_seed(1))
        with torch.no_grad():
            chunk = policy.model.sample(pre({k: v for k, v in batch.items() if k in c.batch_keys}), noise)
        actions = post(chunk[:, start:stop].reshape(-1, chunk.shape[-1])).reshape(B, stop - start, -1)
        return actions[..., :3].mean(dim=1).numpy() + anchor

    def moved(batch: dict, shift: np.ndarray, scene: bool, state: bool = False, everything: bool = False) -> dict:
        if everything:  # hand, cubes and flange state alike: the scene moved, as translation augmentation moves it
            return shift_scene(batch, torch.tensor(shift, dtype=torch.float32).expand(len(batch[STATE]), 3))
        out = dict(batch)
        if state:  # the privileged diagnostic's ground truth: blue's position in the environment state
            env_state = batch[ENV_STATE].clone()
            env_state[..., blue_state] += torch.tensor(shift, dtype=env_state.dtype)
            return out | {ENV_STATE: env_state}
        pairs = [(POINT_CLOUD, POINT_RGB)] + ([(SCENE_CLOUD, SCENE_RGB)] if scene and SCENE_CLOUD in batch else [])
        for cloud, rgb in pairs:
            points = batch[cloud].clone()
            points[is_blue(batch[rgb])] += torch.tensor(shift, dtype=points.dtype)
            out[cloud] = points
        return out

    def is_blue(rgb):
        return (rgb - torch.tensor(BLUE_RGB)).abs().max(dim=-1).values < 0.05

    cases = {"cloud": dict(scene=False), "cloud_and_scene": dict(scene=True), "everything": dict(scene=True, everything=True)}
    if c.privileged_state:
        cases["true_pose"] = dict(scene=False, state=True)
    ratios: dict[str, list[float]] = {}
    blue_points: list[float] = []
    for part in np.array_split(frames, max(1, len(frames) // 100)):
        batch = data.batch(part)
        blue_points.append(float(is_blue(batch[POINT_RGB][..., : c.num_visual_points, :]).sum(-1).float().mean()))
        base = reach(batch)
        for axis in (0, 1):
            shift = np.zeros(3)
            shift[axis] = args.shift_mm * 1e-3
            for case, how in cases.items():
                ratios.setdefault(f"{'xy'[axis]}_{case}", []).extend(((reach(moved(batch, shift, **how)) - base)[:, axis] / shift[axis]).tolist())
    summary = {"policy": str(args.policy), "dataset": str(dataset), "frames": int(len(frames)), "shift_mm": args.shift_mm,
               "blue_points_seen": round(float(np.mean(blue_points)), 1),
               "follow_median": {k: round(float(np.median(v)), 3) for k, v in ratios.items()},
               "follow_p25_p75": {k: [round(float(q), 3) for q in np.percentile(v, [25, 75])] for k, v in ratios.items()}}  # fmt: skip
    print(json.dumps(summary))
    if args.json:
        command = f"python scripts/descent_sensitivity.py {args.policy} --frames {args.frames} --shift-mm {args.shift_mm:g}"
        write_text_atomic(args.json, json.dumps({"command": command, **summary}, indent=2) + "\n")


if __name__ == "__main__":
    main()
