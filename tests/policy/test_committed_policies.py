"""The policies committed under results/benchmark/ still load and replay their reports' episodes.

This is the guard for refactors of `vihateleop_policy` and the envs: a committed checkpoint must
keep loading, and its first reported episode must come out the same (same seed, same batch of
episodes and the same kind of CPU, so the same float rounding; `vihateleop_policy/rollout.py`).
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


def _report(policy: Path) -> dict:
    return json.loads((policy.parents[1] / f"{policy.name}.json").read_text())


@pytest.mark.slow
@pytest.mark.skipif(not POLICIES, reason="no policy committed under results/benchmark/*/policies/ yet")
def test_a_committed_policy_replays_its_first_reported_episode():
    """Exactly, step for step, where a report was made on this kind of CPU (`report.cpu`): other
    instruction sets round differently and the contact physics turns that into another trajectory.
    Elsewhere the first policy must still load and reach its first episode's outcome."""
    from vihateleop_policy.report import cpu
    from vihateleop_policy.rollout import RolloutSettings, run_episodes

    same_cpu = [p for p in POLICIES if f", {cpu()}, " in _report(p)["machine"]]
    policy = (same_cpu or POLICIES)[0]
    report = _report(policy)
    first = report["episodes_detail"][0]
    batch = report.get("batch_size", report["workers"])  # a Ray report ran each episode in a batch of one
    [again] = run_episodes(policy, report["task"], 1, first["seed"], workers=batch, progress=False,
                           settings=RolloutSettings(report.get("inference_steps"), report.get("action_steps"),
                                                    report.get("touch_off", False), report.get("blend_steps")))  # fmt: skip
    n_steps = first.get("n_steps", first.get("length"))  # reports written before December 2026 call it "length"
    if same_cpu:
        assert (again.success, again.n_steps, again.progress) == (first["success"], n_steps, first["progress"]), policy
    else:
        assert (again.success, again.failure) == (first["success"], first["failure"]), policy
