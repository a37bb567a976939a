"""Collection through the scripted experts: valid files, resume, corrupt files, determinism."""

import json
import logging
import os

import numpy as np
import pytest

import vihateleop_envs
from vihateleop_envs.demos import collect as collect_mod
from vihateleop_envs.demos import recording
from vihateleop_envs.demos.collect import collect
from vihateleop_envs.demos.format import episode_path, list_episodes, read_episode
from vihateleop_envs.errors import ConfigError


@pytest.mark.slow
@pytest.mark.parametrize("task", sorted(vihateleop_envs.TASKS))
def test_a_short_expert_collection_gives_valid_successful_episodes(tmp_path, task):
    summary = collect(task, 1, tmp_path, seed=0, progress=False)
    [path] = list_episodes(tmp_path)
    episode = read_episode(path)
    assert episode.meta["task"] == task and episode.meta["source"] == "expert" and episode.meta["seed"] == 0
    assert episode.success and summary["success_rate"] == 1.0
    T = episode.n_steps
    A = 46 if task == "BimanualHandover" else 23
    assert episode.arrays["action"].shape == (T, A) and episode.arrays["observation.point_cloud"].shape == (T, 512, 3)
    assert episode.arrays["is_success"][-1] and not episode.arrays["is_success"][0]
    assert episode.meta["completion_time_s"] == pytest.approx(T * 0.05)
    assert json.loads((tmp_path / "summary.json").read_text())["successes"] == 1


def _short_episodes(monkeypatch):
    """Cap episodes at 1 s (20 steps) so that these tests stay quick; the expert does not finish."""
    monkeypatch.setattr(recording, "_worker_envs", {})  # a private env cache, dropped afterwards
    original = recording.worker_env

    def short_env(task, render):
        env = original(task, render)
        env.max_episode_steps = 20
        return env

    monkeypatch.setattr(recording, "worker_env", short_env)


def test_resume_and_corrupt_episode_recovery(tmp_path, monkeypatch, caplog):
    _short_episodes(monkeypatch)
    first = collect("PegInHole", 2, tmp_path, seed=5, progress=False)
    assert first["episodes"] == 2 and first["recorded"] == 2 and first["failure_reasons"] == {"time_limit": 2}
    mtime0 = episode_path(tmp_path, 0).stat().st_mtime_ns
    damaged = episode_path(tmp_path, 1)
    damaged.write_bytes(damaged.read_bytes()[:1000])
    with caplog.at_level(logging.WARNING, logger="vihateleop.collect"):
        again = collect("PegInHole", 3, tmp_path, seed=5, progress=False)
    assert "episode_000001.npz" in caplog.text and "corrupt" in caplog.text
    assert episode_path(tmp_path, 0).stat().st_mtime_ns == mtime0  # skipped, not re-recorded
    assert (tmp_path / "episode_000001.npz.corrupt").exists()  # set aside, nothing lost
    assert [read_episode(p).meta["seed"] for p in list_episodes(tmp_path)] == [5, 6, 7]
    assert again["episodes"] == 3 and again["recorded"] == 2  # the corrupt one and the new one


def test_resuming_with_other_settings_is_refused(tmp_path, monkeypatch):
    _short_episodes(monkeypatch)
    collect("PegInHole", 1, tmp_path, seed=0, progress=False)
    with pytest.raises(ConfigError, match="seed: 0 -> 1"):
        collect("PegInHole", 1, tmp_path, seed=1, progress=False)
    with pytest.raises(ConfigError, match="unknown task"):
        collect("Juggling", 1, tmp_path / "x", progress=False)


def test_resume_checks_each_episode_s_task_seed_and_whole_content(tmp_path, monkeypatch, caplog):
    _short_episodes(monkeypatch)
    collect("PegInHole", 2, tmp_path / "peg", seed=0, progress=False)
    (tmp_path / "peg" / "collection.json").unlink()  # a folder that lost its collection record
    with pytest.raises(ConfigError, match="task 'PegInHole' \\(this collection: 'CubeStack'\\)"):
        collect("CubeStack", 2, tmp_path / "peg", seed=7, progress=False)
    with pytest.raises(ConfigError, match="seed 0 \\(this collection: 7\\)"):
        collect("PegInHole", 2, tmp_path / "peg", seed=7, progress=False)
    # a zeroed block inside the archive: the metadata still reads, the arrays do not
    path = episode_path(tmp_path / "peg", 1)
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 4096] = bytes(4096)
    path.write_bytes(bytes(data))
    with caplog.at_level(logging.WARNING, logger="vihateleop.collect"):
        summary = collect("PegInHole", 2, tmp_path / "peg", seed=0, progress=False)
    assert "episode_000001.npz" in caplog.text and path.with_suffix(".npz.corrupt").exists()
    assert summary["episodes"] == 2 and read_episode(path).meta["seed"] == 1  # recorded again
    (tmp_path / "peg" / ".episode_000001.abcd.tmp").write_bytes(b"half")  # what a SIGKILL mid-write leaves
    collect("PegInHole", 2, tmp_path / "peg", seed=0, progress=False)
    assert not list((tmp_path / "peg").glob(".*.tmp"))


def test_same_seed_records_the_same_episode(tmp_path, monkeypatch):
    _short_episodes(monkeypatch)
    collect("CubeStack", 1, tmp_path / "a", seed=11, progress=False)
    collect("CubeStack", 1, tmp_path / "b", seed=11, progress=False)
    a, b = read_episode(episode_path(tmp_path / "a", 0)), read_episode(episode_path(tmp_path / "b", 0))
    for key in a.arrays:
        np.testing.assert_array_equal(a.arrays[key], b.arrays[key])


@pytest.mark.slow
def test_cli_with_two_workers_and_a_video(tmp_path, capsys):
    code = collect_mod.main(["--task", "ChipGrasp", "--episodes", "2", "--out", str(tmp_path), "--workers", "2", "--videos", "1"])
    assert code == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["episodes"] == 2 and printed["success_rate"] == 1.0
    assert (tmp_path / "videos" / "episode_000000.mp4").stat().st_size > 1000
    assert not (tmp_path / "videos" / "episode_000001.mp4").exists()
    assert all(os.access(p, os.R_OK) for p in list_episodes(tmp_path))


@pytest.mark.slow
def test_killing_the_collector_ends_its_workers(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    command = [sys.executable, "-m", "vihateleop_envs.demos.collect", "--task", "ChipGrasp", "--episodes", "4",
               "--workers", "2", "--out", str(tmp_path / "raw")]  # fmt: skip
    parent = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    children = []
    deadline = time.time() + 120
    while time.time() < deadline and len(children) < 2:
        time.sleep(0.5)
        listing = subprocess.run(["ps", "-o", "pid=", "--ppid", str(parent.pid)], capture_output=True, text=True).stdout
        children = [int(p) for p in listing.split()]
    assert len(children) >= 2, "the pool did not start"
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.time() + 30
    while time.time() < deadline and any(os.path.exists(f"/proc/{pid}") and "Z" not in open(f"/proc/{pid}/stat").read().split()[2]
                                         for pid in children):  # fmt: skip
        time.sleep(0.5)
    alive = [pid for pid in children if os.path.exists(f"/proc/{pid}") and open(f"/proc/{pid}/stat").read().split()[2] != "Z"]
    assert not alive, f"workers {alive} outlived the collector"


def test_an_out_that_is_a_file_or_cannot_be_made_is_a_clear_error(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert collect_mod.main(["--task", "ChipGrasp", "--episodes", "1", "--out", str(tmp_path / "file")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    assert collect_mod.main(["--task", "ChipGrasp", "--episodes", "1", "--out", str(tmp_path / "file" / "sub")]) == 2
    assert "cannot write to" in capsys.readouterr().err
