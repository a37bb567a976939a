"""The steps of an operator episode that were mistakes: spans a policy should not learn from.

A misjudged grasp (`OperatorConfig.grasp_miss_share`) is a mistake from where the operator sets
out on it (the `grasp_miss` event of the episode's `operator_events`) to where it sees it fail
(the `grasp_failed` of that object that follows) or, should the misjudged pinch hold after all,
to where it is lifted (`picked`). What follows a failure -- opening, rising and taking hold
again -- is the recovery, which a policy should learn; the mistake is only there to lead to it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any


def mistaken_steps(events: Iterable[Mapping[str, Any]], control_dt_s: float) -> list[list[int]]:
    """[first, last] control steps (inclusive) of each mistake in an episode's operator events."""
    spans, started = [], {}
    for event in events:
        step = int(round(float(event["t_s"]) / control_dt_s))
        if event["event"] == "grasp_miss":
            started[event["obj"]] = step
        elif event["event"] in ("grasp_failed", "picked") and event.get("obj") in started:
            spans.append([started.pop(event["obj"]), step])
    return spans
