"""Pooling one run's reports over seed blocks, and the comparison made again on the pooled episodes."""

import json

import pytest

from vihateleop_envs.stats import mcnemar_exact
from vihateleop_policy import pooling


def report(run: str, first_seed: int, successes: list[bool], **settings) -> dict:
    """A report in evaluate.py's layout on seeds first_seed.. (PegInHole, one milestone term)."""
    episodes = [{"index": i, "seed": first_seed + i, "success": ok, "failure": None if ok else "time_limit",
                 "n_steps": 100 if ok else 600, "completion_time_s": 5.0 if ok else None, "progress": {"insert": float(ok)}}
                for i, ok in enumerate(successes)]  # fmt: skip
    return {"run": run, "checkpoint": f"{run}/final", "checkpoint_sha1": settings.pop("sha1", run), "task": "PegInHole",
            "modality": "vision" if "vision" in run else "visual_tactile", "inference_steps": 2, "action_steps": 8,
            "blend_steps": 0, "touch_off": False, "episode_noise": False, "command": f"evaluate {first_seed}",
            "seeds": [first_seed, first_seed + len(successes) - 1], "episodes_detail": episodes, **settings}  # fmt: skip


def comparison_folder(folder, first_seed: int, outcomes: dict[str, list[bool]], **settings):
    runs = [[f"p/{name}" for name in outcomes if name.startswith("vision_")],
            [f"p/{name}" for name in outcomes if name.startswith("visual_tactile_")]]
    folder.mkdir()
    (folder / "comparison.json").write_text(json.dumps({"labels": ["Vision", "Visual-Tactile"], "runs": runs}))
    for name, successes in outcomes.items():
        (folder / f"{name}.json").write_text(json.dumps(report(f"p/{name}", first_seed, successes, **settings)))
    return folder


T, F = True, False
BLOCK_A = {"vision_s0": [T, F, F, T], "vision_s1": [F, F, T, T], "visual_tactile_s0": [T, T, F, T], "visual_tactile_s1": [T, T, T, F]}
BLOCK_B = {"vision_s0": [F, F, T], "vision_s1": [T, T, F], "visual_tactile_s0": [T, T, T], "visual_tactile_s1": [F, T, T]}


def test_pooled_reports_join_the_blocks_and_the_comparison_counts_every_pair(tmp_path):
    a = comparison_folder(tmp_path / "a", 1000, BLOCK_A)
    b = comparison_folder(tmp_path / "b", 2000, BLOCK_B)
    assert pooling.main([str(a), str(b), "--out", str(tmp_path / "pooled")]) == 0
    pooled = json.loads((tmp_path / "pooled" / "vision_s1.json").read_text())
    assert [e["seed"] for e in pooled["episodes_detail"]] == [1000, 1001, 1002, 1003, 2000, 2001, 2002]
    assert [e["index"] for e in pooled["episodes_detail"]] == list(range(7))
    assert pooled["summary"]["successes"] == 4 and pooled["summary"]["episodes"] == 7
    assert pooled["summary"]["mean_progress"] == {"insert": pytest.approx(4 / 7)}
    assert pooled["seed_blocks"] == [[1000, 1003], [2000, 2002]] and pooled["pooled_from"] == ["evaluate 1000", "evaluate 2000"]
    result = json.loads((tmp_path / "pooled" / "comparison.json").read_text())
    assert result["rates"] == [[3 / 7, 4 / 7], [6 / 7, 5 / 7]]
    assert result["pooled"][0]["successes"] == 7 and result["pooled"][1]["episodes"] == 14
    for run, (vision, tactile) in enumerate((("vision_s0", "visual_tactile_s0"), ("vision_s1", "visual_tactile_s1"))):
        expected = mcnemar_exact(BLOCK_A[vision] + BLOCK_B[vision], BLOCK_A[tactile] + BLOCK_B[tactile])
        assert result["paired_single_runs"][run]["mcnemar_exact_p"] == pytest.approx(expected.p_value)
    assert "every run on the same 7 episode seeds" in (tmp_path / "pooled" / "table.md").read_text()


def test_reports_that_cannot_pool_are_refused_by_name(tmp_path, capsys):
    a = comparison_folder(tmp_path / "a", 1000, BLOCK_A)
    with pytest.raises(ValueError, match="disjoint"):
        pooling.pool_reports([report("p/vision_s0", 1000, [T, F]), report("p/vision_s0", 1001, [T])])
    with pytest.raises(ValueError, match="checkpoint_sha1"):
        pooling.pool_reports([report("p/vision_s0", 1000, [T]), report("p/vision_s0", 2000, [T], sha1="retrained")])
    with pytest.raises(ValueError, match="touch_off"):
        pooling.pool_reports([report("p/vision_s0", 1000, [T]), report("p/vision_s0", 2000, [T], touch_off=True)])
    fewer = comparison_folder(tmp_path / "fewer", 2000, {k: v for k, v in BLOCK_B.items() if k.endswith("s0")})
    assert pooling.main([str(a), str(fewer), "--out", str(tmp_path / "out")]) == 2
    assert "the same runs on each side" in capsys.readouterr().err
    assert pooling.main([str(a), str(a / "missing"), "--out", str(tmp_path / "out")]) == 2
    assert "no comparison.json" in capsys.readouterr().err
    assert pooling.main([str(a), str(fewer), "--out", str(a)]) == 2  # would overwrite a's own reports
    (a / "vision_s1.json").write_text('{"run": ')
    b = comparison_folder(tmp_path / "b", 2000, BLOCK_B)
    assert pooling.main([str(a), str(b), "--out", str(tmp_path / "out")]) == 2
    assert "vision_s1.json is not valid JSON" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
