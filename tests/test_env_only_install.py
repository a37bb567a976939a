"""The plain install: the simulation and teleop stack runs without the learning side's packages.

A subprocess makes torch, LeRobot, diffusers and rerun unimportable (a meta-path finder that
raises ImportError for them, as a missing package does), then builds a task, records an expert
and an operator episode through the teleop stack, and asks for a conversion, which must name the
extra to install instead of failing with an import traceback.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

BLOCKED = ("torch", "lerobot", "diffusers", "rerun")

SCRIPT = textwrap.dedent(
    f"""
    import importlib.abc, json, sys

    class Uninstalled(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in {BLOCKED!r}:
                raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
            return None

    sys.meta_path.insert(0, Uninstalled())
    import gymnasium as gym
    import vihateleop_envs
    from vihateleop_envs.demos import collect, recording
    from vihateleop_envs.demos.convert import main as convert_main
    from vihateleop_envs.demos.format import read_episode

    env = gym.make(vihateleop_envs.env_id("PegInHole"))
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(env.unwrapped.home_targets())
    out = sys.argv[1]
    recording.worker_env("ChipGrasp", False).max_episode_steps = 15
    rows = {{}}
    for source in ("expert", "operator"):
        summary = collect.collect("ChipGrasp", 1, f"{{out}}/{{source}}", source=source, progress=False)
        rows[source] = read_episode(f"{{out}}/{{source}}/episode_000000.npz").meta["n_steps"]
    code = convert_main([f"{{out}}/expert", f"{{out}}/data"])
    loaded = sorted(m for m in {BLOCKED!r} if m in sys.modules)
    print(json.dumps({{"cloud": list(obs["point_cloud"].shape), "steps": rows, "convert_exit": code, "loaded": loaded}}))
    """
)


def test_the_env_stack_runs_without_torch_lerobot_diffusers_or_rerun(tmp_path):
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], capture_output=True, text=True, timeout=600,
                          env=os.environ | {"OMP_NUM_THREADS": "1"})  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["cloud"] == [512, 3] and result["steps"] == {"expert": 15, "operator": 15}
    assert result["convert_exit"] == 2 and result["loaded"] == []
    assert 'pip install "vihateleop-sim[dataset]"' in done.stderr and "lerobot" in done.stderr
    assert not (tmp_path / "data").exists()
