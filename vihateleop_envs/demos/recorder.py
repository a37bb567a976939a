"""Records one episode into the raw demo format (`demos/format.py`), whatever drives the env.

The same recorder serves scripted experts, synthetic operators and a person at the teleop
session loop: call `start(obs)` after `reset`, `record(...)` after every `step`, then `finish()`.
"""

from __future__ import annotations

import datetime as _dt
from typing import Any, Mapping

import numpy as np

from vihateleop_envs import __version__
from vihateleop_envs.demos.format import FORMAT_VERSION, Episode
from vihateleop_envs.episode import OutcomeTracker


class EpisodeRecorder:
    """Accumulates frames (observation before the action, the action, and what followed)."""

    def __init__(
        self,
        *,
        task: str,
        env_id: str,
        seed: int,
        source: str,
        control_dt_s: float,
        env_kwargs: Mapping[str, Any] | None = None,
        source_config: Mapping[str, Any] | None = None,
    ):
        self.meta_base = {
            "format_version": FORMAT_VERSION,
            "task": task,
            "env_id": env_id,
            "env_kwargs": dict(env_kwargs or {}),
            "seed": int(seed),
            "source": source,
            "source_config": dict(source_config or {}),
            "control_dt_s": float(control_dt_s),
        }
        self._frames: dict[str, list[np.ndarray]] = {}
        self._obs: Mapping[str, np.ndarray] | None = None
        self.tracker = OutcomeTracker(control_dt_s)
        self._terminated = self._truncated = False

    @property
    def n_steps(self) -> int:
        return len(self._frames.get("action", []))

    def start(self, observation: Mapping[str, np.ndarray]) -> None:
        self._obs = observation

    def _append(self, key: str, value) -> None:
        self._frames.setdefault(key, []).append(np.asarray(value))

    def record(
        self,
        action: np.ndarray,
        next_observation: Mapping[str, np.ndarray],
        reward: float,
        terminated: bool,
        truncated: bool,
        info: Mapping[str, Any],
        *,
        operator: Mapping[str, np.ndarray] | None = None,
        haptic_duty: np.ndarray | None = None,
        executed_action: np.ndarray | None = None,
    ) -> None:
        """One control step: the observation the action was chosen on, the action, its outcome.

        Args:
            operator: teleop inputs of this step: `wrist_pose` (n_arms, 7), `keypoints`
                (n_arms, 21, 3), `engaged` (n_arms,).
            haptic_duty: (n_arms, 3) vibration duties sent after this step.
            executed_action: what the robot executed when it differs from `action` (a perturbed
                collection, `demos/perturbation.py`); `action` stays the commanded label.
        """
        if self._obs is None:
            raise RuntimeError("EpisodeRecorder.record called before start()")
        for key, value in self._obs.items():
            self._append(f"observation.{key}", value)
        step = self.n_steps
        self._append("action", np.asarray(action, np.float32))
        self._append("reward", np.float32(reward))
        self._append("timestamp_s", np.float64(step * self.meta_base["control_dt_s"]))
        self._append("is_success", bool(info.get("is_success", False)))
        pad_force = info.get("pad_force_n")
        if pad_force is not None:
            self._append("pad_force_n", np.asarray(pad_force, np.float32))
        if "peak_finger_force_n" in info:
            self._append("peak_finger_force_n", np.float32(info["peak_finger_force_n"]))
        if operator is not None:
            self._append("operator.wrist_pose", np.asarray(operator["wrist_pose"], np.float32))
            self._append("operator.keypoints", np.asarray(operator["keypoints"], np.float32))
            self._append("operator.engaged", np.asarray(operator["engaged"], bool))
        if haptic_duty is not None:
            self._append("haptics.duty", np.asarray(haptic_duty, np.float32))
        if executed_action is not None:
            self._append("action.executed", np.asarray(executed_action, np.float32))
        self.tracker.update(info, terminated, truncated)
        self._obs = next_observation
        self._terminated, self._truncated = bool(terminated), bool(truncated)

    def finish(self, extra_meta: Mapping[str, Any] | None = None) -> Episode:
        """The episode so far, with its outcome (`vihateleop_envs.episode`) in the metadata."""
        arrays = {}
        for key, values in self._frames.items():
            stacked = np.stack(values)
            arrays[key] = stacked.astype(np.float32) if stacked.dtype == np.float64 and key != "timestamp_s" else stacked
        outcome = self.tracker.outcome()
        meta = dict(self.meta_base)
        meta.update(
            success=outcome.success,
            failure=self.tracker.task_failure,
            truncation_reason=self.tracker.truncation_reason,
            n_steps=self.n_steps,
            completion_time_s=outcome.completion_time_s,
            progress=outcome.progress,
            peak_contact_force_n=outcome.peak_contact_force_n,
            peak_finger_force_n=outcome.peak_finger_force_n,
            terminated=self._terminated,
            truncated=self._truncated,
            created_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            software_version=__version__,
        )
        meta.update(extra_meta or {})
        return Episode(arrays=arrays, meta=meta)
