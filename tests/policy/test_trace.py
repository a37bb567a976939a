"""The episode trace of a committed policy: its arrays agree with the env and the chunking, its CLI writes them."""

from __future__ import annotations

import json

from pathlib import Path

import numpy as np
import pytest

from vihateleop_policy import trace

REPO = Path(__file__).resolve().parents[2]
CHIP_VT = REPO / "results" / "benchmark" / "ChipGrasp_operator" / "policies" / "visual_tactile_s0"
CHIP_VISION = CHIP_VT.parent / "vision_s0"


@pytest.mark.skipif(not (CHIP_VT / "model.safetensors").is_file(), reason="the ChipGrasp policies are not committed")
def test_a_trace_follows_the_chunks_and_the_physics(tmp_path):
    assert trace.main(["--policy", str(CHIP_VT), "--seed", "1001", "--max-steps", "20", "--out", str(tmp_path)]) == 0
    arrays = dict(np.load(tmp_path / "visual_tactile_s0_1001.npz"))
    assert (tmp_path / "visual_tactile_s0_1001.png").stat().st_size > 10_000
    T = 20
    assert arrays["step"].tolist() == list(range(T)) and arrays["action"].shape == arrays["qpos"].shape == (T, 23)
    assert np.flatnonzero(arrays["chunk_start"]).tolist() == [0, 8, 16], "cpu-small executes 8 actions per chunk"
    assert arrays["finger_force_n"].shape == (T, 4) and arrays["tactile_mm"].shape == arrays["pad_force_n"].shape == (T, 3)
    peak = arrays["peak_finger_force_n"]
    assert np.all(np.diff(peak) >= 0) and np.all(peak >= arrays["finger_force_n"].max(1) - 1e-12)
    # the arm follows its targets: after a second of motion the joints are within a few degrees of them
    assert np.abs(arrays["qpos"][-1, :7] - arrays["action"][-1, :7]).max() < 0.1
    # the first privileged body is the chip, standing in its stand at 31 mm
    assert arrays["object_m"][0, 2] == pytest.approx(0.031, abs=0.002)
    assert arrays["object_tilt_deg"].shape == (T,) and arrays["object_tilt_deg"][0] < 5, "the chip starts upright in its stand"


def test_a_trace_refuses_touch_off_for_a_vision_policy(tmp_path, capsys):
    if not (CHIP_VISION / "model.safetensors").is_file():
        pytest.skip("the ChipGrasp policies are not committed")
    assert trace.main(["--policy", str(CHIP_VISION), "--seed", "1001", "--touch-off", "--out", str(tmp_path)]) == 2
    assert "touch" in capsys.readouterr().err and not list(tmp_path.iterdir())


@pytest.mark.skipif(not (CHIP_VT / "model.safetensors").is_file(), reason="the ChipGrasp policies are not committed")
def test_tracing_a_reports_broken_episodes_finds_the_step_that_broke_each(tmp_path):
    reported = json.loads((CHIP_VT.parents[1] / "no_blend" / "visual_tactile_s0.json").read_text())  # rolled out without blending
    detail = {e["seed"]: e for e in reported["episodes_detail"]}
    report = tmp_path / "report.json"  # the committed report cut to three of its episodes, two of them broken
    report.write_text(json.dumps(reported | {"episodes_detail": [detail[1001], detail[1002], detail[1006]]}))
    assert [detail[s]["failure"] for s in (1001, 1002, 1006)] == ["broken", None, "broken"]
    assert trace.main(["--from-report", str(report), "--outcome", "broken", "--out", str(tmp_path / "traces")]) == 0
    summary = json.loads((tmp_path / "traces" / "summary.json").read_text())
    assert [e["seed"] for e in summary["episodes"]] == [1001, 1006]
    for episode in summary["episodes"]:
        assert episode["outcome"] == "broken" and episode["n_steps"] == detail[episode["seed"]]["n_steps"]
        event = episode["event"]
        assert event["step"] == episode["n_steps"] - 1, "a broken chip ends the episode on the step that broke it"
        assert event["peak_n"] > 1.2 and 0 <= event["step_in_chunk"] < 8
    assert "| episodes |" in (tmp_path / "traces" / "summary.md").read_text()
