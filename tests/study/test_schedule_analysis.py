"""Study protocols, schedules and the analysis (checked against SciPy on known data)."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest
import yaml
from scipy import stats as sps

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.study.analysis import analyse, markdown, read_jsonl
from vihateleop_envs.study.protocol import StudyProtocol
from vihateleop_envs.study.schedule import make_schedule

TASKS = ["PegInHole", "CubeStack", "FruitPlace", "BimanualHandover", "EggTransfer", "ChipGrasp"]


def protocol(n: int = 9, seed: int = 0, **extra) -> StudyProtocol:
    raw = {"name": "t", "seed": seed, "tasks": TASKS, "trials_per_condition": 5,
           "participants": [{"id": f"P{i}", "kind": "synthetic", "operator": {"speed_factor": [1.0, 1.1]}} for i in range(n)]} | extra  # fmt: skip
    return StudyProtocol.from_dict(raw)


def test_schedule_is_counterbalanced_complete_and_reproducible():
    p = protocol()
    schedule = make_schedule(p)
    assert len(schedule) == 9 * 6 * 2 * 5 and [t.order for t in schedule] == list(range(len(schedule)))
    first = Counter(next(t.condition for t in schedule if t.participant == pid) for pid in (x.id for x in p.participants))
    assert sorted(first.values()) == [4, 5]  # the two orders differ by at most one participant
    for pid in (x.id for x in p.participants):
        mine = [t for t in schedule if t.participant == pid]
        for block in (0, 1):
            block_trials = [t for t in mine if t.block == block]
            assert len({t.condition for t in block_trials}) == 1
            assert sorted(Counter(t.task for t in block_trials).items()) == sorted((task, 5) for task in TASKS)
        # the same starting scenes in both conditions
        seeds = {(t.task, t.trial, t.condition): t.seed for t in mine}
        assert all(seeds[(task, k, "haptics_off")] == seeds[(task, k, "haptics_on")] for task in TASKS for k in range(5))
    assert [t.to_dict() for t in make_schedule(protocol())] == [t.to_dict() for t in schedule]
    other = make_schedule(protocol(seed=1))
    assert [t.task for t in other] != [t.task for t in schedule]


def test_task_orders_are_randomised_across_participants():
    orders = set()
    schedule = make_schedule(protocol(n=12))
    for pid in {t.participant for t in schedule}:
        orders.add(tuple(dict.fromkeys(t.task for t in schedule if t.participant == pid and t.block == 0)))
    assert len(orders) > 6


@pytest.mark.parametrize(
    "raw, match",
    [
        ({"name": "x", "seed": 0, "tasks": ["Juggling"], "participants": [{"id": "P"}]}, "unknown or no tasks"),
        ({"name": "x", "seed": 0, "tasks": TASKS, "participants": [{"id": "P"}, {"id": "P"}]}, "unique ids"),
        ({"name": "x", "seed": 0, "tasks": TASKS, "participants": [{"id": "P", "kind": "robot"}]}, "kind"),
        ({"name": "x", "seed": 0, "tasks": TASKS, "participants": [{"id": "P"}], "trial_count": 3}, "unknown keys \\['trial_count'\\]"),
        ({"name": "x", "tasks": TASKS, "participants": [{"id": "P"}]}, "missing keys \\['seed'\\]"),
        ({"name": "x", "seed": 0, "tasks": TASKS, "participants": [{"id": "P"}], "factor": "colour"}, "factor"),
    ],
)
def test_malformed_protocols_are_clear_errors(raw, match):
    with pytest.raises(ConfigError, match=match):
        StudyProtocol.from_dict(raw)


def _write_study(folder, rows, likert=(), participants=("A", "B", "C", "D", "E"), kinds=None):
    kinds = kinds or {}
    folder.mkdir(parents=True, exist_ok=True)
    raw = {"name": "known", "seed": 0, "tasks": ["PegInHole", "CubeStack"], "trials_per_condition": 4,
           "participants": [{"id": p, "kind": kinds.get(p, "synthetic")} for p in participants]}  # fmt: skip
    (folder / "protocol.yaml").write_text(yaml.safe_dump(raw))
    (folder / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (folder / "likert.jsonl").write_text("".join(json.dumps(r) + "\n" for r in likert))


def _trials(task, pid, condition, successes, time_s=10.0):
    return [{"participant": pid, "condition": condition, "task": task, "trial": k, "seed": k, "success": bool(s),
             "completion_time_s": time_s + k if s else None, "stacked": 2 if s else 0} for k, s in enumerate(successes)]  # fmt: skip


def test_analysis_matches_scipy_on_known_data_with_ties_and_zero_differences(tmp_path):
    # PegInHole per-participant success, off -> on: A 1/4 -> 3/4, B 2/4 -> 2/4 (zero), C 0 -> 2/4, D 1/4 -> 2/4, E 3/4 -> 4/4
    off = {"A": [1, 0, 0, 0], "B": [1, 1, 0, 0], "C": [0, 0, 0, 0], "D": [1, 0, 0, 0], "E": [1, 1, 1, 0]}
    on = {"A": [1, 1, 1, 0], "B": [1, 1, 0, 0], "C": [1, 1, 0, 0], "D": [1, 1, 0, 0], "E": [1, 1, 1, 1]}
    rows = []
    for pid in off:
        rows += _trials("PegInHole", pid, "haptics_off", off[pid], 12.0)
        rows += _trials("PegInHole", pid, "haptics_on", on[pid], 10.0)
        rows += _trials("CubeStack", pid, "haptics_off", [1, 0, 1, 0])
        rows += _trials("CubeStack", pid, "haptics_on", [1, 0, 1, 0])  # no participant differs
    likert = [{"participant": pid, "condition": c, "ratings": {"ease": e, "contact_clarity": cc, "grasp_confidence": None}}
              for pid, (e, cc) in zip("ABCDE", [(2, 3), (3, 3), (3, 2), (4, 3), (2, 2)]) for c in ("haptics_off",)] + \
             [{"participant": pid, "condition": "haptics_on", "ratings": {"ease": e, "contact_clarity": cc, "grasp_confidence": None}}
              for pid, (e, cc) in zip("ABCDE", [(3, 5), (3, 4), (4, 5), (4, 4), (3, 5)])]  # fmt: skip
    _write_study(tmp_path, rows, likert, kinds={p: "human" for p in "ABCDE"})
    result = analyse(tmp_path)
    peg = result["tasks"]["PegInHole"]
    x = [np.mean(off[p]) for p in "ABCDE"]
    y = [np.mean(on[p]) for p in "ABCDE"]
    assert peg["success"]["haptics_off"] == pytest.approx(np.mean(x)) and peg["success"]["delta"] == pytest.approx(np.mean(y) - np.mean(x))
    assert peg["success"]["p"] == pytest.approx(sps.wilcoxon(x, y, zero_method="wilcox").pvalue)  # B's zero is dropped
    for method in ("pratt", "zsplit"):
        assert analyse(tmp_path, method)["tasks"]["PegInHole"]["success"]["p"] == pytest.approx(sps.wilcoxon(x, y, zero_method=method).pvalue)
    assert result["tasks"]["CubeStack"]["success"]["p"] is None  # nobody differs: the test is undefined
    # completion time: pooled mean over successes; test over per-participant means (participants with successes in both)
    pooled_off = [12.0 + k for p in "ABCDE" for k, s in enumerate(off[p]) if s]
    assert peg["completion_time_s"]["haptics_off"] == pytest.approx(np.mean(pooled_off))
    assert peg["completion_time_s"]["paired_participants"] == 4  # C never succeeded without
    ease = result["likert"]["ease"]
    assert ease["haptics_on"][0] == pytest.approx(3.4) and ease["p"] == pytest.approx(sps.wilcoxon([2, 3, 3, 4, 2], [3, 3, 4, 4, 3]).pvalue)
    assert result["likert"]["grasp_confidence"]["haptics_on"] is None
    table = markdown(result)
    assert "| PegInHole |" in table and "zero_method='wilcox'" in table and "N/A" in table


def test_synthetic_participants_have_no_likert_and_bad_rows_are_named(tmp_path):
    rows = _trials("PegInHole", "A", "haptics_off", [1]) + _trials("PegInHole", "A", "haptics_on", [0])
    likert = [{"participant": "A", "condition": "haptics_on", "ratings": {"ease": 5}}]  # ignored: A is synthetic
    _write_study(tmp_path, rows, likert, participants=("A",))
    result = analyse(tmp_path)
    assert all(r["haptics_on"] is None for r in result["likert"].values())
    with open(tmp_path / "trials.jsonl", "a") as f:
        f.write('{"participant": "A", "condition"\n')
    with pytest.raises(ConfigError, match="trials.jsonl:3: not valid JSON"):
        read_jsonl(tmp_path / "trials.jsonl")
