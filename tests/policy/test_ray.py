"""The Ray backend on a real local Ray instance: the same episodes as the local backend, and a
worker killed mid-run loses nothing; a private instance's workers run at the driver's priority."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from vihateleop_envs.demos.collect import collect  # noqa: E402
from vihateleop_envs.demos.format import episode_path, read_episode  # noqa: E402
from vihateleop_envs.distributed import WORKER_NICENESS, run_tasks  # noqa: E402
from vihateleop_policy.rollout import run_episodes  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
POLICY = REPO / "results" / "benchmark" / "PegInHole_operator" / "policies" / "vision_s0"
pytestmark = [pytest.mark.slow, pytest.mark.skipif(not POLICY.is_dir(), reason="needs the committed PegInHole policy")]


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, _system_config={"worker_niceness": WORKER_NICENESS})
    yield
    ray.shutdown()


def test_a_private_instance_runs_its_tasks_at_the_drivers_niceness():
    """Ray's default niceness for workers, 15, starves them beside any other busy process (a
    training, a test); the instance `run_tasks` starts (and stops) runs them at the driver's own."""
    assert not ray.is_initialized()
    driver = os.nice(0)
    niceness = [result for _, result in run_tasks(lambda increment: os.nice(increment), [(0,), (0,)], num_cpus=2)]
    assert niceness == [driver + WORKER_NICENESS] * 2
    assert not ray.is_initialized()


def _outcomes(results):
    return [r.to_dict() for r in results]


def test_ray_evaluation_gives_the_local_backends_episodes(local_ray):
    local = run_episodes(POLICY, "PegInHole", 4, seed=1000, workers=1, progress=False, max_steps=30)
    remote = run_episodes(POLICY, "PegInHole", 4, seed=1000, workers=2, progress=False, max_steps=30, backend="ray")
    assert [r.index for r in remote] == [0, 1, 2, 3] and [r.seed for r in remote] == [1000, 1001, 1002, 1003]
    assert _outcomes(remote) == _outcomes(local)


def _worker_pids(name: str) -> list[int]:
    found = subprocess.run(["pgrep", "-f", f"ray::{name}"], capture_output=True, text=True).stdout.split()
    return [int(pid) for pid in found]


def test_a_worker_killed_mid_run_has_its_episode_rerun_once(local_ray):
    local = run_episodes(POLICY, "PegInHole", 4, seed=2000, workers=1, progress=False, max_steps=60)
    killed: list[int] = []

    def kill_one() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not killed:
            pids = _worker_pids("evaluate_episode")
            if pids:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
            time.sleep(0.2)

    killer = threading.Thread(target=kill_one)
    killer.start()
    remote = run_episodes(POLICY, "PegInHole", 4, seed=2000, workers=2, progress=False, max_steps=60, backend="ray")
    killer.join()
    assert killed, "no Ray worker was seen running an episode"
    assert [r.index for r in remote] == [0, 1, 2, 3]  # every episode once: none lost, none twice
    assert _outcomes(remote) == _outcomes(local)


def test_ray_collection_writes_the_local_backends_episodes(local_ray, tmp_path):
    collect("ChipGrasp", 2, tmp_path / "local", seed=4, progress=False)
    summary = collect("ChipGrasp", 2, tmp_path / "ray", seed=4, progress=False, backend="ray")
    assert summary["backend"] == "ray" and summary["episodes"] == 2
    for index in range(2):
        here, there = read_episode(episode_path(tmp_path / "local", index)), read_episode(episode_path(tmp_path / "ray", index))
        assert here.meta["seed"] == there.meta["seed"] == 4 + index and here.meta["success"] == there.meta["success"]
        assert here.arrays.keys() == there.arrays.keys()
        for key in here.arrays:
            np.testing.assert_array_equal(here.arrays[key], there.arrays[key], err_msg=key)
    assert not list((tmp_path / "ray").glob(".*"))
