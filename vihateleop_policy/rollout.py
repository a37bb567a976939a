"""Roll a trained policy out in the task envs: batched inference over Gymnasium vector envs.

Episodes run in lock-step batches of `workers` envs (`AsyncVectorEnv` for workers > 1, one
spawned process each, since a child forked after torch has run its thread pool can deadlock; autoreset off): every env of a batch is reset with its own seed, the policy acts
for all of them at once (receding-horizon chunks through `select_action`), and an env that has
finished keeps being stepped, its outcome already recorded, until the slowest one ends.
Episode i uses seed `seed + i`, so two policies evaluated with the same seed see the same starts.
For a given number of workers the outcomes are exactly reproducible. Across worker counts they are
not bit-identical over long episodes: a batch of 2 rounds the network's float32 arithmetic
differently from a batch of 1 (about 3e-7 rad in the joint targets), and contact-rich episodes
amplify that over hundreds of steps; compare policies with the same `workers`.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

ENV_TO_POLICY = {
    "agent_pos": "observation.state",
    "point_cloud": "observation.point_cloud",
    "tactile_points": "observation.tactile_points",
    "privileged_state": "observation.environment_state",
}


class EvaluationInterrupted(KeyboardInterrupt):
    """Ctrl-C during `run_episodes`: `results` holds the episodes that had finished."""

    def __init__(self, results: list[EpisodeResult]):
        super().__init__(f"interrupted after {len(results)} finished episodes")
        self.results = results


@dataclass
class EpisodeResult:
    index: int
    seed: int
    success: bool
    failure: str | None
    length: int
    completion_time_s: float | None
    peak_contact_force_n: float
    """Largest normal force on any pad face during the episode (N)."""
    peak_finger_force_n: float | None
    """Fragile tasks: the largest single-finger force on the object (N, checked at 500 Hz)."""
    progress: dict[str, float] | None = None
    """How far the episode got: the largest value of each dense reward term over the episode (the
    task docstrings define them; e.g. PegInHole `lift` 1 once the tube cleared the rim, CubeStack
    `stacked` cubes on the tower, FruitPlace `in_basket` fruits). Shows where failed episodes stop."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class PolicyRunner:
    """A checkpoint (`save_pretrained` folder) with its processors, acting on batched env observations.

    `inference_steps` overrides the checkpoint's DDIM steps (the noise schedule it was trained
    with stays; DDIM can skip through it with any number of steps); `action_steps` how many
    actions of each sampled chunk are executed before the next is sampled (1 .. horizon -
    n_obs_steps + 1; fewer react sooner, at more inference per second)."""

    def __init__(self, checkpoint: str | Path, batch_size: int, device: str = "cpu", freeze: bool = True,
                 inference_steps: int | None = None, action_steps: int | None = None):  # fmt: skip
        import vihateleop_policy  # noqa: F401  (registers the policy type and its processor step)
        from lerobot.policies.factory import make_pre_post_processors

        from vihateleop_policy.modeling_vitac import ViTacDiffusionPolicy

        self.checkpoint = Path(checkpoint)
        if not (self.checkpoint / "model.safetensors").is_file():
            raise FileNotFoundError(f"{self.checkpoint} is not a policy checkpoint (no model.safetensors)")
        self.policy = ViTacDiffusionPolicy.from_pretrained(self.checkpoint)
        if inference_steps is not None:
            if not 1 <= inference_steps <= self.policy.config.num_train_timesteps:
                raise ValueError(f"inference_steps must lie in [1, {self.policy.config.num_train_timesteps}], got {inference_steps}")
            self.policy.config.num_inference_steps = int(inference_steps)
        if action_steps is not None:
            c = self.policy.config
            if not 1 <= action_steps <= c.horizon - c.n_obs_steps + 1:
                raise ValueError(f"action_steps must lie in [1, {c.horizon - c.n_obs_steps + 1}] for this policy, got {action_steps}")
            c.n_action_steps = int(action_steps)
            self.policy.reset()
        self.policy.config.device = device
        self.policy.to(device)
        self.pre, self.post = make_pre_post_processors(
            self.policy.config, pretrained_path=str(self.checkpoint),
            preprocessor_overrides={"device_processor": {"device": device}},
        )  # fmt: skip
        if freeze:
            self.policy.model.freeze_for_inference(batch_size)
        self.keys = {env_key: key for env_key, key in ENV_TO_POLICY.items() if key in self.policy.observation_keys}

    @property
    def modality(self) -> str:
        return self.policy.config.modality

    def reset(self, seeds: list[int]) -> None:
        """New episodes: clear the queues; one noise stream per env, seeded by its episode's seed,
        so an episode's sampling noise does not depend on which other episodes share its batch."""
        self.policy.reset()
        self._generators = [torch.Generator().manual_seed(int(s)) for s in seeds]

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Batched env observations (W, ...) -> joint targets (W, A) float32."""
        batch = {key: torch.as_tensor(np.asarray(observation[env_key]), dtype=torch.float32) for env_key, key in self.keys.items()}
        noise = None
        if not self.policy._queues["action"]:  # a new chunk will be sampled
            shape = (self.policy.config.horizon, self.policy.config.output_features["action"].shape[0])
            noise = torch.stack([torch.randn(shape, generator=g) for g in self._generators])
        with torch.no_grad():
            action = self.post(self.policy.select_action(self.pre(batch), noise=noise))
        return action.cpu().numpy().astype(np.float32)


def _scalar(info: dict[str, Any], key: str, i: int, default=None):
    if key not in info:
        return default
    mask = info.get(f"_{key}")
    if mask is not None and not mask[i]:
        return default
    value = info[key][i]
    return value.item() if hasattr(value, "item") and np.ndim(value) == 0 else value


NOT_PROGRESS = {"success", "gentle"}
"""Reward terms left out of `EpisodeResult.progress`: success is recorded already, and the fragile
tasks' `gentle` penalty is covered by `peak_finger_force_n` (its episode maximum says nothing)."""


def _terms(info: dict[str, Any], i: int) -> dict[str, float]:
    """Env i's dense reward terms of this step, less `NOT_PROGRESS`."""
    terms = info.get("reward_terms")
    if not terms or not info["_reward_terms"][i]:
        return {}
    return {key: float(value[i]) for key, value in terms.items() if not key.startswith("_") and key not in NOT_PROGRESS}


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
    inference_steps: int | None = None,
    action_steps: int | None = None,
    device: str = "cpu",
) -> list[EpisodeResult]:
    """Evaluate a checkpoint on `episodes` episodes of `task` with seeds seed .. seed + episodes - 1.

    `max_steps` shortens the task's time limit (for quick checks; reports use the task's own);
    `inference_steps` and `action_steps` override the checkpoint's DDIM steps and executed
    actions per chunk (`PolicyRunner`); `device` is where the policy runs ("auto": a GPU if any).
    """
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode
    from tqdm import tqdm

    import vihateleop_envs

    torch.set_num_threads(1)
    from vihateleop_policy.device import resolve_device

    runner = PolicyRunner(checkpoint, workers, device=resolve_device(device), inference_steps=inference_steps, action_steps=action_steps)
    env_kwargs: dict[str, Any] = {"render_mode": "rgb_array", "render_size": (240, 320)} if videos else {}
    if max_steps is not None:
        env_kwargs["max_episode_steps"] = max_steps
    if runner.policy.config.privileged_state:
        env_kwargs["include_privileged_state"] = True
    envs = gym.make_vec(
        vihateleop_envs.env_id(task), num_envs=workers, vectorization_mode="async" if workers > 1 else "sync",
        vector_kwargs={"autoreset_mode": AutoresetMode.DISABLED, **({"context": "spawn"} if workers > 1 else {})},
        **env_kwargs,
    )  # fmt: skip
    dt = float(envs.get_attr("control_dt_s")[0])
    results: list[EpisodeResult] = []
    outcome: dict[int, EpisodeResult] = {}
    limit = int(envs.get_attr("max_episode_steps")[0]) if max_steps is None else int(max_steps)
    # Steps, not episodes: a failing episode runs for minutes. An episode that ends early adds its
    # remaining steps at once, so the total (episodes x time limit) stays an upper bound.
    bar = tqdm(total=episodes * limit, desc=f"eval {task} ({runner.modality})", unit="step", disable=not progress)
    try:
        for start in range(0, episodes, workers):
            indices = list(range(start, min(start + workers, episodes)))
            seeds = [seed + i for i in indices] + [seed + indices[-1]] * (workers - len(indices))
            obs, _ = envs.reset(seed=seeds)
            runner.reset(seeds)
            done = np.zeros(workers, bool)
            done[len(indices) :] = True  # padding envs of a short last batch
            steps = np.zeros(workers, int)
            first_success = [None] * workers
            peak_pad = np.zeros(workers)
            peak_finger = [None] * workers
            progress: list[dict[str, float]] = [{} for _ in range(workers)]
            frames: dict[int, list[np.ndarray]] = {k: [] for k, i in enumerate(indices) if i < videos}
            while not done.all():
                action = runner.act(obs)
                obs, _, terminated, truncated, info = envs.step(action)
                if frames and steps.max() % 2 == 0:
                    rendered = envs.render()
                    for k in frames:
                        if not done[k]:
                            frames[k].append(rendered[k])
                live = np.flatnonzero(~done)
                bar.update(int(sum(1 for k in live if k < len(indices))))
                for k in live:
                    steps[k] += 1
                    pads = _scalar(info, "pad_force_n", k)
                    if pads is not None:
                        peak_pad[k] = max(peak_pad[k], float(np.max(pads)))
                    finger = _scalar(info, "peak_finger_force_n", k)
                    if finger is not None:
                        peak_finger[k] = float(finger)
                    for key, value in _terms(info, k).items():
                        progress[k][key] = max(progress[k].get(key, -np.inf), value)
                    if first_success[k] is None and bool(_scalar(info, "is_success", k, False)):
                        first_success[k] = steps[k]
                    if terminated[k] or truncated[k]:
                        done[k] = True
                        success = first_success[k] is not None
                        failure = None
                        if not success:
                            failure = _scalar(info, "failure", k) or _scalar(info, "truncation_reason", k) or ("time_limit" if truncated[k] else "unknown")
                        outcome[k] = EpisodeResult(
                            index=indices[k], seed=seeds[k], success=success, failure=failure, length=int(steps[k]),
                            completion_time_s=round(first_success[k] * dt, 3) if success else None,
                            peak_contact_force_n=round(float(peak_pad[k]), 4), peak_finger_force_n=peak_finger[k],
                            progress={key: round(v, 4) for key, v in progress[k].items()},
                        )  # fmt: skip
                        if k < len(indices):
                            bar.update(max(0, limit - int(steps[k])))
            results.extend(outcome[k] for k in range(len(indices)))
            outcome = {}
            bar.set_postfix(episodes=f"{len(results)}/{episodes}", success=f"{sum(r.success for r in results)}/{len(results)}")
            if video_dir is not None and frames:
                import imageio.v2 as imageio

                Path(video_dir).mkdir(parents=True, exist_ok=True)
                for k, clip in frames.items():
                    if clip:
                        imageio.mimwrite(Path(video_dir) / f"episode_{indices[k]:04d}_seed{seeds[k]}.mp4", clip, fps=10, macro_block_size=8)
    except KeyboardInterrupt as interrupt:
        bar.close()
        envs.close(terminate=True)
        raise EvaluationInterrupted(results + [outcome[k] for k in sorted(outcome)]) from interrupt
    except BaseException:
        bar.close()
        envs.close(terminate=True)
        raise
    bar.close()
    envs.close()
    return results


def summarise(results: list[EpisodeResult]) -> dict[str, Any]:
    from vihateleop_envs.stats import wilson_interval

    n = len(results)
    k = sum(r.success for r in results)
    low, high = wilson_interval(k, n)
    times = [r.completion_time_s for r in results if r.success]
    failures: dict[str, int] = {}
    for r in results:
        if not r.success:
            failures[r.failure] = failures.get(r.failure, 0) + 1
    return {
        "episodes": n,
        "successes": k,
        "success_rate": k / n if n else 0.0,
        "wilson_95": [low, high],
        "mean_completion_time_s": float(np.mean(times)) if times else None,
        "failure_reasons": failures,
        "mean_length_steps": float(np.mean([r.length for r in results])) if results else None,
        "mean_progress": mean_progress(results),
    }


def mean_progress(results: list[EpisodeResult]) -> dict[str, float]:
    """Mean over episodes of each term's per-episode maximum (for a 0/1 term: the fraction of
    episodes that reached it; for a count such as `stacked`: the mean count reached)."""
    keys = list(results[0].progress or {}) if results else []
    return {key: float(np.mean([(r.progress or {}).get(key, 0.0) for r in results])) for key in keys}


def timestamp() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
