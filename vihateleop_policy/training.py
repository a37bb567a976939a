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

Checkpoints are written into a temporary folder and renamed, so a killed run loses at most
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
import shutil
import time
from dataclasses import MISSING, asdict, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from diffusers.optimization import get_cosine_schedule_with_warmup

from vihateleop_envs.files import save_figure_atomic, write_csv_atomic, write_text_atomic
from vihateleop_policy.configuration_vitac import ENV_STATE, POINT_CLOUD, STATE, TACTILE_POINTS, ViTacDiffusionConfig, policy_features
from vihateleop_policy.device import resolve_device
from vihateleop_policy.data import RandomWindowSampler, WindowDataset, WindowSpec, check_lowpass_cutoff
from vihateleop_policy.train_config import (  # noqa: F401  (TrainConfig and friends are part of this module's API)
    BUDGET_KEYS, EXECUTION_KEYS, OPTIMISER_KEYS, POLICY_KEYS, TRAIN_KEYS, TrainConfig, TrainingError, load_run_config,
)
from vihateleop_policy.validation import holdout_frames, open_loop_error

TRAIN_DEFAULTS = asdict(TrainConfig())
POLICY_DEFAULTS = {f.name: f.default for f in fields(ViTacDiffusionConfig) if f.name in POLICY_KEYS and f.default is not MISSING}

logger = logging.getLogger("vihateleop.train")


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


def _ema_update(ema: torch.nn.Module, model: torch.nn.Module, decay: float) -> None:
    with torch.no_grad():
        for e, p in zip(ema.parameters(), model.parameters()):
            e.mul_(decay).add_(p.detach(), alpha=1 - decay)


def _atomic_dir_replace(tmp: Path, final: Path) -> None:
    if final.exists():
        old = final.with_name(f".{final.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old)
    else:
        os.replace(tmp, final)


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
        from vihateleop_policy.processor_vitac import floor_min_max, make_vitac_diffusion_pre_post_processors

        self.out = Path(out)
        self.train_cfg = train or TrainConfig()
        torch.set_num_threads(self.train_cfg.num_threads)
        try:
            self.device = resolve_device(device)
        except ValueError as exc:
            raise TrainingError(str(exc)) from exc
        self.world_size = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        if self.world_size > 1:
            import torch.distributed as dist

            if self.train_cfg.batch_size % self.world_size:
                raise TrainingError(f"train.batch_size ({self.train_cfg.batch_size}) must be a multiple of the {self.world_size} processes")
            if self.device.startswith("cuda"):
                local_rank = int(os.environ.get("LOCAL_RANK", "0"))
                self.device = f"cuda:{local_rank}"
                torch.cuda.set_device(local_rank)
            if not dist.is_initialized():
                dist.init_process_group("nccl" if self.device.startswith("cuda") else "gloo")
        from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

        from vihateleop_envs.demos.convert import local_file_problems

        problems = local_file_problems(dataset_root)
        if problems:
            raise TrainingError(f"{dataset_root} is not a complete local LeRobot dataset: " + "; ".join(problems))
        try:
            meta = LeRobotDatasetMetadata(f"local/{Path(dataset_root).name}", root=dataset_root)
        except Exception as exc:
            raise TrainingError(f"{dataset_root} is not a readable LeRobot dataset ({exc})") from exc
        from vihateleop_envs.demos.convert import dataset_fingerprint, dataset_provenance

        provenance = dataset_provenance(dataset_root)
        overrides = dataset_settings(meta, provenance) | dict(policy_overrides or {})
        try:
            inputs, outputs = policy_features(meta.features, modality, bool(overrides.get("privileged_state")))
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
        spec = WindowSpec(
            n_obs_steps=self.policy_cfg.n_obs_steps, horizon=self.policy_cfg.horizon,
            observation_keys=tuple(k for k in (STATE, ENV_STATE, POINT_CLOUD, TACTILE_POINTS) if k in inputs),
            episode_start_keys=(POINT_CLOUD,) if self.policy_cfg.scene_context else (),
        )  # fmt: skip
        if self.train_cfg.action_lowpass_hz is not None:
            try:
                check_lowpass_cutoff(self.train_cfg.action_lowpass_hz, meta.fps)
            except ValueError as exc:
                raise TrainingError(f"train.{exc}") from exc
        self.dataset = WindowDataset(dataset_root, spec, action_lowpass_hz=self.train_cfg.action_lowpass_hz)
        try:
            self.train_frames, self.holdout = holdout_frames(self.dataset.arrays["episode_index"], self.train_cfg.holdout_episodes)
        except ValueError as exc:
            raise TrainingError(f"train.holdout_episodes: {exc}") from exc
        if self.train_cfg.epochs is not None:
            steps = math.ceil(self.train_cfg.epochs * len(self.train_frames) / self.train_cfg.batch_size)
            self.train_cfg = replace(self.train_cfg, steps=steps)
        normalised = tuple(k for k in (STATE, ENV_STATE, "action") if k in inputs or k == "action")
        stats = {k: {s: torch.as_tensor(np.asarray(v), dtype=torch.float32) for s, v in meta.stats[k].items()} for k in normalised}
        stats = floor_min_max(stats, normalised, self.policy_cfg.min_max_floor)
        self.preprocessor, self.postprocessor = make_vitac_diffusion_pre_post_processors(self.policy_cfg, stats)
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
        self.run_config = {
            "dataset": str(Path(dataset_root).resolve()), "dataset_frames": len(self.dataset), "training_frames": len(self.train_frames),
            "dataset_fingerprint": dataset_fingerprint(dataset_root), "task": provenance.get("task"),
            "demo_seeds": provenance.get("seeds"), "demo_sources": provenance.get("sources"),
            "modality": modality, "device": self.device,
            "policy": {k: v for k, v in asdict(self.policy_cfg).items() if k in POLICY_KEYS}, "train": asdict(tc),
        }  # fmt: skip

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
        ckpt_root = self.out / "checkpoints"
        name = f"step_{self.step:06d}"
        if self.rank != 0:
            self._barrier()
            return ckpt_root / name
        ckpt_root.mkdir(parents=True, exist_ok=True)
        tmp = ckpt_root / f".{name}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        (tmp / "pretrained_model").mkdir(parents=True)
        self.ema.save_pretrained(tmp / "pretrained_model")
        self.preprocessor.save_pretrained(tmp / "pretrained_model")
        self.postprocessor.save_pretrained(tmp / "pretrained_model")
        torch.save(state, tmp / "training_state.pt")
        _atomic_dir_replace(tmp, ckpt_root / name)
        write_text_atomic(ckpt_root / "last", name)
        self._barrier()
        return ckpt_root / name

    def _readable_state(self, newest: str) -> tuple[Path, dict[str, Any]]:
        """The newest checkpoint whose training state loads, starting at `newest`; an unreadable
        one (truncated by a full disk, damaged) is reported and the one before it is tried."""
        root = self.out / "checkpoints"
        names = sorted((p.name for p in root.glob("step_*") if p.is_dir() and p.name <= newest), reverse=True)
        for name in names:
            path = root / name / "training_state.pt"
            try:
                state = torch.load(path, map_location=self.device, weights_only=False)
            except Exception as exc:  # torch raises RuntimeError, EOFError, UnpicklingError... for damaged files
                logger.warning("%s is unreadable (%s: %s); trying the checkpoint before it", path, type(exc).__name__, exc)
                continue
            if name != newest:
                logger.warning("resuming from %s instead of the damaged %s", name, newest)
            return path, state
        raise TrainingError(f"no readable checkpoint in {root} (tried {', '.join(names) or 'none'})")

    def load_checkpoint(self) -> None:
        last = self.out / "checkpoints" / "last"
        if not last.is_file():
            raise TrainingError(f"nothing to resume in {self.out} (no checkpoints/last)")
        path, state = self._readable_state(last.read_text().strip())
        saved = state["run_config"]

        def results_affecting(config: dict) -> dict:  # how often to log or save, and threads, may change; the budget may grow
            # A setting added to the code after a checkpoint was made counts as its default there.
            train = TRAIN_DEFAULTS | (config.get("train") or {})
            train = {k: v for k, v in train.items() if k not in EXECUTION_KEYS | BUDGET_KEYS}
            return {"modality": config.get("modality"), "policy": POLICY_DEFAULTS | (config.get("policy") or {}), "train": train}

        differences = _differences(results_affecting(saved), results_affecting(self.run_config))
        for key in ("dataset", "dataset_frames", "dataset_fingerprint"):
            if key in saved and saved[key] != self.run_config[key]:
                differences.append(f"{key}: {saved[key]} in the checkpoint, {self.run_config[key]} now")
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
        batch = self.preprocessor(self.dataset.batch(indices))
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
                    self._write_curves()
        bar.close()
        if self.rank == 0:
            last = self.out / "checkpoints" / (self.out / "checkpoints" / "last").read_text().strip()
            tmp = self.out / ".final.tmp"
            shutil.rmtree(tmp, ignore_errors=True)
            shutil.copytree(last / "pretrained_model", tmp)
            _atomic_dir_replace(tmp, self.out / "final")
            self._write_curves()
        self._barrier()
        return self.out / "final"

    def validate(self) -> dict[str, float]:
        """Open-loop error of the EMA policy on the held-out frames (`validation.py`), logged."""
        self.ema.eval()
        row = {"step": self.step} | open_loop_error(self.ema, self.preprocessor, self.postprocessor, self.dataset.batch(self.holdout),
                                                    seed=self.train_cfg.seed)  # fmt: skip
        self.validation.append(row)
        groups = [k[: -len("_mrad")] for k in row if k.endswith("_mrad") and not k.endswith("hold_still_mrad")]
        logger.info("step %d: held-out open-loop error %s", self.step,
                    ", ".join(f"{g} {row[f'{g}_mrad']:.2f} mrad (holding still {row[f'{g}_hold_still_mrad']:.2f})" for g in groups))  # fmt: skip
        return row

    def _write_curves(self) -> None:
        if not self.history:
            return
        if self.validation:
            write_csv_atomic(self.out / "validation.csv", self.validation)
        write_csv_atomic(self.out / "loss.csv", self.history)
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        steps = [r["step"] for r in self.history]
        fig, axes = plt.subplots(1, 2 if self.validation else 1, figsize=(11 if self.validation else 6, 3.5), squeeze=False)
        ax = axes[0, 0]
        ax.plot(steps, [r["loss"] for r in self.history])
        ax.set(xlabel="step", ylabel="diffusion loss (MSE)", yscale="log", title=f"{self.policy_cfg.modality} policy")
        if self.validation:
            right = axes[0, 1]
            groups = [k[: -len("_mrad")] for k in self.validation[0] if k.endswith("_mrad") and not k.endswith("hold_still_mrad")]
            for key, colour in zip(groups, ("C0", "C1", "C2")):
                right.plot([r["step"] for r in self.validation], [r[f"{key}_mrad"] for r in self.validation], "o-", color=colour, label=key)
                right.axhline(self.validation[-1][f"{key}_hold_still_mrad"], color=colour, ls=":", lw=1)
            right.set(xlabel="step", ylabel="held-out open-loop error (mrad)", title="dotted: holding still")
            right.legend(fontsize=8)
        fig.tight_layout()
        save_figure_atomic(fig, self.out / "loss.png")
        plt.close(fig)
