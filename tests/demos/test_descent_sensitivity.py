"""scripts/descent_sensitivity.py's two readings of a real CubeStack operator episode (full teleop
stack): the descent frames it picks, and blue's points found by their colour in the recorded cloud."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from vihateleop_envs.demos.collect import collect
from vihateleop_envs.demos.format import episode_path, read_episode
from vihateleop_envs.tasks import privileged_layout

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "descent_sensitivity.py"
pytestmark = pytest.mark.slow


def test_the_descent_frames_lie_above_blue_and_blue_is_found_by_its_colour(tmp_path):
    spec = importlib.util.spec_from_file_location("descent_sensitivity", SCRIPT)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    collect("CubeStack", 1, tmp_path / "raw", seed=0, source="operator", progress=False)
    arrays = read_episode(episode_path(tmp_path / "raw", 0)).arrays
    state = arrays["observation.privileged_state"]
    frames = script.descent_frames(state)
    assert 5 <= len(frames) < len(state) // 4  # a second or so of a 26 s episode
    pinch, blue = state[:, 0:3], state[:, privileged_layout("CubeStack", "blue_cube")[0]]
    above = (pinch - blue)[frames, 2]
    assert above.min() > 0.025 and above.max() < 0.08 and np.all(blue[frames, 2] < 0.03)
    assert np.all(np.diff(frames) >= 1) and frames[-1] < np.flatnonzero(blue[:, 2] > 0.045)[0]  # before the lift
    rgb, cloud = arrays["observation.point_cloud_rgb"][frames], arrays["observation.point_cloud"][frames]
    found = np.abs(rgb - np.asarray(script.BLUE_RGB)).max(-1) < 0.05
    assert found.sum(-1).min() > 0  # blue is in view in every descent frame
    # every point of that colour lies on the 5 cm cube: within its half-diagonal of its centre
    distance = np.linalg.norm(cloud - blue[frames][:, None, :], axis=-1)[found]
    assert distance.max() < 0.025 * np.sqrt(3) + 0.002
