"""Paired outcome tables and force distributions over a comparison folder's reports."""

import json

import pytest

from vihateleop_policy import outcomes


def report(run: str, rows: list[tuple[bool, str | None, float]], touch_off: bool = False) -> dict:
    """A report in evaluate.py's layout: one (success, failure, peak finger force) per episode seed 1000..;
    the chip was lifted in every episode but those that timed out."""
    episodes = [{"index": i, "seed": 1000 + i, "success": ok, "failure": failure, "peak_finger_force_n": force,
                 "peak_contact_force_n": 2 * force, "progress": {"reach": 0.9, "lift": float(failure != "time_limit")}}
                for i, (ok, failure, force) in enumerate(rows)]  # fmt: skip
    return {"run": run, "task": "ChipGrasp", "seeds": [1000, 1000 + len(rows) - 1], "touch_off": touch_off,
            "episodes_detail": episodes}  # fmt: skip


@pytest.fixture
def folder(tmp_path):
    ok, broken, dropped, late = (True, None, 0.8), (False, "broken", 1.5), (False, "dropped", 0.4), (False, "time_limit", 0.2)
    reports = {
        "vision_s0": report("p/vision_s0", [broken, broken, ok, late]),
        "visual_tactile_s0": report("p/visual_tactile_s0", [ok, ok, ok, dropped]),
        "vision_s1": report("p/vision_s1", [ok, broken, dropped, ok]),
        "visual_tactile_s1": report("p/visual_tactile_s1", [ok, ok, ok, broken]),
    }
    for name, payload in reports.items():
        (tmp_path / f"{name}.json").write_text(json.dumps(payload))
    (tmp_path / "comparison.json").write_text(json.dumps({
        "labels": ["Vision", "Visual-Tactile"],
        "runs": [["p/vision_s0", "p/vision_s1"], ["p/visual_tactile_s0", "p/visual_tactile_s1"]],
    }))  # fmt: skip
    (tmp_path / "ablation.json").write_text(json.dumps(report("p/visual_tactile_s0", [broken, ok, late, late], touch_off=True)))
    return tmp_path


def test_crosstab_pairs_episodes_by_seed_and_pools_over_training_seeds(folder):
    result = outcomes.analyse(folder, [folder / "ablation.json"])
    pooled = outcomes._table(result["pooled"])
    assert pooled[("broken", "success")] == 3 and pooled[("success", "success")] == 2
    assert pooled[("time_limit", "dropped")] == 1 and pooled[("dropped", "success")] == 1 and pooled[("success", "broken")] == 1
    assert sum(pooled.values()) == 8
    assert result["counts"]["vision_s0"] == {"broken": 2, "success": 1, "time_limit": 1}
    assert result["counts"]["visual_tactile_s0 (touch off)"] == {"broken": 1, "success": 1, "time_limit": 2}
    assert result["peak_force_n"]["vision_s1"] == [0.8, 1.5, 0.4, 0.8]
    assert result["milestones"]["vision_s0"] == {"chip lifted": 3, "success": 1}
    assert result["milestones"]["visual_tactile_s0 (touch off)"] == {"chip lifted": 2, "success": 1}


def test_a_single_pair_comparison_is_read_with_one_run_per_side(folder):
    """evaluate.py --compare with one run per side lists the two runs flat."""
    comparison = json.loads((folder / "comparison.json").read_text())
    comparison["runs"] = ["p/vision_s0", "p/visual_tactile_s0"]
    (folder / "comparison.json").write_text(json.dumps(comparison))
    result = outcomes.analyse(folder)
    assert [entry["runs"] for entry in result["per_seed"]] == [["p/vision_s0", "p/visual_tactile_s0"]]
    assert outcomes._table(result["pooled"])[("broken", "success")] == 2


def test_a_report_on_other_seeds_cannot_be_paired(folder):
    shifted = report("p/visual_tactile_s0", [(True, None, 0.5)] * 4)
    for e in shifted["episodes_detail"]:
        e["seed"] += 100
    with pytest.raises(ValueError, match="different episode seeds"):
        outcomes.crosstab(json.loads((folder / "vision_s0.json").read_text()), shifted)


def test_cli_writes_the_tables_and_the_force_plot(folder, capsys):
    assert outcomes.main([str(folder), "--extra", str(folder / "ablation.json")]) == 0
    table = (folder / "outcomes.md").read_text()
    assert "| broken | 3 | 0 | 0 | 3 |" in table  # pooled: three episodes vision breaks, visual-tactile completes
    assert "| run | chip lifted | success |" in table and "| vision_s0 | 3 | 1 |" in table
    assert (folder / "forces.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((folder / "outcomes.json").read_text())["task"] == "ChipGrasp"
    assert outcomes.main([str(folder / "nothing")]) == 2 and "holds no comparison.json" in capsys.readouterr().err


def test_runs_with_the_same_folder_name_keep_their_own_rows(folder):
    """An experiment's visual_tactile_s0 beside the benchmark's: both counted, named by path."""
    ok, late = (True, None, 0.8), (False, "time_limit", 0.2)
    (folder / "other.json").write_text(json.dumps(report("q/experiment/visual_tactile_s0", [late, late, late, ok])))
    result = outcomes.analyse(folder, [folder / "other.json"])
    assert result["counts"]["p/visual_tactile_s0"] == {"success": 3, "dropped": 1}
    assert result["counts"]["q/experiment/visual_tactile_s0"] == {"success": 1, "time_limit": 3}
    assert result["counts"]["vision_s0"] == {"broken": 2, "success": 1, "time_limit": 1}
    with pytest.raises(ValueError, match="the same run is given twice: vision_s0"):
        outcomes.run_names([report("p/vision_s0", [ok]), report("p/vision_s0", [late])])
