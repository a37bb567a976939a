"""Training settings: `TrainConfig` (optimisation, budget, data handling) and the run-config YAML.

A run-config file has a `policy:` section (fields of `ViTacDiffusionConfig`, the network and the
diffusion settings) and a `train:` section (fields of `TrainConfig`), plus a `description:`.
The policy config's optimiser presets are not settable: the trainer sets them from `TrainConfig`,
so a checkpoint's config.json says what trained it.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from vihateleop_policy.configuration_vitac import ViTacDiffusionConfig


class TrainingError(ValueError):
    """A run cannot start or resume: bad config, unsuitable dataset, mismatched checkpoint."""


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings (the policy's own settings live in `ViTacDiffusionConfig`).

    Attributes:
        steps: optimisation steps in all (a resumed run continues up to this number).
        epochs: when set, the budget in passes over the dataset's frames instead:
            steps = ceil(epochs * frames / batch_size), derived when the dataset is known (the
            run's config.json records both).
        batch_size: windows per step.
        lr, weight_decay, betas: AdamW.
        warmup_steps: linear warm-up before the cosine decay to 0 at `steps`.
        grad_clip_norm: global gradient-norm clip.
        ema_decay: EMA of the weights, with the usual warm-up min(decay, (1 + t) / (10 + t)).
        checkpoint_every: steps between checkpoints (a killed run loses at most this many).
        log_every: steps between loss rows.
        seed: seeds the model initialisation, the window order and the diffusion noise.
        bf16: run the forward pass under bfloat16 autocast (weights, optimiser and loss reduction
            stay float32); for GPUs, where it roughly halves the step time of large configs.
        holdout_episodes: the last k episodes of the dataset are not trained on; the open-loop
            error of the EMA policy on every 10th of their frames is logged at each checkpoint.
        num_threads: torch CPU threads (1 on 2-core machines shared with simulation).
        action_lowpass_hz: train on action targets low-passed at this cutoff (zero-phase,
            `data.lowpass_actions`); None keeps the recorded targets. For teleoperated demos, whose
            targets carry tremor and tracking noise above the few hertz of deliberate motion.
        skip_mistakes: do not train on the windows whose action targets reach into a mistake the
            operators made on purpose (the dataset's `operator_mistakes`: a misjudged grasp's
            approach and close; `vihateleop_envs.demos.operators.mistakes`): the policy learns the
            lift that shows the failure and the recovery that follows, not the mistake.
    """

    steps: int = 2000
    epochs: float | None = None
    batch_size: int = 64
    lr: float = 1e-4
    weight_decay: float = 1e-6
    betas: tuple[float, float] = (0.95, 0.999)
    warmup_steps: int = 100
    grad_clip_norm: float = 1.0
    ema_decay: float = 0.995
    checkpoint_every: int = 500
    log_every: int = 20
    seed: int = 0
    holdout_episodes: int = 0
    bf16: bool = False
    num_threads: int = 1
    action_lowpass_hz: float | None = None
    skip_mistakes: bool = False

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "checkpoint_every", "log_every", "num_threads"):
            if int(getattr(self, name)) < 1:
                raise TrainingError(f"train.{name} must be >= 1, got {getattr(self, name)}")
        if self.epochs is not None and not self.epochs > 0:
            raise TrainingError(f"train.epochs must be > 0 (or unset), got {self.epochs}")
        if not 0 <= self.ema_decay < 1:
            raise TrainingError(f"train.ema_decay must lie in [0, 1), got {self.ema_decay}")


OPTIMISER_KEYS = {f.name for f in fields(ViTacDiffusionConfig) if f.name.startswith(("optimizer_", "scheduler_"))}
"""The policy config's optimiser presets (read by LeRobot's tools): set from `TrainConfig`, never on their own."""
TUPLE_KEYS = {f.name for f in fields(ViTacDiffusionConfig) if str(f.type).startswith("tuple")}
"""Policy settings declared as tuples; YAML gives lists, and the others stay lists (saving a config
with a tuple where a list is declared fails in draccus when the tuple's length equals the union's
arity: two anchor colours under `list[list[float]] | None`)."""
POLICY_KEYS = {f.name for f in fields(ViTacDiffusionConfig)} - OPTIMISER_KEYS - {
    "input_features", "output_features", "device", "modality", "push_to_hub", "repo_id", "pretrained_path",
}  # fmt: skip
TRAIN_KEYS = {f.name for f in fields(TrainConfig)}
EXECUTION_KEYS = {"num_threads", "log_every", "checkpoint_every"}
"""Train settings that do not change what a run computes; a resumed run may use others."""
ROLLOUT_KEYS = {"chunk_blend_steps"}
"""Policy settings that only act at rollout; a resumed run may use others."""
BUDGET_KEYS = {"steps", "epochs"}
"""A resumed run may be given a larger budget: it is extended (`Trainer.load_checkpoint`)."""


def load_run_config(path: str | Path | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """Policy and train overrides from a YAML file with top-level `policy:` and `train:` sections.

    Raises:
        TrainingError: for unknown sections or keys (each named with the valid choices).
    """
    if path is None:
        return {}, {}
    import yaml

    raw = yaml.safe_load(Path(path).read_text()) or {}
    unknown = set(raw) - {"policy", "train", "description"}
    if unknown:
        raise TrainingError(f"{path}: unknown sections {sorted(unknown)}; allowed: policy, train, description")
    policy, train = raw.get("policy") or {}, raw.get("train") or {}
    for section, values, allowed in (("policy", policy, POLICY_KEYS), ("train", train, TRAIN_KEYS)):
        bad = sorted(set(values) - allowed)
        if bad:
            raise TrainingError(f"{path}: unknown {section} keys {bad}; allowed: {sorted(allowed)}")
    for key, value in list(policy.items()):
        if isinstance(value, list) and key in TUPLE_KEYS:
            policy[key] = tuple(value)
    if "betas" in train:
        train["betas"] = tuple(train["betas"])
    return policy, train
