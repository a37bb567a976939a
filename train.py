"""Train the visual-tactile (or vision-only) diffusion policy on a LeRobot dataset.

    python train.py --dataset datasets/lerobot/peg_in_hole --modality visual_tactile \\
        --config configs/policy/cpu-small.yaml --out runs/peg_vt [--epochs E | --steps N] [--seed S] \\
        [--action-lowpass-hz HZ] [--device auto|cpu|cuda] [--resume]

Writes checkpoints, loss.csv/loss.png and `final/` (the EMA policy, loadable with
`ViTacDiffusionPolicy.from_pretrained` or LeRobot's factory once `vihateleop_policy` is
imported) into --out. On a single GPU the same command runs there (--device auto). On several
GPUs, launch it data-parallel with torchrun (batch_size is the global batch):

    torchrun --standalone --nproc_per_node=4 train.py --dataset ... --out runs/peg_vt --device cuda
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys

from vihateleop_policy.configuration_vitac import MODALITIES
from vihateleop_policy.training import Trainer, TrainConfig, TrainingError, load_run_config


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", required=True, help="LeRobot dataset folder (vihateleop-convert output)")
    parser.add_argument("--modality", choices=MODALITIES, default="visual_tactile")
    parser.add_argument("--config", default="configs/policy/cpu-small.yaml", help="YAML with policy: and train: sections")
    parser.add_argument("--out", required=True, help="run folder")
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument("--epochs", type=float, help="override the budget in passes over the dataset's frames (steps are derived)")
    budget.add_argument("--steps", type=int, help="override the budget in optimisation steps")
    parser.add_argument("--seed", type=int, help="override train.seed")
    parser.add_argument("--holdout-episodes", type=int, help="override train.holdout_episodes: hold out the last K episodes, log their open-loop error")
    parser.add_argument("--action-lowpass-hz", type=float, help="override train.action_lowpass_hz: train on zero-phase low-passed action targets")
    parser.add_argument("--device", default="auto", help="auto, cpu, cuda or cuda:N")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s", force=True)  # force: an imported library may have configured logging first
    try:
        policy_overrides, train_overrides = load_run_config(args.config)
        if args.steps is not None:
            train_overrides["steps"], train_overrides["epochs"] = args.steps, None
        if args.epochs is not None:
            train_overrides["epochs"] = args.epochs
        if args.seed is not None:
            train_overrides["seed"] = args.seed
        if args.holdout_episodes is not None:
            train_overrides["holdout_episodes"] = args.holdout_episodes
        if args.action_lowpass_hz is not None:
            train_overrides["action_lowpass_hz"] = args.action_lowpass_hz
        train = dataclasses.replace(TrainConfig(), **train_overrides)
        trainer = Trainer(args.dataset, args.out, args.modality, policy_overrides, train, args.device)
        final = trainer.run(resume=args.resume)
    except (TrainingError, FileNotFoundError) as err:
        print(f"train.py: {err}", file=sys.stderr)
        return 2
    if trainer.rank != 0:
        return 0
    last = trainer.history[-1] if trainer.history else {}
    print(json.dumps({"final": str(final), "steps": trainer.step, "last_loss": last.get("loss"), "samples_per_s": last.get("samples_per_s")}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
