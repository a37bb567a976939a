"""The main job: demonstrations -> LeRobot dataset -> trained policy -> rollout report, small scale.

    python pipeline.py [--task PegInHole] [--source operator] [--demos 20] [--steps 4000]
        [--eval-episodes 10] [--modality visual_tactile] [--out outputs/pipeline]

1. collect `--demos` demonstrations (seeds 0..) into <out>/raw<_source>: by the synthetic
   operators through the whole teleop stack with haptics on (`--source operator`, the default),
   or by the scripted experts (`expert`);
2. convert them into a LeRobot dataset <out>/lerobot_<source>_<demos>demos;
3. train the policy for `--steps` steps into <out>/run_<modality>_<task>_<demos>demos_<steps>steps_<config>;
4. evaluate its final checkpoint on `--eval-episodes` episodes (seeds 1000..) with 2 rendered,
   writing <run>/eval.json and <run>/eval/videos/.
Each stage picks up what an earlier, interrupted run left (collection resumes, conversion
replaces the dataset it wrote, training resumes from its last checkpoint). Runs with other
settings get their own folder, so nothing a finished run made is deleted or overwritten. The
defaults finish in a few minutes on 2 CPU cores; the published-scale benchmark is
`scripts/benchmark.sh`.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from pathlib import Path


def demonstrations(task: str, source: str, demos: int, out: Path) -> tuple[Path, dict]:
    """Stages 1-2: collect (resuming) and convert unless the dataset holds exactly these episodes;
    returns (dataset folder, {"frames": ...})."""
    from vihateleop_envs.demos.collect import collect
    from vihateleop_envs.demos.convert import convert
    from vihateleop_envs.demos.dataset_check import dataset_provenance
    from vihateleop_envs.demos.format import episode_path

    raw = out / ("raw" if source == "expert" else f"raw_{source}")
    who = "synthetic operator, haptics on" if source == "operator" else "scripted expert"
    print(f"[1/4] collecting {demos} {task} demonstrations ({who}) -> {raw}")
    summary = collect(task, demos, raw, seed=0, source=source, workers=2, haptics=True if source == "operator" else None)
    print(f"      {summary['successes']}/{summary['episodes']} successful")
    data = out / f"lerobot_{source}_{demos}demos"
    wanted = [episode_path(raw, r["index"]).name for r in summary["episodes_detail"] if r["success"]]
    if dataset_provenance(data).get("episodes") == wanted:
        print(f"[2/4] the LeRobot dataset {data} is up to date")
        return data, {"frames": json.loads((data / "meta" / "info.json").read_text())["total_frames"]}
    print(f"[2/4] converting to a LeRobot dataset -> {data}")
    return data, convert(raw, data, only_success=True, overwrite=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="pipeline.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="PegInHole")
    parser.add_argument("--source", choices=["operator", "expert"], default="operator", help="who demonstrates")
    parser.add_argument("--demos", type=int, default=20)
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--modality", default="visual_tactile", choices=["visual_tactile", "vision"])
    parser.add_argument("--config", default="configs/policy/cpu-small.yaml")
    parser.add_argument("--threads", type=int, default=min(2, os.cpu_count() or 1),
                        help="torch threads for training (the main job has the machine to itself)")
    parser.add_argument("--out", type=Path, default=Path("outputs/pipeline"))
    args = parser.parse_args(argv)
    for name in ("demos", "steps", "eval_episodes"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    import dataclasses

    from vihateleop_policy import evaluation as evaluate_cli
    from vihateleop_policy.training import Trainer, TrainConfig, TrainingError, load_run_config

    started = time.perf_counter()
    out = args.out
    data, dataset = demonstrations(args.task, args.source, args.demos, out)
    policy_overrides, train_overrides = load_run_config(args.config)
    budget = {"steps": args.steps, "epochs": None, "checkpoint_every": max(1, args.steps // 2), "num_threads": args.threads}
    train = dataclasses.replace(TrainConfig(), **(train_overrides | budget))
    run_dir = out / f"run_{args.modality}_{args.task}_{args.source}_{args.demos}demos_{args.steps}steps_{Path(args.config).stem}"
    print(f"[3/4] training the {args.modality} policy for {args.steps} steps -> {run_dir}")
    try:
        trainer = Trainer(data, run_dir, args.modality, policy_overrides, train)
        trainer.run(resume=(run_dir / "checkpoints" / "last").exists())
    except TrainingError as err:
        print(f"pipeline.py: {err}", file=sys.stderr)
        return 2
    print(f"[4/4] evaluating {args.eval_episodes} episodes (seeds 1000..) -> {run_dir / 'eval.json'}")
    code = evaluate_cli.main([
        "--policy", str(run_dir), "--episodes", str(args.eval_episodes), "--seed", "1000",
        "--workers", "2", "--videos", "2", "--out", str(run_dir / "eval.json"),
    ])  # fmt: skip
    if code:
        return code
    report = json.loads((run_dir / "eval.json").read_text())
    videos = sorted((run_dir / "eval" / "videos").glob("*.mp4"))
    print(json.dumps({
        "dataset": str(data), "dataset_frames": dataset["frames"], "checkpoint": str(run_dir / "final"),
        "loss_curve": str(run_dir / "loss.png"), "report": str(run_dir / "eval.json"),
        "success_rate": report["summary"]["success_rate"], "videos": [str(v) for v in videos],
        "wall_time_min": round((time.perf_counter() - started) / 60, 1),
    }, indent=2))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
