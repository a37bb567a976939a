"""Linear probes: which of a policy's features hold an object's pose in the hand.

    python -m vihateleop_policy.probe RUN|POLICY [--dataset DATASET] [--body tube] [--out probe.json]

A policy can only act on what its observation encoding keeps. This tool fits ridge regressions
from features to the ground truth the dataset recorded (`observation.environment_state`, the
env's `privileged_state`) and reports the held-out error, for two targets:
- in-hand offset: the body's position minus the pinch point (m, base frame), what a grasp
  leaves uncertain and touch measures;
- base position: the body's position (m, base frame);
- offset to goal: its horizontal offset from the task's target (the hole, the basket) on the
  frames within `near_goal_m` of it, what insertion and placing fine-tune (tasks with a
  target only; the vertical column is zero).

Frames: those in which the body is held (lifted more than `lift_m` above its lowest position in
the episode and within `hold_m` of the pinch point). Split: by episode, the last
`test_fraction` of the episodes held out; the ridge strength is picked on the training
episodes by leave-one-episode-group-out validation. Features probed:
- the trained policy's point-encoder output, contact-branch output (if it has one), state
  encoder output and the whole condition vector;
- the same network with its initial (random) weights, the baseline a feature must beat;
- raw inputs: the joint state, and the analytic per-pad contact features (`encoder.contact_features`),
  without and with the contact's offset from each pad centre, and with the contact patches'
  second moments too (a held object's tilt); and the current ones with offsets beside those of the
  grasp memory (`grasp_memory.py`, the policy's rule or the default one) and the sign of the
  remembered taxels' mean y: where the object was taken from, and on which side of the base frame
  (PegInHole's goal, the other hole, lies 16 cm from it towards the other side, an offset whose
  sign a linear probe cannot compute from a position).

Errors are RMS over frames of the error norm, in millimetres, in 3-D, horizontally (x, y: what
lines a peg up with a hole) and vertically, next to the spread of the target (the error of
predicting its mean). Touch cannot see a slip along a cylinder's axis (the contact patch stays
where it is), so the vertical in-hand offset is the camera's to estimate.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from vihateleop_envs.tasks import privileged_layout
from vihateleop_policy.configuration_vitac import ENV_STATE, GRASP_TAXELS, LAGGED_TAXELS, POINT_CLOUD, POINT_RGB, STATE, TACTILE_POINTS

RIDGE_ALPHAS = (1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0)
PAD_HALF_LENGTH_MM = 12.0
"""Scale of the raw contact offsets probed (`encoder.contact_features`); a linear probe on
standardised features does not depend on it."""


def held_frames(env_state: np.ndarray, episode: np.ndarray, body: slice, lift_m: float = 0.01, hold_m: float = 0.06) -> np.ndarray:
    """Boolean mask of frames in which the body is held (module docstring)."""
    pos, pinch = env_state[:, body], env_state[:, :3]
    lowest = np.zeros(len(pos))
    for e in np.unique(episode):
        rows = episode == e
        lowest[rows] = pos[rows, 2].min()
    return (pos[:, 2] > lowest + lift_m) & (np.linalg.norm(pos - pinch, axis=1) < hold_m)


def ridge_fit(x: np.ndarray, y: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Ridge regression on standardised features: returns (mean_x, scale_x, W, b) with
    y ~ ((x - mean_x) / scale_x) W + b, W = (Z^T Z + alpha n I)^-1 Z^T (y - b)."""
    mean, scale = x.mean(0), x.std(0) + 1e-8
    z = (x - mean) / scale
    b = y.mean(0)
    n, d = z.shape
    W = np.linalg.solve(z.T @ z + alpha * n * np.eye(d), z.T @ (y - b))
    return mean, scale, W, b


def ridge_predict(model, x: np.ndarray) -> np.ndarray:
    mean, scale, W, b = model
    return ((x - mean) / scale) @ W + b


def rms_mm(error: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(error**2, axis=1))) * 1e3)


def axis_rms_mm(error: np.ndarray) -> dict[str, float]:
    """RMS error norms (mm): 3-D, horizontal (x, y: what lines a peg up with a hole) and vertical."""
    return {"xyz": rms_mm(error), "xy": rms_mm(error[:, :2]), "z": rms_mm(error[:, 2:])}


def probe(features: np.ndarray, target: np.ndarray, episode: np.ndarray, test: np.ndarray, folds: int = 4) -> dict[str, float]:
    """Held-out RMS error (mm) of a ridge probe, alpha chosen by grouped validation on train."""
    train = ~test
    groups = np.unique(episode[train])
    fold_of = {e: i % folds for i, e in enumerate(groups)}
    fold = np.array([fold_of.get(e, -1) for e in episode])
    best = None
    for alpha in RIDGE_ALPHAS:
        errors = []
        for k in range(folds):
            fit, val = train & (fold != k), train & (fold == k)
            if fit.sum() < 2 or val.sum() < 1:
                continue
            errors.append(ridge_predict(ridge_fit(features[fit], target[fit], alpha), features[val]) - target[val])
        score = rms_mm(np.concatenate(errors)) if errors else np.inf
        if best is None or score < best[0]:
            best = (score, alpha)
    model = ridge_fit(features[train], target[train], best[1])
    return axis_rms_mm(ridge_predict(model, features[test]) - target[test]) | {"alpha": best[1]}


@torch.no_grad()
def encoder_features(policy, preprocessor, batch: dict[str, torch.Tensor]) -> dict[str, np.ndarray]:
    """The observation encoder's parts for a batch of windows (each (B, D), last observation step)."""
    from vihateleop_policy.encoder import hand_centre, pool_taxels

    model, c = policy.model, policy.config
    batch = preprocessor(batch)
    last = {k: v[:, -1] for k, v in batch.items() if k in (STATE, ENV_STATE, POINT_CLOUD, POINT_RGB, TACTILE_POINTS)}
    taxels = last.get(TACTILE_POINTS)
    fused = None
    if c.uses_tactile_cloud:
        fused = pool_taxels(taxels, c.tactile_grid, c.tactile_pool) if c.tactile_pool > 1 else taxels
    rgb = last[POINT_RGB][:, : c.num_visual_points] if c.point_colour else None
    hand = hand_centre(taxels) if c.hand_frame_points else None
    points = model.point_set(last[POINT_CLOUD][:, : c.num_visual_points], rgb, fused, hand)
    state = last[STATE] if not c.privileged_state else torch.cat([last[STATE], last[ENV_STATE]], dim=-1)
    out = {"point_encoder": model.point_encoder(points), "state_encoder": model.state_encoder(state),
           "condition": model.encode(batch)}  # fmt: skip
    if c.uses_contact_features:
        out["contact_encoder"] = model.contact_branch(taxels, batch.get(GRASP_TAXELS), batch.get(LAGGED_TAXELS))
    return {k: v.float().numpy() for k, v in out.items()}


def _feature_sets(policy, random_twin, pre, data, held: np.ndarray, grid: tuple[int, int, int]) -> dict[str, np.ndarray]:
    """Name -> (frames, features) on the held frames: the trained and the random-weight encoder's
    parts, the raw joint state and, where the dataset has taxels, the raw per-pad contact features."""
    from vihateleop_policy.encoder import CONTACT_FEATURES, CONTACT_OFFSET_FEATURES, contact_features
    from vihateleop_policy.grasp_memory import GraspRule, grasp_column

    c = policy.config
    feature_sets: dict[str, np.ndarray] = {}
    for name, net in (("trained", policy), ("random", random_twin)):
        parts: dict[str, list[np.ndarray]] = {}
        for chunk in np.array_split(held, max(1, len(held) // 256)):
            batch = {k: v for k, v in data.batch(chunk).items() if k in c.batch_keys}
            for part, value in encoder_features(net, pre, batch).items():
                parts.setdefault(part, []).append(value)
        feature_sets.update({f"{name}/{part}": np.concatenate(v) for part, v in parts.items()})
    feature_sets["raw/joint_state"] = data.arrays[STATE][held]
    if TACTILE_POINTS in data.arrays:
        taxels = torch.from_numpy(data.arrays[TACTILE_POINTS][held])
        lo, hi = torch.tensor(c.workspace_min_m), torch.tensor(c.workspace_max_m)
        full = contact_features(taxels, grid, lo, hi, c.deformation_full_scale_mm, offset_scale_mm=PAD_HALF_LENGTH_MM, moments=True)
        # each group is appended after the last, so the smaller sets are the first columns per pad
        with_offsets = CONTACT_FEATURES + CONTACT_OFFSET_FEATURES
        for name, width in (("", CONTACT_FEATURES), ("+offsets", with_offsets), ("+offsets+moments", full.shape[-1])):
            feature_sets[f"raw/contact_features{name}"] = full[..., :width].flatten(1).numpy()
        memory = grasp_column(data.arrays[TACTILE_POINTS], data.arrays["episode_index"], grid[0], c.grasp_rule or GraspRule(), rows=held)
        remembered = contact_features(torch.from_numpy(memory), grid, lo, hi, c.deformation_full_scale_mm, offset_scale_mm=PAD_HALF_LENGTH_MM)
        side = np.sign(memory[..., 1].mean(1, keepdims=True))  # the grasp's side of the base frame's x-z plane
        feature_sets["raw/contact_features+offsets+grasp_memory"] = np.concatenate(
            [full[..., :with_offsets].flatten(1).numpy(), remembered.flatten(1).numpy(), side], axis=1)  # fmt: skip
    return feature_sets


def policy_windows(c, dataset: str | Path, keys: tuple[str, ...]):
    """A dataset's `keys` as policy config `c` reads them (`WindowDataset`): its observation steps and
    horizon, the episode's first cloud where it takes the scene context, and the flange state where
    it acts in the flange space."""
    from vihateleop_policy.data import WindowDataset, WindowSpec

    data = WindowDataset(dataset, WindowSpec(n_obs_steps=c.n_obs_steps, horizon=c.horizon, observation_keys=keys,
                                             episode_start_keys=c.cloud_keys if c.scene_context else ()))  # fmt: skip
    if c.action_space == "flange":
        from vihateleop_policy.action_space import FlangeKinematics

        kinematics = FlangeKinematics()
        data.transform_column(STATE, lambda joints: kinematics.state(joints, arm_joints=c.flange_state_arm_joints))
    if c.uses_grasp_memory:
        from vihateleop_policy.grasp_memory import add_grasp_column

        add_grasp_column(data, c)
    if c.uses_contact_change:
        from vihateleop_policy.contact_change import add_lagged_column

        add_lagged_column(data, c)
    return data


def run_probe(run: str | Path, dataset: str | Path | None = None, body: str = "tube", test_fraction: float = 0.2,
              max_frames: int = 4000, seed: int = 0, checkpoint: str | Path | None = None,
              near_goal_m: float = 0.02) -> dict[str, Any]:  # fmt: skip
    """Probe a run's final policy, or `checkpoint`, or an exported policy folder (and its random-weight
    twin), on a dataset's held frames."""
    from lerobot.policies.factory import make_pre_post_processors

    import vihateleop_policy  # noqa: F401
    from vihateleop_policy.evaluation import resolve
    from vihateleop_policy.modeling_vitac import ViTacDiffusionPolicy

    run = Path(run)
    final, config = resolve(run)  # a run folder, an exported policy folder or an intermediate checkpoint
    dataset = Path(dataset or config["dataset"])
    checkpoint = Path(checkpoint or final)
    policy = ViTacDiffusionPolicy.from_pretrained(checkpoint).eval()
    pre, _ = make_pre_post_processors(policy.config, pretrained_path=str(checkpoint))
    c = policy.config
    info = dataset / "meta" / "info.json"
    if not info.is_file():
        raise FileNotFoundError(f"{dataset} is not a LeRobot dataset (no meta/info.json)")
    recorded = json.loads(info.read_text())["features"]
    if ENV_STATE not in recorded:
        raise ValueError(f"{dataset} has no {ENV_STATE}: collect it again to record the ground truth")
    data = policy_windows(c, dataset, tuple(k for k in (STATE, ENV_STATE, POINT_CLOUD, POINT_RGB, TACTILE_POINTS) if k in recorded))
    episode = data.arrays["episode_index"]
    where, goal = privileged_layout(config["task"], body)
    env_state = data.arrays[ENV_STATE]
    held = np.flatnonzero(held_frames(env_state, episode, where))
    if len(held) == 0:
        raise ValueError(f"no frame of {dataset} holds the {body}")
    rng = np.random.default_rng(seed)
    if len(held) > max_frames:
        held = np.sort(rng.choice(held, max_frames, replace=False))
    episodes = np.unique(episode[held])
    test_episodes = episodes[int(round(len(episodes) * (1 - test_fraction))) :]
    test = np.isin(episode[held], test_episodes)
    pos = env_state[held][:, where]
    everywhere = np.ones(len(held), bool)
    targets = {"in_hand_offset": (pos - env_state[held][:, :3], everywhere), "base_position": (pos, everywhere)}
    if goal is not None:  # horizontal offset from the goal (a hole, a basket) where it is fine-tuned, with a zero z
        offset = np.concatenate([pos[:, :2] - env_state[held][:, goal], np.zeros((len(pos), 1))], axis=1)
        targets["offset_to_goal"] = (offset, np.linalg.norm(offset, axis=1) < near_goal_m)

    torch.manual_seed(seed)
    grid = tuple(recorded.get("observation.tactile", {}).get("shape", ()))  # only read where the dataset has taxels
    feature_sets = _feature_sets(policy, ViTacDiffusionPolicy(c).eval(), pre, data, held, grid)
    results: dict[str, Any] = {}
    for target_name, (target, rows) in targets.items():
        t, e, held_test = target[rows], episode[held][rows], test[rows]
        results[target_name] = {"mean_of_target": axis_rms_mm(t[held_test] - t[~held_test].mean(0))} | {
            name: probe(x[rows], t, e, held_test) for name, x in feature_sets.items()
        }
    return {"run": str(run), "checkpoint": str(checkpoint), "dataset": str(dataset), "task": config["task"], "modality": c.modality,
            "tactile_encoding": c.tactile_encoding if c.uses_tactile else None, "body": body,
            "frames": int(len(held)), "test_episodes": [int(e) for e in test_episodes], "results": results}  # fmt: skip


def markdown(report: dict[str, Any]) -> str:
    targets = list(report["results"])
    header = " | ".join(f"{t} {axis} (mm)" for t in targets for axis in ("xy", "z"))
    rows = [f"| features | {header} |", "| --- |" + " --- |" * (2 * len(targets))]
    names = list(next(iter(report["results"].values())))
    for name in names:
        label = "mean of the target" if name == "mean_of_target" else name
        rows.append(f"| {label} | " + " | ".join(f"{report['results'][t][name][axis]:.2f}" for t in targets for axis in ("xy", "z")) + " |")
    return "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", help="training run folder (its final/ policy is probed) or an exported policy folder")
    parser.add_argument("--dataset", help="LeRobot dataset with observation.environment_state (default: the run's)")
    parser.add_argument("--checkpoint", help="a pretrained_model folder of the run (default: its final/)")
    parser.add_argument("--body", default="tube", help="the held object (one of the task's privileged bodies)")
    parser.add_argument("--out", help="write the report JSON here (and a .md table beside it)")
    args = parser.parse_args(argv)
    try:
        report = run_probe(args.run, args.dataset, args.body, checkpoint=args.checkpoint)
    except (FileNotFoundError, ValueError, KeyError) as err:
        print(f"probe: {err}", file=sys.stderr)
        return 2
    table = markdown(report)
    if args.out:
        from vihateleop_policy.report import write_json

        write_json(Path(args.out), report)
        Path(args.out).with_suffix(".md").write_text(table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
