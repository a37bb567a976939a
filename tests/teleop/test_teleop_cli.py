"""`vihateleop-teleop` runs headless for a few steps."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from vihateleop_envs.teleop.cli import main
from vihateleop_envs.teleop.frames import Pose
from vihateleop_envs.teleop.inputs import HandInput, OperatorFrame, save_replay


def test_console_script_runs_a_replay_headless(tmp_path, human_mano):
    path = tmp_path / "replay.npz"
    frames = [OperatorFrame(k / 30, {"right": HandInput(Pose([0.0, 0.01 * k, 1.0]), human_mano[k], True)}) for k in range(10)]
    save_replay(path, frames, fps=30.0)
    script = Path(sys.executable).with_name("vihateleop-teleop")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "vihateleop_envs.teleop.cli"]
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run(command + ["--replay", str(path), "--steps", "4", "--haptics", "log"],
                            capture_output=True, text=True, timeout=120, env=env)  # fmt: skip
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["task"] == "PegInHole" and summary["steps"] == 4 and summary["ik_failures"] == 0


def test_bad_arguments_exit_with_an_error(tmp_path, capsys):
    assert main(["--replay", str(tmp_path / "missing.npz"), "--steps", "2"]) == 2
    assert "does not exist" in capsys.readouterr().err
    np.save(tmp_path / "kp.npy", np.zeros((3, 21, 3)))
    assert main(["--replay", str(tmp_path / "kp.npy"), "--steps", "1", "--haptics", "usb"]) == 2
    capsys.readouterr()
    assert main(["--replay", str(tmp_path / "kp.npy"), "--steps", "1", "--haptic-events", "1.5"]) == 2
    assert "transient_share must be in [0, 1)" in capsys.readouterr().err
