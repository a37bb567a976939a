"""Training loop of the vitac_diffusion policy: AdamW, cosine schedule with warm-up, EMA, clipping.

Run layout (`out/`):

    config.json                   the resolved run configuration (policy and training)
    loss.csv, loss.png            step, loss, learning rate, samples/s
    validation.csv                with `holdout_episodes`: open-loop error on the held-out episodes
                                  at every checkpoint (`validation.py`), also drawn in loss.png
    checkpoints/step_NNNNNN/      every `checkpoint_every` steps and at the end:
        pretrained_model/         EMA weights as a LeRobot policy (config.json,
                                  model.safetensors) + pre/post-processor pipelines
        training_state.pt         raw and EMA weights, optimiser, scheduler, sampler and RNG
                                  states, loss history
    checkpoints/last              name of the newest complete checkpoint (written last)
    final -> the last checkpoint's pretrained_model (a copy), the one evaluation uses

Checkpoints (`checkpoints.py`: their files and the resume rule; `training_log.py`: the CSV files
and the plot) are written into a temporary folder and renamed, so a killed run loses at most
`checkpoint_every` steps; `resume=True` continues from `checkpoints/last` bit for bit (same
batches, same noise) because every random stream (the window sampler, the torch generator for
diffusion noise and steps) is part of the state.

Data-parallel training: launched by `torchrun --nproc_per_node=K train.py ...` (one process
per GPU, or per CPU worker with the gloo backend), each rank takes every K-th window of the same
global batch (`batch_size` is the global batch), gradients are averaged by
DistributedDataParallel, and rank 0 writes checkpoints (with every rank's noise-generator state).
"""

from __future__ import annotations

import copy
import json
import logging
import math
import os
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import draccus
import numpy as np
import torch
from diffusers.optimization import get_cosine_schedule_with_warmup
from lerobot.configs.policies import PreTrainedConfig

from vihateleop_envs.files import write_text_atomic
from vihateleop_policy.action_space import FlangeKinematics
from vihateleop_policy.anchors import AnchorRule, anchor_batch, anchored_statistics, latched_column
from vihateleop_policy.augmentation import draw_shifts, shift_scene, widen_positions
from vihateleop_policy.checkpoints import publish_final, readable_state, resume_differences, write_checkpoint
from vihateleop_policy.configuration_vitac import (
    ACTION, ENV_STATE, LATCHED_CENTROIDS, POINT_CLOUD, POINT_RGB, STATE, TACTILE_POINTS, ViTacDiffusionConfig, policy_features,
)
from vihateleop_policy.device import resolve_device
from vihateleop_policy.data import RandomWindowSampler, WindowDataset, WindowSpec, check_lowpass_cutoff, mistake_windows
from vihateleop_policy.contact_change import add_lagged_column
from vihateleop_policy.grasp_memory import add_grasp_column
from vihateleop_policy.train_config import (  # noqa: F401  (TrainConfig and friends are part of this module's API)
    BUDGET_KEYS, EXECUTION_KEYS, OPTIMISER_KEYS, POLICY_KEYS, TRAIN_KEYS, TrainConfig, TrainingError, load_run_config,
)
from vihateleop_policy.training_log import describe_validation, write_training_log
from vihateleop_policy.validation import holdout_frames, open_loop_error

logger = logging.getLogger("vihateleop.train")


def _anchor_features(overrides: dict[str, Any]) -> int:
    """How many state columns object anchors add under these policy settings (0 without them)."""
    colours = overrides.get("object_anchor_colours")
    if colours is None:
        return 0
    try:
        return AnchorRule(tuple(tuple(c) for c in colours), offsets=bool(overrides.get("object_anchor_offsets"))).n_features
    except (TypeError, ValueError) as exc:
        raise TrainingError(f"bad policy settings: object_anchor_colours: {exc}") from exc


def _ema_update(ema: torch.nn.Module, model: torch.nn.Module, decay: float) -> None:
    with torch.no_grad():
        for e, p in zip(ema.parameters(), model.parameters()):
            e.mul_(decay).add_(p.detach(), alpha=1 - decay)


def dataset_settings(meta, provenance: dict[str, Any]) -> dict[str, Any]:
    """Policy settings a dataset determines (a config may still override them): the taxel grid of
    its tactile maps, and, for datasets that record their task's crop box (converted since the
    box was written into `meta/vihateleop_source.json`), the point-normalisation box: the crop box
    widened to every taxel position in the data, so that neither cloud nor taxels leave [-1, 1]
    (the taxels of a hand at home lie above the crop box). Older datasets keep the config's box."""
    settings: dict[str, Any] = {}
    if "observation.tactile" in meta.features:
        settings["tactile_grid"] = tuple(meta.features["observation.tactile"]["shape"])
    if "crop_min_m" in provenance:
        low, high = np.asarray(provenance["crop_min_m"], float), np.asarray(provenance["crop_max_m"], float)
        taxels = meta.stats.get(TACTILE_POINTS)
        if taxels is not None:
            low = np.minimum(low, np.asarray(taxels["min"], float)[:3])
            high = np.maximum(high, np.asarray(taxels["max"], float)[:3])
        settings["workspace_min_m"] = tuple(round(float(v), 4) for v in low)
        settings["workspace_max_m"] = tuple(round(float(v), 4) for v in high)
    return settings


def _dataset_meta(dataset_root: str | Path):
    """(LeRobot metadata, our provenance record) of a local dataset, or a `TrainingError` naming
    what is missing or unreadable (never a fall-back to the Hub)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    from vihateleop_envs.demos.dataset_check import dataset_provenance, local_file_problems

    problems = local_file_problems(dataset_root)
    if problems:
        raise TrainingError(f"{dataset_root} is not a complete local LeRobot dataset: " + "; ".join(problems))
    try:
        meta = LeRobotDatasetMetadata(f"local/{Path(dataset_root).name}", root=dataset_root)
    except Exception as exc:
        raise TrainingError(f"{dataset_root} is not a readable LeRobot dataset ({exc})") from exc
    return meta, dataset_provenance(dataset_root)


class Trainer:
    """One training run; `run()` trains to `train.steps`, resuming when asked."""

    def __init__(
        self,
        dataset_root: str | Path,
        out: str | Path,
        modality: str,
        policy_overrides: dict[str, Any] | None = None,
        train: TrainConfig | None = None,
        device: str = "auto",
    ):
        from vihateleop_policy.modeling_vitac import ViTacDiffusionPolicy

        self.out = Path(out)
        self.train_cfg = train or TrainConfig()
        torch.set_num_threads(self.train_cfg.num_threads)
        self._setup_processes(device)
        meta, provenance = _dataset_meta(dataset_root)
        inputs = self._configure_policy(meta, provenance, modality, policy_overrides)
        self._load_data(dataset_root, meta, provenance, inputs)
        torch.manual_seed(self.train_cfg.seed)
        self.policy = ViTacDiffusionPolicy(self.policy_cfg).to(self.device)
        self.ema = copy.deepcopy(self.policy).eval()
        self.model = self.policy
        if self.world_size > 1:
            from torch.nn.parallel import DistributedDataParallel

            self.model = DistributedDataParallel(self.policy)
        tc = self.train_cfg
        self.optimizer = torch.optim.AdamW(self.policy.parameters(), lr=tc.lr, betas=tc.betas, weight_decay=tc.weight_decay)
        self.scheduler = get_cosine_schedule_with_warmup(self.optimizer, tc.warmup_steps, tc.steps)
        self.sampler = RandomWindowSampler(self.dataset, tc.batch_size, seed=tc.seed, indices=self.train_frames)
        self.generator = torch.Generator(device="cpu").manual_seed(tc.seed + 1 + self.rank)
        self.step = 0
        self.history: list[dict[str, float]] = []
        self.validation: list[dict[str, float]] = []
        from vihateleop_envs.demos.dataset_check import dataset_fingerprint

        self.run_config = {
            "dataset": str(Path(dataset_root).resolve()), "dataset_frames": len(self.dataset), "training_frames": len(self.train_frames),
            "mistake_windows_skipped": self.mistake_windows_skipped,
            "dataset_fingerprint": dataset_fingerprint(dataset_root), "task": provenance.get("task"),
            "demo_seeds": provenance.get("seeds"), "demo_sources": provenance.get("sources"),
            "modality": modality, "device": self.device,
            "policy": {k: v for k, v in asdict(self.policy_cfg).items() if k in POLICY_KEYS}, "train": asdict(tc),
        }  # fmt: skip

    # ------------------------------------------------------------------ setup
    def _setup_processes(self, device: str) -> None:
        """The device, and with torchrun the rank, world size and process group."""
        try:
            self.device = resolve_device(device)
        except ValueError as exc:
            raise TrainingError(str(exc)) from exc
        self.world_size = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        if self.world_size == 1:
            return
        import torch.distributed as dist

        if self.train_cfg.batch_size % self.world_size:
            raise TrainingError(f"train.batch_size ({self.train_cfg.batch_size}) must be a multiple of the {self.world_size} processes")
        if self.device.startswith("cuda"):
            local_rank = int(os.environ.get("LOCAL_RANK", "0"))
            self.device = f"cuda:{local_rank}"
            torch.cuda.set_device(local_rank)
        if not dist.is_initialized():
            dist.init_process_group("nccl" if self.device.startswith("cuda") else "gloo")

    def _configure_policy(self, meta, provenance: dict[str, Any], modality: str, policy_overrides: dict[str, Any] | None) -> dict:
        """`self.policy_cfg` from the dataset's features and settings, the overrides and the optimiser
        settings of `train` (one source: the checkpoint's config says what trained it); returns the inputs."""
        overrides = dataset_settings(meta, provenance) | dict(policy_overrides or {})
        try:
            inputs, outputs = policy_features(meta.features, modality, bool(overrides.get("privileged_state")),
                                              bool(overrides.get("point_colour")), bool(overrides.get("hand_frame_points")),
                                              overrides.get("action_space", "joints"),
                                              bool(overrides.get("flange_state_arm_joints", True)),
                                              _anchor_features(overrides))  # fmt: skip
        except KeyError as exc:
            raise TrainingError(str(exc.args[0])) from exc
        tc = self.train_cfg
        optimiser = {"optimizer_lr": tc.lr, "optimizer_betas": tuple(tc.betas), "optimizer_weight_decay": tc.weight_decay,
                     "optimizer_grad_clip_norm": tc.grad_clip_norm, "scheduler_warmup_steps": tc.warmup_steps}  # fmt: skip
        try:
            self.policy_cfg = ViTacDiffusionConfig(
                modality=modality, input_features=inputs, output_features=outputs, device=self.device, push_to_hub=False,
                **overrides, **optimiser,
            )  # fmt: skip
        except (TypeError, ValueError) as exc:
            raise TrainingError(f"bad policy settings: {exc}") from exc
        try:  # what every checkpoint writes (PreTrainedConfig._save_pretrained): fail now, not at the first checkpoint
            draccus.encode(self.policy_cfg, PreTrainedConfig)
        except Exception as exc:
            raise TrainingError(f"the policy settings cannot be written to a checkpoint's config.json: {exc}") from exc
        return inputs

    def _load_data(self, dataset_root: str | Path, meta, provenance: dict[str, Any], inputs: dict) -> None:
        """The in-memory windows, the held-out split (less the windows of operator mistakes with
        `skip_mistakes`), the step budget of `epochs`, the processors."""
        from vihateleop_policy.processor_vitac import floor_min_max, make_vitac_diffusion_pre_post_processors

        spec = WindowSpec(
            n_obs_steps=self.policy_cfg.n_obs_steps, horizon=self.policy_cfg.horizon,
            observation_keys=tuple(k for k in (STATE, ENV_STATE, POINT_CLOUD, POINT_RGB, TACTILE_POINTS) if k in inputs),
            episode_start_keys=self.policy_cfg.cloud_keys if self.policy_cfg.scene_context else (),
        )  # fmt: skip
        if self.train_cfg.action_lowpass_hz is not None:
            try:
                check_lowpass_cutoff(self.train_cfg.action_lowpass_hz, meta.fps)
            except ValueError as exc:
                raise TrainingError(f"train.{exc}") from exc
        self.dataset = WindowDataset(dataset_root, spec, action_lowpass_hz=self.train_cfg.action_lowpass_hz)
        recomputed = ()
        if self.policy_cfg.action_space == "flange":
            kinematics = FlangeKinematics()
            arm_joints = self.policy_cfg.flange_state_arm_joints
            self.dataset.transform_column(STATE, lambda joints: kinematics.state(joints, arm_joints=arm_joints))
            self.dataset.transform_column(ACTION, kinematics.actions)
            recomputed = (STATE, ACTION)
        try:
            self.train_frames, self.holdout = holdout_frames(self.dataset.arrays["episode_index"], self.train_cfg.holdout_episodes)
        except ValueError as exc:
            raise TrainingError(f"train.holdout_episodes: {exc}") from exc
        self.mistake_windows_skipped = 0
        if self.train_cfg.skip_mistakes:
            if "operator_mistakes" not in provenance:
                logger.warning("train.skip_mistakes: %s records no operator mistakes; every window is trained on", dataset_root)
            mistaken = mistake_windows(self.dataset.arrays["episode_index"], self.dataset.arrays["frame_index"],
                                       provenance.get("operator_mistakes", {}), spec.action_deltas)  # fmt: skip
            self.mistake_windows_skipped = int(mistaken[self.train_frames].sum())
            self.train_frames = self.train_frames[~mistaken[self.train_frames]]
        if self.train_cfg.epochs is not None:
            steps = math.ceil(self.train_cfg.epochs * len(self.train_frames) / self.train_cfg.batch_size)
            self.train_cfg = replace(self.train_cfg, steps=steps)
        normalised = tuple(k for k in (STATE, ENV_STATE, "action") if k in inputs or k == "action")
        stats = {k: {s: torch.as_tensor(np.asarray(v), dtype=torch.float32) for s, v in meta.stats[k].items()} for k in normalised}
        for k in recomputed:  # columns in the policy's own terms: their statistics from the columns themselves
            column = self.dataset.arrays[k].astype(np.float64)
            stats[k] = {s: torch.as_tensor(getattr(column, s)(axis=0), dtype=torch.float32) for s in ("min", "max", "mean", "std")}
        self.anchors = self.policy_cfg.anchor_rule
        if self.anchors is not None and self.anchors.latch_fraction > 0:
            a = self.dataset.arrays
            latched = latched_column(a[POINT_CLOUD], a[POINT_RGB], a["episode_index"], self.anchors, flange_pose=a[STATE])
            self.dataset.add_frame_column(LATCHED_CENTROIDS, latched)
        if self.policy_cfg.uses_grasp_memory:
            add_grasp_column(self.dataset, self.policy_cfg)
        if self.policy_cfg.uses_contact_change:
            add_lagged_column(self.dataset, self.policy_cfg)
        if self.anchors is not None:  # positions relative to each window's anchor: statistics of the anchored windows
            stats.update(anchored_statistics(self.dataset, self.train_frames, self.anchors))
        if self.policy_cfg.translation_augment_m > 0:  # the shifted flange positions stay within [-1, 1]
            stats = widen_positions(stats, (STATE, ACTION), self.policy_cfg.translation_augment_m)
        stats = floor_min_max(stats, normalised, self.policy_cfg.min_max_floor)
        self.preprocessor, self.postprocessor = make_vitac_diffusion_pre_post_processors(self.policy_cfg, stats)

    # ------------------------------------------------------------------ checkpoints
    def _state(self) -> dict[str, Any]:
        return {
            "step": self.step,
            "model": self.policy.state_dict(),
            "ema": self.ema.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "scheduler": self.scheduler.state_dict(),
            "sampler": self.sampler.state(),
            "generators": self._gather(self.generator.get_state()),
            "torch_rng": torch.get_rng_state(),
            "history": self.history,
            "validation": self.validation,
            "run_config": self.run_config,
        }

    def _gather(self, value):
        """[value of rank 0, ..., value of rank K-1] (a one-element list without distribution)."""
        if self.world_size == 1:
            return [value]
        import torch.distributed as dist

        out = [None] * self.world_size
        dist.all_gather_object(out, value)
        return out

    def _barrier(self) -> None:
        if self.world_size > 1:
            import torch.distributed as dist

            dist.barrier()

    def save_checkpoint(self) -> Path:
        state = self._state()  # collective: every rank takes part
        if self.rank == 0:
            path = write_checkpoint(self.out, self.step, [self.ema, self.preprocessor, self.postprocessor], state)
        else:
            path = self.out / "checkpoints" / f"step_{self.step:06d}"
        self._barrier()
        return path

    def load_checkpoint(self) -> None:
        path, state = readable_state(self.out, self.device)
        saved = state["run_config"]
        differences = resume_differences(saved, self.run_config)
        if differences:
            raise TrainingError(f"checkpoint {path} was made with other settings or data; start a new run (another --out) or use them: "
                                + "; ".join(differences))  # fmt: skip
        try:
            self.policy.load_state_dict(state["model"])
            self.ema.load_state_dict(state["ema"])
        except RuntimeError as exc:
            raise TrainingError(f"checkpoint {path} does not fit this model: {exc}") from exc
        self.optimizer.load_state_dict(state["optimizer"])
        self.scheduler.load_state_dict(state["scheduler"])
        self.sampler.load_state(state["sampler"])
        generators = state["generators"] if "generators" in state else [state["generator"]]  # single-process checkpoints of v0.1
        if len(generators) != self.world_size:
            raise TrainingError(f"checkpoint {path} was written by {len(generators)} processes, this run has {self.world_size}")
        self.generator.set_state(generators[self.rank])
        torch.set_rng_state(state["torch_rng"])
        self.history = state["history"]
        self.validation = state.get("validation", [])
        self.step = state["step"]
        saved_steps = int(saved["train"]["steps"])
        if self.train_cfg.steps < self.step:
            raise TrainingError(f"checkpoint {path} is at step {self.step}, beyond the {self.train_cfg.steps} steps asked for")
        self.run_config["extended_from"] = list(saved.get("extended_from", []))
        if self.train_cfg.steps != saved_steps:
            # The cosine schedule is re-stretched to the new total: from here on the learning rate is
            # the new schedule's value at this step (a jump up when extending a finished run).
            self.run_config["extended_from"].append(saved_steps)
            self.scheduler = get_cosine_schedule_with_warmup(self.optimizer, self.train_cfg.warmup_steps, self.train_cfg.steps,
                                                             last_epoch=self.step - 1)  # fmt: skip
            logger.info("extending %s from %d to %d steps (cosine schedule re-stretched)", self.out, saved_steps, self.train_cfg.steps)
        logger.info("resumed %s at step %d", self.out, self.step)

    # ------------------------------------------------------------------ loop
    def train_step(self) -> float:
        indices = self.sampler.next_indices()[self.rank :: self.world_size]
        raw = self.dataset.batch(indices)
        if self.policy_cfg.translation_augment_m > 0:
            raw = shift_scene(raw, draw_shifts(len(indices), self.policy_cfg.translation_augment_m, self.generator))
        if self.anchors is not None:
            raw, _ = anchor_batch(raw, self.anchors)
        batch = self.preprocessor(raw)
        if self.policy_cfg.state_noise_std > 0:
            state = batch[STATE]
            batch[STATE] = state + self.policy_cfg.state_noise_std * torch.randn(state.shape, generator=self.generator).to(state)
        self.policy.train()
        with torch.autocast(self.device.split(":")[0], dtype=torch.bfloat16, enabled=self.train_cfg.bf16):
            loss, _ = self.model(batch, generator=self.generator)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.train_cfg.grad_clip_norm)
        self.optimizer.step()
        self.scheduler.step()
        self.step += 1
        decay = min(self.train_cfg.ema_decay, (1 + self.step) / (10 + self.step))
        _ema_update(self.ema, self.policy, decay)
        return float(loss.detach())

    def run(self, resume: bool = False, progress: bool = True) -> Path:
        """Train to `train.steps`; returns `out/final` (the EMA policy of the last checkpoint)."""
        from tqdm import tqdm

        self.out.mkdir(parents=True, exist_ok=True)
        if resume:
            self.load_checkpoint()
        elif (self.out / "checkpoints" / "last").exists():
            raise TrainingError(f"{self.out} already holds a run; pass --resume to continue it or choose another --out")
        if self.rank == 0:
            write_text_atomic(self.out / "config.json", json.dumps(self.run_config, indent=2, default=str))
        tc = self.train_cfg
        bar = tqdm(total=tc.steps, initial=self.step, desc=f"train {self.policy_cfg.modality}", unit="step", disable=not progress or self.rank != 0)
        window_start, window_steps, losses = time.perf_counter(), 0, []
        while self.step < tc.steps:
            losses.append(self.train_step())
            window_steps += 1
            bar.update()
            if self.step % tc.log_every == 0 or self.step == tc.steps:
                elapsed = time.perf_counter() - window_start
                row = {"step": self.step, "loss": float(np.mean(losses)), "lr": self.scheduler.get_last_lr()[0],
                       "samples_per_s": window_steps * tc.batch_size / max(elapsed, 1e-9)}  # fmt: skip
                self.history.append(row)
                bar.set_postfix(loss=f"{row['loss']:.4f}", samples_s=f"{row['samples_per_s']:.0f}")
                window_start, window_steps, losses = time.perf_counter(), 0, []
            if self.step % tc.checkpoint_every == 0 or self.step == tc.steps:
                if len(self.holdout) and self.rank == 0:
                    self.validate()
                self.save_checkpoint()
                if self.rank == 0:
                    write_training_log(self.out, self.history, self.validation, f"{self.policy_cfg.modality} policy")
        bar.close()
        if self.rank == 0:
            publish_final(self.out)
            write_training_log(self.out, self.history, self.validation, f"{self.policy_cfg.modality} policy")
        self._barrier()
        return self.out / "final"

    def validate(self) -> dict[str, float]:
        """Open-loop error of the EMA policy on the held-out frames (`validation.py`), logged."""
        self.ema.eval()
        batch = self.dataset.batch(self.holdout)
        if self.anchors is not None:  # errors of anchored positions are those of the positions
            batch, _ = anchor_batch(batch, self.anchors)
        compand_m = self.anchors.compand_m if self.anchors is not None else 0.0
        row = {"step": self.step} | open_loop_error(self.ema, self.preprocessor, self.postprocessor, batch, seed=self.train_cfg.seed,
                                                    compand_m=compand_m)  # fmt: skip
        self.validation.append(row)
        logger.info("step %d: held-out open-loop error %s", self.step, describe_validation(row))
        return row
