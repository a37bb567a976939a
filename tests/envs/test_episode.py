"""One episode's outcome: the tracker and the loop that collection, the study and evaluation share."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import vihateleop_envs
from vihateleop_envs.episode import OutcomeTracker, failure_reason, run_episode, summarise


@pytest.mark.parametrize(
    "kwargs, expected",
    [
        ({"failure": "broken", "truncation_reason": "time_limit", "truncated": True, "planning_failure": "no IK"}, "broken"),
        ({"truncation_reason": "operator_gave_up", "planning_failure": "no IK"}, "planning"),
        ({"truncation_reason": "physics_unstable: MuJoCo warning", "truncated": True}, "physics_unstable: MuJoCo warning"),
        ({"truncated": True}, "time_limit"),
        ({}, "unknown"),
    ],
)
def test_failure_reasons_follow_one_precedence(kwargs, expected):
    assert failure_reason(**kwargs) == expected


def test_the_tracker_keeps_first_success_peaks_and_progress():
    tracker = OutcomeTracker(control_dt_s=0.05)
    steps = [
        {"is_success": False, "pad_force_n": np.array([0.5, 2.0, 0.0]), "reward_terms": {"lift": 0.0, "success": 0.0}},
        {"is_success": True, "pad_force_n": np.array([1.0, 0.1, 0.0]), "reward_terms": {"lift": 1.0, "success": 10.0},
         "peak_finger_force_n": 1.2},
        {"is_success": False, "pad_force_n": np.array([0.0, 0.0, 0.0]), "reward_terms": {"lift": 0.0, "gentle": -1.0}},
    ]  # fmt: skip
    ended = [tracker.update(info, terminated=False, truncated=k == 2) for k, info in enumerate(steps)]
    outcome = tracker.outcome()
    assert ended == [False, False, True]
    assert (outcome.success, outcome.failure, outcome.n_steps, outcome.completion_time_s) == (True, None, 3, 0.1)
    assert outcome.peak_contact_force_n == 2.0 and outcome.peak_finger_force_n == 1.2
    assert outcome.progress == {"lift": 1.0}  # the maximum, without `success` and `gentle`


def test_run_episode_on_a_real_env_ends_at_the_limit_or_when_the_driver_stops():
    env = gym.make(vihateleop_envs.env_id("ChipGrasp")).unwrapped
    env.reset(seed=3)
    home = env.home_targets()
    frames = []
    outcome, tracker = run_episode(lambda: env.step(home), 4, env.control_dt_s, after_step=lambda k, result: frames.append(k))
    assert outcome.n_steps == 4 and frames == [0, 1, 2, 3] and not tracker.ended  # the caller's limit, not the env's
    env.reset(seed=3)
    infos = []
    outcome, tracker = run_episode(lambda: env.step(home), 50, env.control_dt_s, after_step=lambda k, result: infos.append(result[4]),
                                   stop=lambda: "operator_finished" if env.time_s > 0.2 else None)  # fmt: skip
    assert outcome.failure == "operator_finished" and 4 <= outcome.n_steps <= 6 and tracker.ended
    assert set(outcome.progress) == set(infos[-1]["reward_terms"]) - {"success", "gentle"}
    env.close()


def test_summaries_count_successes_reasons_and_progress():
    rows = [{"success": True, "failure": None, "completion_time_s": 2.0, "n_steps": 40, "progress": {"lift": 1.0}},
            {"success": False, "failure": "broken", "completion_time_s": None, "n_steps": 10, "progress": {"lift": 0.0}},
            {"success": False, "failure": "broken", "completion_time_s": None, "n_steps": 30, "progress": {"lift": 1.0}}]  # fmt: skip
    summary = summarise(rows)
    assert (summary["episodes"], summary["successes"], summary["failure_reasons"]) == (3, 1, {"broken": 2})
    assert summary["mean_length_steps"] == pytest.approx(80 / 3) and summary["mean_progress"] == {"lift": pytest.approx(2 / 3)}
    low, high = summary["wilson_95"]
    assert low < 1 / 3 < high and summary["mean_completion_time_s"] == 2.0
