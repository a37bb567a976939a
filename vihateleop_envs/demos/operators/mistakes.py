"""The steps of an operator episode that were mistakes: spans a policy should not learn from.

A misjudged grasp (`OperatorConfig.grasp_miss_share`) is a mistake from where the operator sets
out on it (the `grasp_miss` event of the episode's `operator_events`) to where the hand has
closed (the `closed` that follows): the approach and the close aimed at the wrong place. What
follows -- lifting, seeing the object stay down, opening, rising and taking hold again -- is what
anyone should do after closing on something, and the recovery a policy should learn.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any


def mistaken_steps(events: Iterable[Mapping[str, Any]], control_dt_s: float) -> list[list[int]]:
    """[first, last] control steps (inclusive) of each mistake in an episode's operator events."""
    spans, started = [], None
    for event in events:
        step = int(round(float(event["t_s"]) / control_dt_s))
        if event["event"] == "grasp_miss":
            started = step
        elif event["event"] == "closed" and started is not None:
            spans.append([started, step])
            started = None
    return spans
