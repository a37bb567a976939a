"""Recording teleoperated episodes: the session's `RecorderHook` feeding an `EpisodeRecorder`.

`TeleopSession` calls its recorder once per step with the observation the action was computed
against (before the step), the action, the operator frame, the duties sent after the step and
the step's info. `EpisodeRecorder.record` wants the observation *after* the step as well, which
the hook only sees at the next call; `TeleopRecorder` therefore holds each step back by one
call and completes it with the next call's observation, and `finish(final_observation)` closes
the last step with the session's latest observation. The frames are exactly those the expert
collection writes (observation t, action t, outcome of step t), plus per arm (session order:
right first):

- `operator.wrist_pose` (n_arms, 7): the wrist pose read this step, tracker frame, xyz + wxyz;
- `operator.keypoints` (n_arms, 21, 3): the keypoints read this step (as sent, m);
- `operator.engaged` (n_arms,): engaged this step;
- `haptics.duty` (n_arms, 3): the duties sent after the step (thumb, index, middle);
- `action.executed` (A,): in a perturbed collection only, what the robot executed (`action`
  is what the operator commanded).

A hand missing from a frame (or a frame missing) is recorded as not engaged, with the last pose
and keypoints seen for it (zeros before any), since the format holds no NaN.
"""

from __future__ import annotations

from collections import Counter
from typing import Any, Mapping

import numpy as np

from vihateleop_envs.demos.format import Episode
from vihateleop_envs.demos.recorder import EpisodeRecorder
from vihateleop_envs.teleop.inputs import OperatorFrame


class TeleopRecorder:
    """A `RecorderHook` writing one episode through an `EpisodeRecorder` (module docstring).

    Args:
        recorder: the episode recorder (not yet started).
        sides: the session's sides in action order (`TeleopSession.sides`).
    """

    def __init__(self, recorder: EpisodeRecorder, sides: list[str] | tuple[str, ...]):
        self.recorder = recorder
        self.sides = tuple(sides)
        self._pending: tuple | None = None
        self._started = False
        self._last_pose = {s: np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]) for s in self.sides}
        self._last_keypoints = {s: np.zeros((21, 3)) for s in self.sides}
        self.stats: Counter = Counter()

    def __call__(self, observation, action, frame: OperatorFrame | None, duties: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> None:
        if not self._started:
            self.recorder.start(observation)
            self._started = True
        else:
            self._flush(observation)
        self._pending = (np.asarray(action).copy(), self._operator(frame), self._duties(duties), info)
        self._count(info)

    def _operator(self, frame: OperatorFrame | None) -> dict[str, np.ndarray]:
        poses, keypoints, engaged = [], [], []
        for side in self.sides:
            hand = None if frame is None else frame.hand(side)
            if hand is not None and hand.wrist is not None:
                self._last_pose[side] = np.asarray(hand.wrist.to_list())
            if hand is not None and hand.keypoints_m is not None:
                self._last_keypoints[side] = np.asarray(hand.keypoints_m, float)
            tracked = hand is not None and hand.wrist is not None and hand.keypoints_m is not None
            poses.append(self._last_pose[side])
            keypoints.append(self._last_keypoints[side])
            engaged.append(bool(tracked and hand.engaged))
        return {"wrist_pose": np.stack(poses), "keypoints": np.stack(keypoints), "engaged": np.array(engaged)}

    def _duties(self, duties: Mapping[str, np.ndarray]) -> np.ndarray:
        return np.stack([np.asarray(duties.get(side, np.zeros(3)), float) for side in self.sides])

    def _count(self, info: Mapping[str, Any]) -> None:
        teleop = info.get("teleop", {})
        for side in self.sides:
            side_info = teleop.get(side, {})
            arm = side_info.get("arm", {})
            hand = side_info.get("hand", {})
            self.stats["steps"] += 1
            self.stats["ik_failed"] += int(bool(arm.get("ik_failed")))
            self.stats["clamped"] += int(bool(arm.get("clamped")))
            self.stats["rate_limited"] += int(bool(arm.get("rate_limited")))
            self.stats["retarget_failed"] += int(bool(hand.get("ran")) and not hand.get("success", False))

    def _flush(self, next_observation) -> None:
        if self._pending is None:
            return
        action, operator, duties, info = self._pending
        executed = info.get("teleop", {}).get("executed_action")
        self.recorder.record(action, next_observation, info["reward"], info["terminated"], info["truncated"], info,
                             operator=operator, haptic_duty=duties, executed_action=executed)  # fmt: skip
        self._pending = None

    def finish(self, final_observation, extra_meta: Mapping[str, Any] | None = None) -> Episode:
        """Close the last step with the session's latest observation; the recorded episode."""
        self._flush(final_observation)
        meta = {"teleop_stats": {k: int(v) for k, v in self.stats.items()}}
        meta.update(extra_meta or {})
        return self.recorder.finish(meta)
