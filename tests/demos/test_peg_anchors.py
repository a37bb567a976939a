"""scripts/peg_anchors.py on a real PegInHole operator demonstration (full teleop stack, converted):
under CubeStack's anchor rule the carried tube's visible centroid sits farther from the pinch
point than the rule's 4 cm, and the insertion is anchored on the tube itself."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from vihateleop_envs.demos.collect import collect
from vihateleop_envs.demos.convert import convert

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def test_the_cube_rule_anchors_the_tubes_insertion_on_the_tube(tmp_path):
    spec = importlib.util.spec_from_file_location("peg_anchors", ROOT / "scripts" / "peg_anchors.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert collect("PegInHole", 1, tmp_path / "raw", seed=0, source="operator", progress=False)["successes"] == 1
    convert(tmp_path / "raw", tmp_path / "data", progress=False)
    summary = script.analyse(tmp_path / "data", ROOT / "configs/policy/experiments/peg-flange-anchored-held-3d-moments.yaml", 1)
    assert summary["episodes"] == 1 and summary["held_m"] == 0.04
    assert summary["tube_to_pinch_mm"]["p10"] > 1000 * summary["held_m"]  # never "held" while carried
    insertion = summary["insertion"]
    assert sum(insertion.values()) > 10 and insertion.get("tube", 0) > 0.8 * sum(insertion.values())
    assert sum(summary["hover"].values()) > 10
    assert np.all(np.isfinite(summary["block_error_mm"]["bias"]))
