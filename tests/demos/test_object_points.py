"""scripts/object_points.py on a real CubeStack operator episode, converted to a LeRobot dataset:
every cube is seen, a longer prefix of the farthest-point sample never holds fewer of a cube's
points, and a dataset that does not name its task is refused by name."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from vihateleop_envs.demos.collect import collect
from vihateleop_envs.demos.convert import convert

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "object_points.py"
pytestmark = pytest.mark.slow


def run(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def cube_dataset(tmp_path_factory) -> Path:
    raw = tmp_path_factory.mktemp("cubestack_raw")
    collect("CubeStack", 1, raw, seed=0, source="operator", haptics=True, progress=False)
    out = tmp_path_factory.mktemp("cubestack_lerobot") / "CubeStack_operator"
    convert(raw, out)
    return out


def test_every_cube_is_seen_and_more_points_see_more(cube_dataset, tmp_path):
    out = tmp_path / "points.json"
    done = run(cube_dataset, "--points", 64, 512, "--every", 5, "--json", out)
    assert done.returncode == 0, done.stderr
    report = json.loads(out.read_text())
    assert report["task"] == "CubeStack" and report["frames"] > 10
    few, many = report["points"]["64"], report["points"]["512"]
    assert set(many) == {"red_cube", "blue_cube", "yellow_cube"}
    for cube in many:
        assert many[cube]["median"] >= few[cube]["median"] and many[cube]["median"] >= 5, (cube, few[cube], many[cube])
        assert many[cube]["frames_with_none"] < 0.2
    assert "first 512 points: red_cube" in done.stdout


def test_a_dataset_without_its_task_is_refused(cube_dataset, tmp_path):
    copy = tmp_path / "copy"
    subprocess.run(["cp", "-r", str(cube_dataset), str(copy)], check=True)
    (copy / "meta" / "vihateleop_source.json").unlink()
    done = run(copy)
    assert done.returncode != 0 and "does not say which task" in done.stderr
