"""A training run's checkpoints on disk, and the rule for resuming one.

Layout under `out/checkpoints/` (written by `Trainer`, read by `Trainer.load_checkpoint`):

    step_NNNNNN/pretrained_model/   EMA weights as a LeRobot policy + pre/post-processor pipelines
    step_NNNNNN/training_state.pt   raw and EMA weights, optimiser, scheduler, sampler and RNG states
    last                            name of the newest complete checkpoint (written last)

A checkpoint is written into a hidden temporary folder and renamed into place, so a killed run
leaves whole checkpoints only. A resumed run must be the run that was saved: `resume_differences`
names every setting or dataset property that differs, except those that do not change the
results (how often to log or save, threads, rollout-only policy settings) and the budget (which
may grow: extending a run).
"""

from __future__ import annotations

import logging
import os
import shutil
from dataclasses import MISSING, asdict, fields
from pathlib import Path
from typing import Any

import torch

from vihateleop_envs.files import write_text_atomic
from vihateleop_policy.configuration_vitac import ViTacDiffusionConfig
from vihateleop_policy.train_config import BUDGET_KEYS, EXECUTION_KEYS, POLICY_KEYS, ROLLOUT_KEYS, TrainConfig, TrainingError

TRAIN_DEFAULTS = asdict(TrainConfig())
POLICY_DEFAULTS = {f.name: f.default for f in fields(ViTacDiffusionConfig) if f.name in POLICY_KEYS and f.default is not MISSING}

logger = logging.getLogger("vihateleop.train")


def atomic_dir_replace(tmp: Path, final: Path) -> None:
    """Move folder `tmp` to `final`, replacing an existing `final` without a moment without one."""
    if final.exists():
        old = final.with_name(f".{final.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old)
    else:
        os.replace(tmp, final)


def write_checkpoint(out: Path, step: int, pretrained: list, state: dict[str, Any]) -> Path:
    """`out/checkpoints/step_<step>/` with the `save_pretrained`-able parts (policy, processors)
    in `pretrained_model/` and `state` in `training_state.pt`; then `last` names it."""
    root = out / "checkpoints"
    name = f"step_{step:06d}"
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / f".{name}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "pretrained_model").mkdir(parents=True)
    for part in pretrained:
        part.save_pretrained(tmp / "pretrained_model")
    torch.save(state, tmp / "training_state.pt")
    atomic_dir_replace(tmp, root / name)
    write_text_atomic(root / "last", name)
    return root / name


def last_checkpoint(out: Path) -> Path:
    """The checkpoint `out/checkpoints/last` names."""
    last = out / "checkpoints" / "last"
    if not last.is_file():
        raise TrainingError(f"nothing to resume in {out} (no checkpoints/last)")
    return out / "checkpoints" / last.read_text().strip()


def readable_state(out: Path, device: str) -> tuple[Path, dict[str, Any]]:
    """The training state of the newest checkpoint that loads, starting at the one `last` names;
    an unreadable one (truncated by a full disk, damaged) is reported and the one before it tried."""
    newest = last_checkpoint(out).name
    root = out / "checkpoints"
    names = sorted((p.name for p in root.glob("step_*") if p.is_dir() and p.name <= newest), reverse=True)
    for name in names:
        path = root / name / "training_state.pt"
        try:
            state = torch.load(path, map_location=device, weights_only=False)
        except Exception as exc:  # torch raises RuntimeError, EOFError, UnpicklingError... for damaged files
            logger.warning("%s is unreadable (%s: %s); trying the checkpoint before it", path, type(exc).__name__, exc)
            continue
        if name != newest:
            logger.warning("resuming from %s instead of the damaged %s", name, newest)
        return path, state
    raise TrainingError(f"no readable checkpoint in {root} (tried {', '.join(names) or 'none'})")


def publish_final(out: Path) -> Path:
    """Copy the last checkpoint's `pretrained_model` to `out/final` (the policy evaluation uses)."""
    tmp = out / ".final.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(last_checkpoint(out) / "pretrained_model", tmp)
    atomic_dir_replace(tmp, out / "final")
    return out / "final"


def _differences(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    """'key: old in the checkpoint, new now' for every leaf that differs between two nested dicts."""
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{key}.")
        elif a != b and not (isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)) and list(a) == list(b)):
            out.append(f"{prefix}{key}: {a!r} in the checkpoint, {b!r} now")
    return out


def _results_affecting(config: dict[str, Any]) -> dict[str, Any]:
    """The settings that change what a run computes. A setting added to the code after a
    checkpoint was made counts as its default there."""
    train = TRAIN_DEFAULTS | (config.get("train") or {})
    train = {k: v for k, v in train.items() if k not in EXECUTION_KEYS | BUDGET_KEYS}
    policy = {k: v for k, v in (POLICY_DEFAULTS | (config.get("policy") or {})).items() if k not in ROLLOUT_KEYS}
    return {"modality": config.get("modality"), "policy": policy, "train": train}


def resume_differences(saved: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """Every difference between a checkpoint's run configuration and this run's that forbids
    resuming it (module docstring), named with both values."""
    differences = _differences(_results_affecting(saved), _results_affecting(now))
    for key in ("dataset", "dataset_frames", "dataset_fingerprint"):
        if key in saved and saved[key] != now[key]:
            differences.append(f"{key}: {saved[key]} in the checkpoint, {now[key]} now")
    return differences
