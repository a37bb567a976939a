"""The policies committed under results/benchmark/ still load and replay their reports' episodes.

This is the guard for refactors of `vihateleop_policy` and the envs: a committed checkpoint must
keep loading, and its first reported episode must come out the same (same seed, same number of
workers, so the same float rounding; `vihateleop_policy/rollout.py`).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
POLICIES = sorted(p.parent for p in (REPO / "results" / "benchmark").glob("*/policies/*/model.safetensors"))


def test_committed_policies_have_reports():
    for policy in POLICIES:
        report = policy.parents[1] / f"{policy.name}.json"
        assert report.is_file(), f"{policy} has no report {report}"
        assert json.loads(report.read_text())["checkpoint"].endswith(str(policy.relative_to(REPO))), report


@pytest.mark.slow
@pytest.mark.skipif(not POLICIES, reason="no policy committed under results/benchmark/*/policies/ yet")
def test_the_first_committed_policy_replays_its_first_reported_episode():
    from vihateleop_policy.rollout import RolloutSettings, run_episodes

    policy = POLICIES[0]
    report = json.loads((policy.parents[1] / f"{policy.name}.json").read_text())
    first = report["episodes_detail"][0]
    [again] = run_episodes(policy, report["task"], 1, first["seed"], workers=report["workers"], progress=False,
                           settings=RolloutSettings(report.get("inference_steps"), report.get("action_steps"),
                                                    report.get("touch_off", False), report.get("blend_steps")))  # fmt: skip
    n_steps = first.get("n_steps", first.get("length"))  # reports written before December 2026 call it "length"
    assert (again.success, again.n_steps, again.progress) == (first["success"], n_steps, first["progress"])
