"""The vibration feedback channel of a synthetic operator: the session's haptic sinks, felt late.

`TeleopSession` sends each hand's three filtered duties (thumb, index, middle; 0-255) to that
hand's `HapticSink` after every step. `HapticFeedback.sink(side)` is such a sink: wired into the
session (haptics on), it keeps the duties it receives, and the operator feels them through
`felt(side, delay_steps)`, the duties of `delay_steps` control steps ago (a tactile reaction
time). With haptics off the collection simply does not wire it: the session still computes
and records the duties, the operator never gets them.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.serial_link import HapticSink, encode_frame

HISTORY_STEPS = 64


class _FeedbackSink(HapticSink):
    def __init__(self, history: deque):
        self._history = history

    def send(self, duty: np.ndarray) -> bool:
        encode_frame(duty)  # validates like a device link would
        self._history.append(np.asarray(duty, float).copy())
        return True


class HapticFeedback:
    """Per-side duty histories filled by the session's sinks and read by the operator."""

    def __init__(self, sides: tuple[str, ...] | list[str] = ("right",)):
        self.sides = tuple(sides)
        self._history = {side: deque(maxlen=HISTORY_STEPS) for side in self.sides}
        self._sinks = {side: _FeedbackSink(self._history[side]) for side in self.sides}

    def sink(self, side: str) -> HapticSink:
        """The sink to give the session for `side`."""
        if side not in self._sinks:
            raise ConfigError(f"no feedback channel for side {side!r}; available: {list(self.sides)}")
        return self._sinks[side]

    def sinks(self) -> dict[str, HapticSink]:
        return dict(self._sinks)

    def clear(self) -> None:
        """Forget everything felt (a new episode: the motors are off)."""
        for history in self._history.values():
            history.clear()

    def felt(self, side: str, delay_steps: int = 0) -> np.ndarray:
        """The duties (3,) sent `delay_steps` steps before the latest one (zeros before any)."""
        history = self._history[side]
        if len(history) <= delay_steps:
            return np.zeros(3)
        return history[-1 - delay_steps].copy()
