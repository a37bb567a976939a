"""Recording one demonstration episode: by a scripted expert (`demos/experts.py`) acting in joint
space, or by a synthetic operator (`demos/operators/`) driving the real teleoperation stack
(`teleop.session.TeleopSession` with `operators.OPERATOR_SESSION`), recorded through
`demos/teleop_recording.py` with the operator inputs and the haptic duties. A worker process keeps
one env (and one teleop session per condition) per task and reuses them across its episodes.
`demos/collect.py` runs many of these, resumably, on local workers or Ray.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from vihateleop_envs.demos.format import episode_path, write_episode
from vihateleop_envs.episode import failure_reason, run_episode
from vihateleop_envs.errors import ConfigError

if TYPE_CHECKING:
    from vihateleop_envs.demos.operators import OperatorConfig
    from vihateleop_envs.demos.perturbation import PerturbationConfig

PARALLEL_CHOICES = ("on", "off", "task")
VIDEO_SIZE = (240, 320)
_worker_envs: dict[tuple, Any] = {}
_worker_sessions: dict[tuple, Any] = {}


def worker_env(task: str, render: bool):
    """This worker's env of a task (rendering or not), made once."""
    import gymnasium as gym

    import vihateleop_envs

    key = (task, render)
    if key not in _worker_envs:
        kwargs = {"render_mode": "rgb_array", "render_size": VIDEO_SIZE} if render else {}
        kwargs["include_privileged_state"] = True  # recorded for diagnostics; policies never see it by default
        _worker_envs[key] = gym.make(vihateleop_envs.env_id(task), **kwargs).unwrapped
    return _worker_envs[key]


def record_episode(task: str, source: str, index: int, seed: int, out: str, video: bool, haptics: bool = True,
                   parallel: str = "on", perturbation: PerturbationConfig | None = None,
                   operator_overrides: dict[str, float] | None = None, haptic_events: float = 0.0) -> dict[str, Any]:  # fmt: skip
    """Record episode `index` with `seed` into `out`; returns its summary row. Runs in a worker.
    `haptics`, `parallel`, `perturbation`, `operator_overrides` (`OperatorConfig` fields that
    differ from its defaults) and `haptic_events` (`operators.session_config`) apply to the
    operator source only."""
    if source == "operator":
        from vihateleop_envs.demos.operators import OperatorConfig

        config = OperatorConfig(**operator_overrides) if operator_overrides else None
        return run_operator_episode(task, index, seed, out, video, haptics, parallel, config=config, perturbation=perturbation,
                                    haptic_events=haptic_events)  # fmt: skip
    import vihateleop_envs
    from vihateleop_envs.demos.experts import make_expert
    from vihateleop_envs.demos.recorder import EpisodeRecorder

    env = worker_env(task, video)
    expert = make_expert(task, env)
    obs, _ = env.reset(seed=seed)
    expert.reset()
    recorder = EpisodeRecorder(
        task=task, env_id=vihateleop_envs.env_id(task), seed=seed, source=source, control_dt_s=env.control_dt_s,
        source_config={"expert": type(expert).__name__},
    )  # fmt: skip
    recorder.start(obs)
    frames = [env.render()] if video else []
    started = time.perf_counter()

    def step():
        action = expert.act()
        result = env.step(action)
        recorder.record(action, *result)
        return result

    run_episode(step, env.max_episode_steps, env.control_dt_s, after_step=_frame_grabber(env, frames) if video else None)
    episode = recorder.finish({"planning_failure": expert.planning_failure})
    write_episode(episode_path(out, index), episode)
    if video:
        _write_video(out, index, frames)
    return episode_row(index, episode.meta) | {"wall_s": round(time.perf_counter() - started, 2)}


def _frame_grabber(env, frames: list):
    """An `after_step` that renders every second step into `frames` (videos at 10 fps)."""
    return lambda index, _: frames.append(env.render()) if index % 2 == 1 else None


def _write_video(out: str, index: int, frames: list) -> None:
    import imageio.v2 as imageio

    (Path(out) / "videos").mkdir(exist_ok=True)
    imageio.mimwrite(Path(out) / "videos" / f"episode_{index:06d}.mp4", frames, fps=10, macro_block_size=8)


def check_parallel(parallel: str) -> bool | None:
    """The retargeter's parallelism setting of a `--parallel` choice (None: the task's rule)."""
    if parallel not in PARALLEL_CHOICES:
        raise ConfigError(f"parallel must be one of {PARALLEL_CHOICES}, got {parallel!r}")
    return {"on": True, "off": False, "task": None}[parallel]


def _session(task: str, render: bool, haptics: bool, parallel: str, haptic_events: float = 0.0):
    """This worker's teleop session (and feedback channel) for a task and condition."""
    from vihateleop_envs.demos.operators import HapticFeedback, session_config
    from vihateleop_envs.teleop.inputs import ReplayInput
    from vihateleop_envs.teleop.frames import Pose
    from vihateleop_envs.teleop.session import TeleopSession

    key = (task, render, haptics, parallel, haptic_events)
    if key not in _worker_sessions:
        env = worker_env(task, render)
        sides = [robot.side for robot in env.robots]
        feedback = HapticFeedback(sides) if haptics else None
        idle = ReplayInput.from_keypoints(np.zeros((1, 21, 3)), wrist=Pose.identity())  # replaced per episode
        session = TeleopSession(env, idle, session_config(check_parallel(parallel), haptic_events),
                                sinks=feedback.sinks() if feedback is not None else None)  # fmt: skip
        _worker_sessions[key] = (session, feedback)
    return _worker_sessions[key]


def run_operator_episode(task: str, index: int, seed: int, out: str, video: bool, haptics: bool, parallel: str,
                         config: OperatorConfig | None = None, episode_file: str | None = None,
                         perturbation: PerturbationConfig | None = None, haptic_events: float = 0.0) -> dict[str, Any]:  # fmt: skip
    """One synthetic-operator episode through the teleop stack (module docstring), by an operator
    with `config` (default `OperatorConfig()`), written to `episode_file` (default
    `<out>/episode_<index>.npz`); with `perturbation`, the robot executes the commanded arm
    targets plus its noise (`demos/perturbation.py`), seeded by `seed`; with `haptic_events` > 0
    the haptic mapping renders contact events with that share of the duty."""
    from dataclasses import asdict

    import vihateleop_envs
    from vihateleop_envs.demos.operators import make_operator
    from vihateleop_envs.demos.perturbation import ArmPerturbation
    from vihateleop_envs.demos.recorder import EpisodeRecorder
    from vihateleop_envs.demos.teleop_recording import TeleopRecorder

    env = worker_env(task, video)
    session, feedback = _session(task, video, haptics, parallel, haptic_events)
    operator = make_operator(task, env, seed, session_config=session.config, config=config, feedback=feedback)
    session.source = operator
    session.recorder = None
    session.perturbation = None
    session.reset(seed=seed)
    if perturbation is not None and perturbation.sigma_rad > 0:
        session.perturbation = ArmPerturbation(perturbation, env.control_dt_s, [robot.n_joints for robot in env.robots], seed)
    arm = session.config.arm
    source_config = operator.describe() | {
        "haptics": bool(haptics),
        "parallel": bool(session.parallel),
        "parallel_rule": parallel,
        **({"perturbation": asdict(perturbation)} if session.perturbation is not None else {}),
        "session": {"workspace_low_m": list(arm.workspace.low_m), "workspace_high_m": list(arm.workspace.high_m),
                    "translation_scale": arm.translation_scale, "haptics": asdict(session.config.haptics)},
    }  # fmt: skip
    recorder = EpisodeRecorder(task=task, env_id=vihateleop_envs.env_id(task), seed=seed, source="operator",
                               control_dt_s=env.control_dt_s, source_config=source_config)  # fmt: skip
    hook = TeleopRecorder(recorder, session.sides)
    session.recorder = hook
    frames = [env.render()] if video else []
    started = time.perf_counter()

    def operator_done() -> str | None:
        return ("operator_gave_up" if operator.gave_up else "operator_finished") if operator.finished else None

    try:
        _, tracker = run_episode(session.step, env.max_episode_steps, env.control_dt_s,
                                 after_step=_frame_grabber(env, frames) if video else None, stop=operator_done)  # fmt: skip
    finally:
        session.recorder = None
        session.perturbation = None
    extra = {"operator_events": operator.events, "operator_gave_up": operator.gave_up, "truncation_reason": tracker.truncation_reason}
    episode = hook.finish(session.observation, extra)
    write_episode(Path(episode_file) if episode_file else episode_path(out, index), episode)
    if video:
        _write_video(out, index, frames)
    return episode_row(index, episode.meta) | {"wall_s": round(time.perf_counter() - started, 2)}


def episode_row(index: int, meta: dict[str, Any]) -> dict[str, Any]:
    """An episode's row of the collection summary (and a study trial's), from its metadata."""
    failure = None
    if not meta["success"]:
        failure = failure_reason(failure=meta.get("failure"), truncation_reason=meta.get("truncation_reason"),
                                 truncated=bool(meta.get("truncated")), planning_failure=meta.get("planning_failure"))  # fmt: skip
    progress = meta.get("progress")
    if progress is None and "max_stacked" in meta:  # CubeStack episodes recorded before `progress`
        progress = {"stacked": float(meta["max_stacked"])}
    return {"index": index, "seed": meta["seed"], "success": bool(meta["success"]), "failure": failure,
            "n_steps": meta["n_steps"], "completion_time_s": meta.get("completion_time_s"), "progress": progress or {}}  # fmt: skip
