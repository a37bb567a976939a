"""Roll a trained policy out in the task envs: batched inference over Gymnasium vector envs.

Episodes run in lock-step batches of `workers` envs (`BatchEvaluator`; `AsyncVectorEnv` for
workers > 1, one spawned process each, since a child forked after torch has run its thread pool
can deadlock; autoreset off): every env of a batch is reset with its own seed, the policy acts
for all of them at once (receding-horizon chunks through `select_action`), and an env that has
finished keeps being stepped, its outcome already recorded, until the slowest one ends.
Episode i uses seed `seed + i`, so two policies evaluated with the same seed see the same starts.
For a given number of workers the outcomes are exactly reproducible. Across worker counts they are
not bit-identical over long episodes: a batch of 2 rounds the network's float32 arithmetic
differently from a batch of 1 (about 3e-7 rad in the joint targets), and contact-rich episodes
amplify that over hundreds of steps; compare policies with the same `workers`.

On the Ray backend (`run_episodes(backend="ray")`) every episode is a task of its own with a
batch of one (`evaluate_episode`), scheduled anywhere on the cluster; its outcomes are those of
the local backend with `workers=1`, episode for episode.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import torch

from vihateleop_envs.episode import EpisodeOutcome, OutcomeTracker
from vihateleop_envs.episode import summarise as summarise_outcomes

ENV_TO_POLICY = {
    "agent_pos": "observation.state",
    "point_cloud": "observation.point_cloud",
    "point_cloud_rgb": "observation.point_cloud_rgb",
    "tactile_points": "observation.tactile_points",
    "privileged_state": "observation.environment_state",
}


class EvaluationInterrupted(KeyboardInterrupt):
    """Ctrl-C during `run_episodes`: `results` holds the episodes that had finished."""

    def __init__(self, results: list[EpisodeResult]):
        super().__init__(f"interrupted after {len(results)} finished episodes")
        self.results = results


@dataclass(kw_only=True)
class EpisodeResult(EpisodeOutcome):
    """An evaluated episode: its index in the evaluation, its seed, and its `EpisodeOutcome`."""

    index: int
    seed: int

    @classmethod
    def of(cls, index: int, seed: int, outcome: EpisodeOutcome) -> EpisodeResult:
        return cls(index=index, seed=seed, **asdict(outcome))

    def to_dict(self) -> dict[str, Any]:
        row = asdict(self)
        return {"index": row.pop("index"), "seed": row.pop("seed")} | row


@dataclass(frozen=True)
class RolloutSettings:
    """How a checkpoint acts at rollout where that may differ from how it was trained.

    inference_steps: DDIM steps per chunk (None: the checkpoint's own; the noise schedule it was
        trained with stays, DDIM can skip through it with any number of steps).
    action_steps: actions of each sampled chunk executed before the next is sampled (None: the
        checkpoint's `n_action_steps`; 1 .. horizon - n_obs_steps + 1; fewer react sooner, at
        more inference per second).
    touch_off: the tactile pads read no deformation (the taxels keep their positions, which the
        hand's kinematics give anyway): a visual-tactile policy's own ablation of touch.
    blend_steps: cross-fade each new chunk's first k actions from the last chunk's predictions
        (None: the checkpoint's `chunk_blend_steps`; 0 .. what a chunk predicts past its executed part).
    episode_noise: sample every chunk of an episode from the same initial noise, drawn from its
        stream at the episode's start, so that the sampler maps each observation to one chunk and
        does not draw a new one of the demonstrations' variations (a new hover point, a new
        timing) every chunk; False draws new noise for every chunk.
    """

    inference_steps: int | None = None
    action_steps: int | None = None
    touch_off: bool = False
    blend_steps: int | None = None
    episode_noise: bool = False

    def as_report(self) -> dict[str, Any]:
        """The report fields that name these settings (`evaluation.finished_report` compares them)."""
        return {"inference_steps": self.inference_steps, "action_steps": self.action_steps, "touch_off": self.touch_off,
                "blend_steps": self.blend_steps, "episode_noise": self.episode_noise}  # fmt: skip


class PolicyRunner:
    """A checkpoint (`save_pretrained` folder) with its processors, acting on batched env observations
    under `settings` (`RolloutSettings`)."""

    def __init__(self, checkpoint: str | Path, batch_size: int, device: str = "cpu", freeze: bool = True,
                 settings: RolloutSettings = RolloutSettings()):  # fmt: skip
        import vihateleop_policy  # noqa: F401  (registers the policy type and its processor step)
        from lerobot.policies.factory import make_pre_post_processors

        from vihateleop_policy.modeling_vitac import ViTacDiffusionPolicy

        self.checkpoint = Path(checkpoint)
        if not (self.checkpoint / "model.safetensors").is_file():
            raise FileNotFoundError(f"{self.checkpoint} is not a policy checkpoint (no model.safetensors)")
        self.policy = ViTacDiffusionPolicy.from_pretrained(self.checkpoint)
        self.settings = settings
        c = self.policy.config
        if settings.inference_steps is not None:
            if not 1 <= settings.inference_steps <= c.num_train_timesteps:
                raise ValueError(f"inference_steps must lie in [1, {c.num_train_timesteps}], got {settings.inference_steps}")
            c.num_inference_steps = int(settings.inference_steps)
        if settings.action_steps is not None:
            if not 1 <= settings.action_steps <= c.horizon - c.n_obs_steps + 1:
                raise ValueError(f"action_steps must lie in [1, {c.horizon - c.n_obs_steps + 1}] for this policy, "
                                 f"got {settings.action_steps}")  # fmt: skip
            c.n_action_steps = int(settings.action_steps)
            self.policy.reset()
        if settings.blend_steps is not None:
            c.chunk_blend_steps = int(settings.blend_steps)
        if not 0 <= c.chunk_blend_steps <= c.max_chunk_blend_steps:
            raise ValueError(f"blend_steps must lie in [0, {c.max_chunk_blend_steps}] for this policy with {c.n_action_steps} "
                             f"actions per chunk, got {c.chunk_blend_steps}")  # fmt: skip
        if settings.touch_off and not c.uses_tactile:
            raise ValueError(f"touch_off ablates a visual-tactile policy's touch; {self.checkpoint} is {c.modality} (it has none)")
        c.device = device
        self.policy.to(device)
        self.pre, self.post = make_pre_post_processors(
            c, pretrained_path=str(self.checkpoint), preprocessor_overrides={"device_processor": {"device": device}},
        )  # fmt: skip
        if freeze:
            self.policy.model.freeze_for_inference(batch_size)
        self.keys = {env_key: key for env_key, key in ENV_TO_POLICY.items() if key in self.policy.observation_keys}
        self.flange = None
        if c.action_space == "flange":
            from vihateleop_policy.action_space import FlangeActionDecoder

            self.flange = FlangeActionDecoder(batch_size)
        self.anchors = c.anchor_rule
        if self.anchors is not None:  # the min-max range the positions are normalised over, to move them to a new anchor
            from lerobot.processor import UnnormalizerProcessorStep

            stats = next(step for step in self.post.steps if isinstance(step, UnnormalizerProcessorStep)).stats["action"]
            self._position_low, self._position_high = np.asarray(stats["min"])[:3], np.asarray(stats["max"])[:3]
            from vihateleop_policy.anchors import LatchedCentroids

            self._latched = LatchedCentroids(self.anchors) if self.anchors.latch_fraction > 0 else None

    @property
    def modality(self) -> str:
        return self.policy.config.modality

    @property
    def anchor_objects(self) -> np.ndarray | None:
        """The current chunk's anchor per env (W,): its index in the anchor rule's colours, -1 for
        the origin (no object visible); None before the first chunk or for an unanchored policy."""
        if self.anchors is None or self._anchor is None:
            return None
        onehot = self._anchor_features[:, : self.anchors.n_objects]
        return np.where(onehot.any(axis=1), onehot.argmax(axis=1), -1)

    @property
    def anchor_positions(self) -> np.ndarray | None:
        """The current chunk's anchor per env (W, 3), m, in the point cloud's frame (the arm's base
        frame): what its flange positions are relative to. None where `anchor_objects` is."""
        return None if self.anchors is None or self._anchor is None else self._anchor.copy()

    def reset(self, seeds: list[int]) -> None:
        """New episodes: clear the queues; one noise stream per env, seeded by its episode's seed,
        so an episode's sampling noise does not depend on which other episodes share its batch."""
        self.policy.reset()
        if self.flange is not None:
            self.flange.reset()
        self._generators = [torch.Generator().manual_seed(int(s)) for s in seeds]
        self._episode_noise = None
        self._start_cloud = None
        self._anchor = None
        if self.anchors is not None and self._latched is not None:
            self._latched.reset()

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Batched env observations (W, ...) -> joint targets (W, A) float32 (a flange-space policy's
        actions through its `FlangeActionDecoder`)."""
        batch = {key: torch.as_tensor(np.asarray(observation[env_key]), dtype=torch.float32) for env_key, key in self.keys.items()}
        new_chunk = not self.policy._queues["action"]
        if self.flange is not None:
            state = self.flange.kinematics.state(observation["agent_pos"], arm_joints=self.policy.config.flange_state_arm_joints)
            if self.anchors is not None:
                state = self._anchored_state(observation, state, new_chunk)
            batch["observation.state"] = torch.as_tensor(state, dtype=torch.float32)
        if self.settings.touch_off:  # a copy: as_tensor shares the env's observation arrays
            taxels = batch["observation.tactile_points"].clone()
            taxels[..., 3] = 0.0
            batch["observation.tactile_points"] = taxels
        noise = None
        if new_chunk:
            shape = (self.policy.config.horizon, self.policy.config.output_features["action"].shape[0])
            if self._episode_noise is None or not self.settings.episode_noise:
                self._episode_noise = torch.stack([torch.randn(shape, generator=g) for g in self._generators])
            noise = self._episode_noise
        with torch.no_grad():
            action = self.post(self.policy.select_action(self.pre(batch), noise=noise)).cpu().numpy()
        if self.flange is not None:
            if self.anchors is not None:
                from vihateleop_policy.anchors import expand

                action[:, :3] = expand(action[:, :3], self.anchors.compand_m) + self._anchor
            action = self.flange.decode(action, observation["agent_pos"])
        return action.astype(np.float32)

    def _anchored_state(self, observation: dict[str, np.ndarray], state: np.ndarray, new_chunk: bool) -> np.ndarray:
        """The flange state relative to the anchor of the current chunk, its columns appended;
        at a new chunk the anchor is chosen anew (`anchors.choose_anchors`) and the last chunk's
        unexecuted predictions, which the new chunk is blended from, are moved to its terms. The
        latched centroids are updated at every observation."""
        from vihateleop_policy.anchors import anchor_state, choose_anchors, pinch_reference

        cloud, rgb = np.asarray(observation["point_cloud"]), np.asarray(observation["point_cloud_rgb"])
        if self._start_cloud is None:
            self._start_cloud = (cloud.copy(), rgb.copy())
        if self._latched is None:
            latched = None
        else:  # every observation, as the data loader's column
            latched = self._latched.update(cloud, rgb, pinch_reference(state, self.anchors) if self.anchors.latch_set else None)
        if new_chunk:
            anchor, self._anchor_features = choose_anchors(cloud, rgb, *self._start_cloud, state, self.anchors, latched)
            if self._anchor is not None:
                self.policy.map_pending(partial(self._reanchor, self._anchor, anchor))
            self._anchor = anchor
        return anchor_state(state[:, None], self._anchor, self._anchor_features, self.anchors.compand_m)[:, 0]

    def _reanchor(self, old: np.ndarray, new: np.ndarray, pending: torch.Tensor) -> torch.Tensor:
        """Normalised predictions (B, T, A) whose positions are relative to anchors `old` (B, 3)
        -> relative to `new`."""
        from vihateleop_policy.anchors import reanchor_normalised

        moved = pending.clone()
        if self.anchors.compand_m == 0:  # min-max normalised: an anchor moved by d moves them by 2 d / range
            delta = 2 * (old - new) / (self._position_high - self._position_low)
            moved[..., :3] += torch.as_tensor(delta, dtype=torch.float32).to(pending)[:, None, :]
        else:
            positions = reanchor_normalised(pending[..., :3].double().cpu().numpy(), old, new, self._position_low,
                                            self._position_high, self.anchors.compand_m)  # fmt: skip
            moved[..., :3] = torch.as_tensor(positions).to(pending)
        return moved


def _env_info(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Env i's entries of a vector env's batched info (the keys `OutcomeTracker` reads)."""
    out: dict[str, Any] = {}
    for key in ("is_success", "failure", "truncation_reason", "pad_force_n", "peak_finger_force_n"):
        mask = info.get(f"_{key}")
        if key in info and (mask is None or mask[i]):
            value = info[key][i]
            out[key] = value.item() if hasattr(value, "item") and np.ndim(value) == 0 else value
    terms = info.get("reward_terms")
    if terms and info["_reward_terms"][i]:
        out["reward_terms"] = {key: float(value[i]) for key, value in terms.items() if not key.startswith("_")}
    return out


class BatchEvaluator:
    """A policy and `workers` envs of one task, evaluating episodes in lock-step batches.

    `settings`: `RolloutSettings`; `max_steps` shortens the task's time limit (quick checks;
    reports use the task's own); `render`: keep envs that can render video frames.
    """

    def __init__(self, checkpoint: str | Path, task: str, workers: int = 1, render: bool = False, max_steps: int | None = None,
                 settings: RolloutSettings = RolloutSettings(), device: str = "cpu"):  # fmt: skip
        import gymnasium as gym
        from gymnasium.vector import AutoresetMode

        import vihateleop_envs
        from vihateleop_policy.device import resolve_device

        torch.set_num_threads(1)
        self.workers = workers
        self.runner = PolicyRunner(checkpoint, workers, device=resolve_device(device), settings=settings)
        env_kwargs: dict[str, Any] = {"render_mode": "rgb_array", "render_size": (240, 320)} if render else {}
        if max_steps is not None:
            env_kwargs["max_episode_steps"] = max_steps
        if self.runner.policy.config.privileged_state:
            env_kwargs["include_privileged_state"] = True
        self.envs = gym.make_vec(
            vihateleop_envs.env_id(task), num_envs=workers, vectorization_mode="async" if workers > 1 else "sync",
            vector_kwargs={"autoreset_mode": AutoresetMode.DISABLED, **({"context": "spawn"} if workers > 1 else {})},
            **env_kwargs,
        )  # fmt: skip
        self.control_dt_s = float(self.envs.get_attr("control_dt_s")[0])
        self.limit = int(self.envs.get_attr("max_episode_steps")[0]) if max_steps is None else int(max_steps)
        self.finished: dict[int, EpisodeResult] = {}
        """The current batch's episodes that have ended (by env slot), read after an interrupt."""

    def run_batch(self, indices: list[int], seeds: list[int], video_slots: set[int] = frozenset(),
                  on_steps: Callable[[int], None] | None = None) -> tuple[list[EpisodeResult], dict[int, list[np.ndarray]]]:  # fmt: skip
        """Episodes `indices` with `seeds` (at most `workers`; a short batch is padded with copies of
        its last seed, stepped and ignored). Returns their results and, for the env slots in
        `video_slots`, every second frame. `on_steps(n)` counts the steps as they happen (an
        episode that ends early adds its remaining steps at once, for a steps-based progress bar)."""
        n = len(indices)
        seeds = list(seeds) + [seeds[-1]] * (self.workers - n)
        obs, _ = self.envs.reset(seed=seeds)
        self.runner.reset(seeds)
        done = np.zeros(self.workers, bool)
        done[n:] = True
        trackers = [OutcomeTracker(self.control_dt_s) for _ in range(self.workers)]
        frames: dict[int, list[np.ndarray]] = {k: [] for k in video_slots if k < n}
        self.finished = {}
        count = on_steps or (lambda steps: None)
        while not done.all():
            action = self.runner.act(obs)
            obs, _, terminated, truncated, info = self.envs.step(action)
            if frames and max(t.n_steps for t in trackers) % 2 == 0:
                rendered = self.envs.render()
                for k in frames:
                    if not done[k]:
                        frames[k].append(rendered[k])
            live = np.flatnonzero(~done)
            count(int(sum(1 for k in live if k < n)))
            for k in live:
                if trackers[k].update(_env_info(info, k), terminated[k], truncated[k]):
                    done[k] = True
                    self.finished[k] = EpisodeResult.of(indices[k], seeds[k], trackers[k].outcome())
                    if k < n:
                        count(max(0, self.limit - trackers[k].n_steps))
        return [self.finished[k] for k in range(n)], frames

    def close(self, terminate: bool = False) -> None:
        self.envs.close(terminate=terminate)


_worker_evaluators: dict[tuple, BatchEvaluator] = {}


def evaluate_episode(checkpoint: str, sha1: str, task: str, index: int, seed: int, max_steps: int | None = None,
                     settings: RolloutSettings = RolloutSettings(), device: str = "cpu") -> EpisodeResult:  # fmt: skip
    """One episode with a batch of one, the policy and env cached in this process: a Ray task's
    job (`run_episodes(backend="ray")`). Its outcome equals `run_episodes(workers=1)`'s. `sha1`
    (`checkpoint_sha1`, hashed once by the caller) keys the cache, so new weights at the same
    path are loaded afresh."""
    key = (str(checkpoint), sha1, task, max_steps, settings, device)
    if key not in _worker_evaluators:
        _worker_evaluators[key] = BatchEvaluator(checkpoint, task, 1, max_steps=max_steps, settings=settings, device=device)
    [result], _ = _worker_evaluators[key].run_batch([index], [seed])
    return result


def checkpoint_sha1(checkpoint: str | Path) -> str:
    """SHA-1 of a checkpoint's weights: what reports and caches key on."""
    import hashlib

    return hashlib.sha1((Path(checkpoint) / "model.safetensors").read_bytes()).hexdigest()


def run_episodes(
    checkpoint: str | Path,
    task: str,
    episodes: int,
    seed: int,
    workers: int = 1,
    videos: int = 0,
    video_dir: str | Path | None = None,
    progress: bool = True,
    max_steps: int | None = None,
    settings: RolloutSettings = RolloutSettings(),
    device: str = "cpu",
    backend: str = "local",
    address: str | None = None,
) -> list[EpisodeResult]:
    """Evaluate a checkpoint on `episodes` episodes of `task` with seeds seed .. seed + episodes - 1.

    `max_steps` shortens the task's time limit (for quick checks; reports use the task's own);
    `settings` (`RolloutSettings`) override the checkpoint's DDIM steps and executed actions per
    chunk, or switch its touch off; `device` is where the policy runs ("auto": a GPU if any).
    `backend="ray"` runs each episode as a Ray task (`vihateleop_envs.distributed`; `address`
    picks the cluster, `workers` the CPUs of a private local instance) with a batch of one, so
    its outcomes equal the local backend's with `workers=1`; it renders no videos.
    """
    from tqdm import tqdm

    from vihateleop_envs.distributed import check_backend

    check_backend(backend, address, videos)
    if backend == "ray":
        return _run_on_ray(checkpoint, task, episodes, seed, workers, progress, max_steps, settings, device, address)
    evaluator = BatchEvaluator(checkpoint, task, workers, render=bool(videos), max_steps=max_steps, settings=settings, device=device)
    results: list[EpisodeResult] = []
    # Steps, not episodes: a failing episode runs for minutes.
    bar = tqdm(total=episodes * evaluator.limit, desc=f"eval {task} ({evaluator.runner.modality})", unit="step", disable=not progress)
    try:
        for start in range(0, episodes, workers):
            indices = list(range(start, min(start + workers, episodes)))
            slots = {k for k, i in enumerate(indices) if i < videos}
            batch, frames = evaluator.run_batch(indices, [seed + i for i in indices], slots, bar.update)
            results.extend(batch)
            bar.set_postfix(episodes=f"{len(results)}/{episodes}", success=f"{sum(r.success for r in results)}/{len(results)}")
            if video_dir is not None:
                _write_clips(Path(video_dir), {indices[k]: clip for k, clip in frames.items() if clip}, seed)
    except KeyboardInterrupt as interrupt:
        bar.close()
        evaluator.close(terminate=True)
        raise EvaluationInterrupted(results + [evaluator.finished[k] for k in sorted(evaluator.finished)]) from interrupt
    except BaseException:
        bar.close()
        evaluator.close(terminate=True)
        raise
    bar.close()
    evaluator.close()
    return results


def clip_path(video_dir: Path, index: int, seed: int) -> Path:
    """Where episode `index` of an evaluation starting at `seed` has its video."""
    return Path(video_dir) / f"episode_{index:04d}_seed{seed + index}.mp4"


def _write_clips(video_dir: Path, clips: dict[int, list[np.ndarray]], seed: int) -> None:
    """Episode index -> frames (every second step), as 10 fps MP4 files."""
    import imageio.v2 as imageio

    for index, clip in clips.items():
        video_dir.mkdir(parents=True, exist_ok=True)
        imageio.mimwrite(clip_path(video_dir, index, seed), clip, fps=10, macro_block_size=8)


def _run_on_ray(checkpoint, task, episodes, seed, workers, progress, max_steps, settings, device, address):
    from tqdm import tqdm

    from vihateleop_envs.distributed import run_tasks

    sha1 = checkpoint_sha1(checkpoint)
    jobs = [(str(checkpoint), sha1, task, i, seed + i, max_steps, settings, device) for i in range(episodes)]
    results: dict[int, EpisodeResult] = {}
    bar = tqdm(total=episodes, desc=f"eval {task} on Ray", unit="ep", disable=not progress)
    try:
        for index, result in run_tasks(evaluate_episode, jobs, address=address, num_cpus=workers):
            results[index] = result
            bar.update()
            bar.set_postfix(success=f"{sum(r.success for r in results.values())}/{len(results)}")
    except KeyboardInterrupt as interrupt:
        raise EvaluationInterrupted([results[i] for i in sorted(results)]) from interrupt
    finally:
        bar.close()
    return [results[i] for i in range(episodes)]


def summarise(results: list[EpisodeResult]) -> dict[str, Any]:
    """`vihateleop_envs.episode.summarise` of evaluated episodes."""
    return summarise_outcomes([r.to_dict() for r in results])


def timestamp() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
