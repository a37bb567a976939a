"""One episode, accounted the same way whoever drives the env: expert, operator, person or policy.

`OutcomeTracker` reads each step's `info` (and `terminated` / `truncated`) and keeps what an
episode's outcome needs: whether and when it first succeeded, the task failure or truncation
reason, the largest pad force, the fragile tasks' peak finger force, and the largest value of
each dense reward term (`progress`: how far the episode got). `run_episode` is the loop around
it. Collection, teleop recording, the study and policy evaluation all use these, so a success,
a failure reason and a summary mean the same thing in a demo folder and in a benchmark report.

Failure reasons, first match wins (`failure_reason`): the task's own failure (`broken`,
`dropped`, `spilled`, ...), a planning failure of a scripted expert (`planning`), the env's or
driver's truncation reason (`time_limit`, `physics_unstable: ...`, `operator_gave_up`,
`operator_finished`), `time_limit` for a truncation without a reason (a `TimeLimit` wrapper),
else `unknown`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np

from vihateleop_envs.stats import wilson_interval

NOT_PROGRESS = frozenset({"success", "gentle"})
"""Reward terms left out of `progress`: success is recorded already, and the fragile tasks'
`gentle` penalty is covered by `peak_finger_force_n` (its episode maximum says nothing)."""

StepResult = tuple[Any, float, bool, bool, dict[str, Any]]
"""What `env.step` returns: observation, reward, terminated, truncated, info."""


class Milestone(NamedTuple):
    """A stage of a task that an episode reached when the largest value of one of its progress
    terms exceeded a threshold: `Milestone("tube in the hole", "insert", 0.0)` is reached when
    `progress["insert"] > 0`. Tasks list theirs in order (`ViHaTeleopEnv.milestones`)."""

    label: str
    term: str
    above: float

    def reached(self, progress: Mapping[str, float]) -> bool:
        return float(progress.get(self.term, -np.inf)) > self.above


def failure_reason(
    *, failure: str | None = None, truncation_reason: str | None = None, truncated: bool = False, planning_failure: str | None = None
) -> str:
    """Why an unsuccessful episode ended (precedence in the module docstring)."""
    return failure or ("planning" if planning_failure else None) or truncation_reason or ("time_limit" if truncated else "unknown")


@dataclass
class EpisodeOutcome:
    """How one episode ended."""

    success: bool
    failure: str | None
    """None on success, else `failure_reason`."""
    n_steps: int
    completion_time_s: float | None
    """Time of the first successful step (s), None without success."""
    peak_contact_force_n: float = 0.0
    """Largest normal force on any pad face during the episode (N)."""
    peak_finger_force_n: float | None = None
    """Fragile tasks: the largest single-finger force on the object (N, checked at 500 Hz)."""
    progress: dict[str, float] = field(default_factory=dict)
    """The largest value of each dense reward term over the episode, less `NOT_PROGRESS` (the
    task docstrings define them; e.g. PegInHole `lift` 1 once the tube cleared the rim, CubeStack
    `stacked` cubes on the tower). Shows where failed episodes stop."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class OutcomeTracker:
    """Accumulates one episode's outcome from its steps; `update` after every `env.step`."""

    def __init__(self, control_dt_s: float):
        self.control_dt_s = float(control_dt_s)
        self.n_steps = 0
        self.ended = False
        self._first_success_step: int | None = None
        self._failure: str | None = None
        self._truncation_reason: str | None = None
        self._truncated = False
        self._peak_pad_n = 0.0
        self._peak_finger_n: float | None = None
        self._progress: dict[str, float] = {}

    def update(self, info: Mapping[str, Any], terminated: bool, truncated: bool) -> bool:
        """Take one step's outcome; returns True once the episode has ended (terminated or truncated)."""
        self.n_steps += 1
        if info.get("is_success") and self._first_success_step is None:
            self._first_success_step = self.n_steps
        pads = info.get("pad_force_n")
        if pads is not None and np.size(pads):
            self._peak_pad_n = max(self._peak_pad_n, float(np.max(pads)))
        if info.get("peak_finger_force_n") is not None:
            self._peak_finger_n = float(info["peak_finger_force_n"])
        for key, value in (info.get("reward_terms") or {}).items():
            if key not in NOT_PROGRESS:
                self._progress[key] = max(self._progress.get(key, -np.inf), float(value))
        self._failure = info.get("failure") or self._failure
        self._truncation_reason = info.get("truncation_reason") or self._truncation_reason
        self._truncated = self._truncated or bool(truncated)
        self.ended = self.ended or bool(terminated) or bool(truncated)
        return self.ended

    def end(self, reason: str) -> None:
        """End the episode from outside the env (an operator that finished or gave up)."""
        self._truncation_reason = reason
        self.ended = True

    @property
    def success(self) -> bool:
        return self._first_success_step is not None

    @property
    def truncation_reason(self) -> str | None:
        return self._truncation_reason

    def outcome(self, planning_failure: str | None = None) -> EpisodeOutcome:
        success = self.success
        failure = None
        if not success:
            failure = failure_reason(failure=self._failure, truncation_reason=self._truncation_reason, truncated=self._truncated,
                                     planning_failure=planning_failure)  # fmt: skip
        return EpisodeOutcome(
            success=success, failure=failure, n_steps=self.n_steps,
            completion_time_s=round(self._first_success_step * self.control_dt_s, 3) if success else None,
            peak_contact_force_n=round(self._peak_pad_n, 4), peak_finger_force_n=self._peak_finger_n,
            progress={key: round(value, 4) for key, value in self._progress.items()},
        )  # fmt: skip

    @property
    def task_failure(self) -> str | None:
        """The task's own failure (`info["failure"]`), None if there was none."""
        return self._failure


def run_episode(
    step: Callable[[], StepResult],
    max_steps: int,
    control_dt_s: float,
    after_step: Callable[[int, StepResult], None] | None = None,
    stop: Callable[[], str | None] | None = None,
) -> tuple[EpisodeOutcome, OutcomeTracker]:
    """Step an already reset episode until it ends, for at most `max_steps` steps.

    Args:
        step: one control step of whatever drives the env (`env.step(expert.act())`, a teleop
            session's `step`), returning env.step's five values.
        after_step: called with the step index and its result (recording, video frames).
        stop: asked after each step that did not end the episode; a reason (str) ends it there
            as that truncation reason (an operator that finished or gave up).

    Returns the outcome and the tracker (for its task failure and truncation reason)."""
    tracker = OutcomeTracker(control_dt_s)
    for index in range(max_steps):
        result = step()
        tracker.update(result[4], result[2], result[3])
        if after_step is not None:
            after_step(index, result)
        if tracker.ended:
            break
        reason = stop() if stop is not None else None
        if reason:
            tracker.end(reason)
            break
    return tracker.outcome(), tracker


def summarise(outcomes: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Success count and rate with the Wilson 95 % interval, mean completion time of the
    successes, failure reasons counted, mean episode length, mean progress (for a 0/1 term the
    fraction of episodes that reached it, for a count the mean reached). `outcomes` are
    `EpisodeOutcome.to_dict()` rows (with `n_steps`); extra keys are ignored."""
    n = len(outcomes)
    k = sum(bool(o["success"]) for o in outcomes)
    times = [o["completion_time_s"] for o in outcomes if o["success"] and o.get("completion_time_s") is not None]
    keys = list(outcomes[0].get("progress") or {}) if outcomes else []
    return {
        "episodes": n,
        "successes": k,
        "success_rate": k / n if n else 0.0,
        "wilson_95": list(wilson_interval(k, n)),
        "mean_completion_time_s": float(np.mean(times)) if times else None,
        "failure_reasons": dict(Counter(o["failure"] for o in outcomes if not o["success"])),
        "mean_length_steps": float(np.mean([o["n_steps"] for o in outcomes])) if outcomes else None,
        "mean_progress": {key: float(np.mean([(o.get("progress") or {}).get(key, 0.0) for o in outcomes])) for key in keys},
    }
