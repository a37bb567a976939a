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

from vihateleop_envs.episode import EpisodeOutcome, OutcomeTracker
from vihateleop_envs.episode import summarise as summarise_outcomes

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
            trackers = [OutcomeTracker(dt) for _ in range(workers)]
            frames: dict[int, list[np.ndarray]] = {k: [] for k, i in enumerate(indices) if i < videos}
            while not done.all():
                action = runner.act(obs)
                obs, _, terminated, truncated, info = envs.step(action)
                if frames and max(t.n_steps for t in trackers) % 2 == 0:
                    rendered = envs.render()
                    for k in frames:
                        if not done[k]:
                            frames[k].append(rendered[k])
                live = np.flatnonzero(~done)
                bar.update(int(sum(1 for k in live if k < len(indices))))
                for k in live:
                    if trackers[k].update(_env_info(info, k), terminated[k], truncated[k]):
                        done[k] = True
                        outcome[k] = EpisodeResult.of(indices[k], seeds[k], trackers[k].outcome())
                        if k < len(indices):
                            bar.update(max(0, limit - trackers[k].n_steps))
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
    """`vihateleop_envs.episode.summarise` of evaluated episodes."""
    return summarise_outcomes([r.to_dict() for r in results])


def timestamp() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
