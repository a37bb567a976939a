"""The episode trace of a committed policy: its arrays agree with the env and the chunking, its CLI writes them."""

from __future__ import annotations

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


def test_a_trace_refuses_touch_off_for_a_vision_policy(tmp_path, capsys):
    if not (CHIP_VISION / "model.safetensors").is_file():
        pytest.skip("the ChipGrasp policies are not committed")
    assert trace.main(["--policy", str(CHIP_VISION), "--seed", "1001", "--touch-off", "--out", str(tmp_path)]) == 2
    assert "touch" in capsys.readouterr().err and not list(tmp_path.iterdir())
