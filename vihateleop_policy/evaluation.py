"""Roll out trained policies: 100-episode benchmarks, vision-only against visual-tactile.

    python evaluate.py --policy runs/peg_vt [--task PegInHole] --episodes 100 --seed 1000 \\
        [--workers 2] [--videos 4] --out results/peg_vt.json
    python evaluate.py --compare runs/peg_vision runs/peg_vt --episodes 100 --out results/peg/
    python evaluate.py --compare runs/peg_vision_s0,runs/peg_vision_s1,runs/peg_vision_s2 \\
        runs/peg_vt_s0,runs/peg_vt_s1,runs/peg_vt_s2 --episodes 100 --out results/peg/

A run folder is evaluated through its `final/` checkpoint (never a best-of-history one); the task
comes from the run's config unless given. Episode i uses seed `seed + i` for every policy, so the
outcomes pair up; the seeds must not overlap the seeds the demonstrations were collected with.
Single mode writes one JSON; comparison mode writes `comparison.json`, `table.md` (like the
paper's table V: success rates with 95% Wilson intervals, the difference, McNemar's exact test on
the seed-paired outcomes and Fisher's exact test), `success.png` and `videos/<run>/`. An evaluation
or a comparison that is run again reuses a policy's finished report when it is for the same
checkpoint (SHA-1 of its weights), task, seeds, workers and rollout settings, with the videos asked
for already written, so an interrupted comparison resumes with the policy it was on.

`--touch-off` evaluates a visual-tactile policy with its pads reading no deformation (the taxels
keep their kinematic positions): the policy's own ablation of touch, reported with `touch_off`.

`--backend ray [--address auto|HOST:PORT]` runs the episodes as Ray tasks across a cluster (or a
private local instance with `--workers` CPUs), one episode per task with a batch of one: the
outcomes equal the local backend's with `--workers 1` (`vihateleop_envs.distributed`).

Either side of `--compare` may be a comma-separated list of runs: the same recipe trained with
several seeds. Then the comparison treats training runs as the units (`vihateleop_envs.stats`:
an exact permutation test over the runs' labels and Welch's t-test on their rates), reports each
run's rate, the pooled rates and the seed spread, and keeps McNemar's test for the seed pairs.
Paired runs must have been trained on the same dataset (its fingerprint) and number of steps
(`check_same_data`; `--allow-different-data` to compare anyway). Comparisons of the same runs on
other seed blocks (`--seed 2000`, ...) join into one over all their episodes with
`python -m vihateleop_policy.pooling`.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path
from typing import Any

from vihateleop_envs.distributed import check_backend
from vihateleop_envs.errors import MissingExtraError
from vihateleop_policy.action_space import joint_targets
from vihateleop_policy.device import resolve_device
from vihateleop_policy.report import machine, write_json, write_pair, write_seed_comparison
from vihateleop_policy.rollout import (
    EvaluationInterrupted, RolloutSettings, checkpoint_sha1, clip_path, run_episodes, summarise, timestamp,
)


def resolve(run: str | Path) -> tuple[Path, dict[str, Any]]:
    """(checkpoint folder, run config) of a run folder or of a checkpoint folder."""
    run = Path(run)
    checkpoint = run / "final" if (run / "final").is_dir() else run
    config_path = run / "run.json" if (run / "run.json").is_file() else run / "config.json"  # run.json: an exported policy
    config = json.loads(config_path.read_text()) if config_path.is_file() else {}
    if not (checkpoint / "model.safetensors").is_file():
        raise FileNotFoundError(f"{run} holds no final checkpoint ({checkpoint}/model.safetensors)")
    step = re.fullmatch(r"step_(\d+)", checkpoint.parent.name)
    owner = checkpoint.parents[2] / "config.json" if step and len(checkpoint.parents) > 2 else None
    if "task" not in config and owner is not None and owner.is_file():
        # an intermediate checkpoint (<run>/checkpoints/step_N/pretrained_model) is its run's at N steps
        config = json.loads(owner.read_text())
        config["train"] = (config.get("train") or {}) | {"steps": int(step.group(1))}
    return checkpoint, config


BEFORE_TOUCH_OFF = {"touch_off": False, "episode_noise": False}
"""What a report written before the ablation (and chunk blending, and episode noise) existed
evaluated; a missing `blend_steps` reads as None, the checkpoint's own, as the settings' default."""


def batch_size(workers: int, backend: str) -> int:
    """Envs per policy batch: `workers` locally, one per Ray task (it sets the float rounding)."""
    return 1 if backend == "ray" else workers


def finished_report(path: Path, run: str | Path, task: str | None, episodes: int, seed: int, workers: int,
                    settings: RolloutSettings = RolloutSettings(), backend: str = "local") -> dict[str, Any] | None:  # fmt: skip
    """The report at `path` if it evaluated `run`'s current final checkpoint on these seeds with the
    same policy batch size (it changes float rounding, `rollout.py`) and `RolloutSettings`, else None."""
    if not path.is_file():
        return None
    try:
        report = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    checkpoint, config = resolve(run)
    own_blend = json.loads((checkpoint / "config.json").read_text()).get("chunk_blend_steps", 0)

    def resolved(key: str, value: Any) -> Any:  # None asks for the checkpoint's own blending
        return own_blend if key == "blend_steps" and value is None else value

    same = (report.get("checkpoint_sha1") == checkpoint_sha1(checkpoint) and report.get("task") == (task or config.get("task"))
            and report.get("seeds") == [seed, seed + episodes - 1] and report.get("summary", {}).get("episodes") == episodes
            and report.get("batch_size", report.get("workers")) == batch_size(workers, backend)
            and all(resolved(key, report.get(key, BEFORE_TOUCH_OFF.get(key))) == resolved(key, value)
                    for key, value in settings.as_report().items()))  # fmt: skip
    return report if same else None


def reusable_report(path: Path, run: str | Path, args: argparse.Namespace, video_dir: Path) -> dict[str, Any] | None:
    """The finished report at `path` for this request (`finished_report`), if the videos it asks for are there too."""
    previous = finished_report(path, run, args.task, args.episodes, args.seed, args.workers, rollout_settings(args), args.backend)
    clips = [clip_path(video_dir, i, args.seed) for i in range(min(args.videos, args.episodes))]
    return previous if previous is not None and all(clip.is_file() for clip in clips) else None


def check_request(run: str | Path, task: str | None, episodes: int, seed: int, workers: int, videos: int = 0,
                  unknown_demo_seeds: bool = False, touch_off: bool = False) -> str:  # fmt: skip
    """Everything about an evaluation that can be wrong, checked before the first rollout; returns the task."""
    import vihateleop_envs
    from vihateleop_envs.tasks import task_class

    if episodes < 1 or workers < 1 or videos < 0:
        raise ValueError(f"--episodes and --workers must be >= 1 and --videos >= 0, got {episodes}, {workers}, {videos}")
    checkpoint, config = resolve(run)
    trained_on = config.get("task")
    task = task or trained_on
    if not task:
        raise ValueError(f"the task of {run} is unknown (no task in its config.json); pass --task")
    if task not in vihateleop_envs.TASKS:
        raise ValueError(f"unknown task {task!r}; available: {sorted(vihateleop_envs.TASKS)}")
    policy_config = json.loads((checkpoint / "config.json").read_text())
    action_dim = joint_targets(policy_config)
    env_dim = 46 if task_class(task).bimanual else 23
    if action_dim != env_dim:
        raise ValueError(f"{run} acts on {action_dim} joints, {task} has {env_dim}; it cannot be evaluated there")
    if touch_off and policy_config.get("modality") != "visual_tactile":
        raise ValueError(f"--touch-off ablates a visual-tactile policy's touch; {run} is {policy_config.get('modality')} (it has none)")
    if trained_on and trained_on != task:
        print(f"evaluate.py: note: {run} was trained on {trained_on}, evaluating it on {task}", file=sys.stderr)
    if config.get("demo_seeds") is None and not unknown_demo_seeds:
        raise ValueError(f"the demonstration seeds of {run} are unknown (its dataset had no meta/vihateleop_source.json, e.g. after "
                         "lerobot-edit-dataset), so evaluation seeds cannot be checked against them; pass --unknown-demo-seeds to go on")  # fmt: skip
    demo_seeds = set(config.get("demo_seeds") or [])
    overlap = sorted(demo_seeds & set(range(seed, seed + episodes)))
    if overlap:
        raise ValueError(f"evaluation seeds {overlap[:5]}... were used to collect {run}'s demonstrations; choose another --seed")
    return task


def evaluate(run: str | Path, task: str | None, episodes: int, seed: int, workers: int, videos: int, video_dir: Path | None,
             settings: RolloutSettings = RolloutSettings(), device: str = "cpu", backend: str = "local",
             address: str | None = None) -> dict[str, Any]:  # fmt: skip
    checkpoint, config = resolve(run)
    task = check_request(run, task, episodes, seed, workers, videos, unknown_demo_seeds=True)  # main() decided about unknown seeds
    started = time.perf_counter()
    results = run_episodes(checkpoint, task, episodes, seed, workers, videos, video_dir, settings=settings, device=device,
                           backend=backend, address=address)  # fmt: skip
    return {
        "run": str(run),
        "checkpoint": str(checkpoint),
        "checkpoint_sha1": checkpoint_sha1(checkpoint),
        "task": task,
        "modality": config.get("modality"),
        "seeds": [seed, seed + episodes - 1],
        "summary": summarise(results),
        "episodes_detail": [r.to_dict() for r in results],
        "wall_time_s": round(time.perf_counter() - started, 1),
        "episodes_per_minute": round(60 * episodes / (time.perf_counter() - started), 2),
        "workers": workers,
        "backend": backend,
        "batch_size": batch_size(workers, backend),
        **settings.as_report(),
        "device": resolve_device(device),
        "machine": machine(),
        "created_utc": timestamp(),
        "command": " ".join(sys.argv),
    }


def rollout_settings(args: argparse.Namespace) -> RolloutSettings:
    return RolloutSettings(inference_steps=args.inference_steps, action_steps=args.action_steps, touch_off=args.touch_off,
                           blend_steps=args.blend_steps, episode_noise=args.episode_noise)  # fmt: skip


def _writable(folder: Path) -> None:
    """Create the output folder now, so that an unwritable --out fails before the rollouts."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot write to {folder}: {exc.strerror or exc}") from exc


def evaluated(run: str, out: Path, args: argparse.Namespace) -> dict[str, Any]:
    """The run's report in `out/<name>.json`: reused when finished for this checkpoint, else made."""
    name = Path(run).name
    video_dir = out / "videos" / name
    previous = reusable_report(out / f"{name}.json", run, args, video_dir)
    if previous is not None:
        print(f"{run}: reusing its finished report {out / f'{name}.json'}")
        return previous
    report = evaluate(run, args.task, args.episodes, args.seed, args.workers, args.videos, video_dir if args.videos else None,
                      rollout_settings(args), args.device, args.backend, args.address)  # fmt: skip
    write_json(out / f"{name}.json", report)
    return report


def evaluate_one(args: argparse.Namespace) -> int:
    """--policy: one run's report at --out."""
    out = Path(args.out)
    if out.suffix != ".json" or out.is_dir():
        raise ValueError(f"--out must be a .json file for --policy, got {out}")
    check_request(args.policy, args.task, args.episodes, args.seed, args.workers, args.videos, args.unknown_demo_seeds,
                  args.touch_off)  # fmt: skip
    _writable(out.parent)
    video_dir = out.with_suffix("") / "videos"
    previous = reusable_report(out, args.policy, args, video_dir)
    if previous is not None:  # the same checkpoint, seeds, batch size, rollout settings and videos: nothing to roll out
        print(f"evaluate.py: {out} already holds this evaluation; kept it (delete it to evaluate again)", file=sys.stderr)
        print(json.dumps({"task": previous["task"], **previous["summary"], "out": str(out)}, indent=2))
        return 0
    report = evaluate(args.policy, args.task, args.episodes, args.seed, args.workers, args.videos,
                      video_dir if args.videos else None, rollout_settings(args),
                      args.device, args.backend, args.address)  # fmt: skip
    write_json(out, report)
    print(json.dumps({"task": report["task"], **report["summary"], "out": str(out)}, indent=2))
    return 0


def _training_data(run: str) -> dict[str, Any]:
    """The dataset (fingerprint, frames) and optimiser steps a run was trained with; a key its
    run.json predates is missing."""
    config = resolve(run)[1]
    data = {"dataset": config.get("dataset_fingerprint"), "frames": config.get("dataset_frames"),
            "steps": (config.get("train") or {}).get("steps")}  # fmt: skip
    return {key: value for key, value in data.items() if value is not None}


def check_same_data(groups: list[list[str]]) -> None:
    """Refuse a comparison whose paired runs were trained on different data or budgets.

    The runs pair up by position (each side's i-th run is one training seed); with unequal sides
    every run is held to the first. Across seeds the datasets may differ (a seed trained later on
    another machine's collection); within a pair that would confound the modality with the data.
    Two machines' collections of the same seeds can differ by a few frames (24 of 25,076 on
    CubeStack between an AVX2 and an AVX-512 machine), though one machine reproduces its own exactly.
    """
    first, second = groups
    pairs = list(zip(first, second)) if len(first) == len(second) else [(first[0], run) for run in first[1:] + second]
    for a, b in pairs:
        data_a, data_b = _training_data(a), _training_data(b)
        if any(data_a[key] != data_b[key] for key in data_a.keys() & data_b.keys()):
            raise ValueError(f"{a} was trained with {data_a}, {b} with {data_b}: a comparison needs both trained on the same "
                             "data and budget; train them on one dataset, or pass --allow-different-data")  # fmt: skip


def evaluate_comparison(args: argparse.Namespace) -> int:
    """--compare: every run checked before any rollout, then one report per run and the comparison."""
    out = Path(args.out)
    groups = [[run for run in side.split(",") if run] for side in args.compare]
    names = [Path(run).name for group in groups for run in group]
    if len(set(names)) != len(names):
        raise ValueError(f"runs must have distinct folder names (their reports are <name>.json): {names}")
    tasks = {check_request(run, args.task, args.episodes, args.seed, args.workers, args.videos, args.unknown_demo_seeds)
             for group in groups for run in group}  # every run checked before any rollout
    if len(tasks) != 1:
        raise ValueError(f"the runs are for different tasks ({sorted(map(str, tasks))})")
    if not args.allow_different_data:
        check_same_data(groups)
    _writable(out)
    reports = [[evaluated(run, out, args) for run in group] for group in groups]
    if all(len(group) == 1 for group in reports):
        write_pair(out, [group[0] for group in reports], videos=bool(args.videos))
    else:
        write_seed_comparison(out, reports)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="evaluate.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--policy", help="run folder (or checkpoint folder) to evaluate")
    which.add_argument("--compare", nargs=2, metavar=("FIRST", "SECOND"),
                       help="two runs, e.g. vision then visual-tactile; each may be a comma-separated list of training seeds' runs")
    parser.add_argument("--task", help="task name (default: the run's)")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1000, help="episode i uses seed + i")
    parser.add_argument("--workers", type=int, default=2, help="envs in parallel processes (--backend ray without --address: its CPUs)")
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="local: vector envs in this process tree; ray: one Ray task per episode, on this machine or a cluster")
    parser.add_argument("--address", help="--backend ray: a running Ray cluster (auto, or HOST:PORT of its head); default a private local one")
    parser.add_argument("--videos", type=int, default=0, help="render the first K episodes")
    parser.add_argument("--inference-steps", type=int, help="DDIM steps per chunk (default: the checkpoint's own)")
    parser.add_argument("--action-steps", type=int, help="actions executed per sampled chunk (default: the checkpoint's n_action_steps)")
    parser.add_argument("--blend-steps", type=int,
                        help="cross-fade each new chunk's first k actions from the last chunk's (default: the checkpoint's chunk_blend_steps)")
    parser.add_argument("--episode-noise", action="store_true",
                        help="sample every chunk of an episode from the same initial noise, drawn at its start (default: new noise per chunk)")
    parser.add_argument("--touch-off", action="store_true",
                        help="ablation: a visual-tactile policy's pads read no deformation at test time (its own ablation of touch)")
    parser.add_argument("--device", default="auto", help="where the policy runs: auto (a GPU if present; default), cpu, cuda, cuda:N")
    parser.add_argument("--unknown-demo-seeds", action="store_true",
                        help="evaluate a run whose demonstration seeds are unknown (the overlap check is then skipped)")
    parser.add_argument("--allow-different-data", action="store_true",
                        help="--compare runs whose paired runs were trained on different datasets or budgets (refused by default)")
    parser.add_argument("--out", required=True, help="JSON file (--policy) or folder (--compare)")
    args = parser.parse_args(argv)
    try:
        check_backend(args.backend, args.address, args.videos)
        if args.touch_off and args.compare:
            raise ValueError("--touch-off evaluates one visual-tactile policy without touch; use it with --policy")
        return evaluate_one(args) if args.policy else evaluate_comparison(args)
    except EvaluationInterrupted as stop:
        partial = Path(args.out).with_suffix(".partial.json") if args.policy else Path(args.out) / "interrupted.partial.json"
        write_json(partial, {"interrupted": True, "episodes_detail": [r.to_dict() for r in stop.results],
                             "summary": summarise(stop.results) if stop.results else None, "command": " ".join(sys.argv)})  # fmt: skip
        print(f"evaluate.py: interrupted; the {len(stop.results)} finished episodes are in {partial} (a rerun starts afresh)", file=sys.stderr)
        return 130
    except (FileNotFoundError, ValueError, MissingExtraError) as err:
        print(f"evaluate.py: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # --out that cannot be created or written
        print(f"evaluate.py: cannot write {args.out}: {err.strerror or err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
