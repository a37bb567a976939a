"""scripts/touchdown_cues.py on a real CubeStack operator episode (full teleop stack, haptics on):
both touchdowns found, the pad map changes at them far more than while the cube is lowered, and
bad input is refused by name."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from vihateleop_envs.demos.collect import collect
from vihateleop_envs.demos.format import episode_path, read_episode, write_episode

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "touchdown_cues.py"
pytestmark = pytest.mark.slow


def run(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def stacked(tmp_path_factory) -> Path:
    raw = tmp_path_factory.mktemp("cubestack")
    summary = collect("CubeStack", 1, raw, seed=0, source="operator", haptics=True, progress=False)
    assert summary["successes"] == 1
    return raw


def test_touchdowns_show_in_the_pad_map_not_in_the_vibration(stacked, tmp_path):
    out = tmp_path / "cues.json"
    done = run(stacked, "--json", out)
    assert done.returncode == 0, done.stderr
    report = json.loads(out.read_text())
    assert report["summary"]["touchdowns"] == 2 and [e["cube"] for e in report["events"]] == ["blue", "yellow"]
    for event in report["events"]:
        assert event["deformation"] > 2 * event["control"]["deformation"]
        assert event["centroid_mm"] > 2.0 > event["control"]["centroid_mm"]
        assert event["duty"] < event["deformation"]
    assert "touchdown" in done.stdout and "control" in done.stdout


def test_replayed_with_contact_events_the_touchdowns_can_be_felt(stacked, tmp_path):
    reports = {}
    for share in (None, "0", "0.3"):
        out = tmp_path / f"{share}.json"
        done = run(stacked, "--json", out, *(() if share is None else ("--transient-share", share)))
        assert done.returncode == 0, done.stderr
        reports[share] = json.loads(out.read_text())
    recorded, replayed, events = (reports[k]["events"] for k in (None, "0", "0.3"))
    assert reports["0.3"]["summary"]["duties"]["transient_share"] == 0.3 and reports[None]["summary"]["duties"] == "recorded"
    # the paper's mapping replayed from the recorded pad maps is the recorded vibration
    for a, b in zip(recorded, replayed):
        assert b["duty"] == pytest.approx(a["duty"], abs=1e-6) and b["control"]["duty"] == pytest.approx(a["control"]["duty"], abs=1e-6)
    # with events rendered, each landing changes some finger's duty beyond the 20% the operator can tell apart
    for event in events:
        assert event["duty"] > 0.2 and event["duty"] > 2 * event["control"]["duty"]
    assert reports["0.3"]["summary"]["felt_fraction"] == 1.0
    # this operator went down by sight: no landing felt, whatever the replay
    assert all(e["felt_after_s"] is None for e in events) and "felt_after_s" not in reports["0.3"]["summary"]


def test_felt_landings_are_matched_to_the_cube_being_placed():
    sys.path.insert(0, str(SCRIPT.parent))
    from touchdown_cues import landings_felt_s

    events = [{"t_s": 7.3, "event": "place", "obj": "blue_cube"}, {"t_s": 11.5, "event": "landing_felt"},
              {"t_s": 19.2, "event": "place", "obj": "yellow_cube"}, {"t_s": 23.0, "event": "no_landing_felt"}]  # fmt: skip
    assert landings_felt_s(events) == {"blue": 11.5}
    assert landings_felt_s([{"t_s": 1.0, "event": "landing_felt"}]) == {}


def test_bad_input_is_named(stacked, tmp_path):
    done = run(tmp_path)
    assert done.returncode == 2 and "no episode_*.npz" in done.stderr
    episode = read_episode(episode_path(stacked, 0))
    other = tmp_path / "other"
    episode.meta["task"] = "FruitPlace"
    write_episode(episode_path(other, 0), episode)
    done = run(other)
    assert done.returncode == 2 and "a FruitPlace episode, not CubeStack" in done.stderr
    episode.meta["task"] = "CubeStack"
    del episode.arrays["haptics.duty"]
    write_episode(episode_path(other, 0), episode)
    done = run(other)
    assert done.returncode == 2 and "without ['haptics.duty']" in done.stderr
    shutil.copy(episode_path(stacked, 0), episode_path(other, 0))
    shutil.copy(episode_path(stacked, 0), episode_path(other, 1))
    episode_path(other, 1).write_bytes(episode_path(other, 1).read_bytes()[:1000])
    done = run(other)
    assert done.returncode == 2 and "episode_000001.npz" in done.stderr
