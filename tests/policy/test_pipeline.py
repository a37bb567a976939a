"""The main job end to end at the smallest scale, and what a second run with other settings keeps."""

from __future__ import annotations

import json

import pytest

from vihateleop_policy import pipeline


def _files(root):
    return {str(p.relative_to(root)): p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file()}


@pytest.mark.slow
def test_pipeline_runs_end_to_end_and_another_modality_keeps_the_first_run(tmp_path, capsys):
    out = tmp_path / "job"
    common = ["--task", "ChipGrasp", "--source", "expert", "--demos", "1", "--steps", "2", "--eval-episodes", "1", "--out", str(out)]
    assert pipeline.main(common) == 0
    printed = capsys.readouterr().out
    summary = json.loads(printed[printed.rindex('{\n  "dataset"') :])
    run = out / "run_visual_tactile_ChipGrasp_expert_1demos_2steps_cpu-small"
    assert summary["checkpoint"] == str(run / "final") and (run / "eval.json").is_file()
    first = _files(run)
    assert pipeline.main(common + ["--modality", "vision"]) == 0
    assert _files(run) == first  # the visual-tactile run is untouched
    assert json.loads((out / "run_vision_ChipGrasp_expert_1demos_2steps_cpu-small" / "eval.json").read_text())["modality"] == "vision"
    with pytest.raises(SystemExit):
        pipeline.main(common[:-2] + ["--demos", "0", "--out", str(out)])
    assert "--demos must be >= 1" in capsys.readouterr().err
