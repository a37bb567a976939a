"""Fixtures of the teleoperation tests: the recorded human hand data and the LEAP models."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

HUMAN_DIR = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "human_hand"


def _load(name: str) -> np.ndarray:
    path = HUMAN_DIR / name
    if not path.is_file():
        pytest.skip(f"human hand data not found at {path} (see shared/data/human_hand/README.md)")
    return np.load(path)


@pytest.fixture(scope="session")
def human_mano() -> np.ndarray:
    """(621, 21, 3) keypoints in the operator hand frame H (README: z to fingers, y to thumb)."""
    return _load("human_joint_right_mano.npy")


@pytest.fixture(scope="session")
def mediapipe_world() -> np.ndarray:
    """(621, 21, 3) raw MediaPipe world landmarks of the same recording."""
    return _load("mediapipe_world_landmarks.npy")


@pytest.fixture(scope="session")
def right_hand():
    from vihateleop_envs.teleop.hand_model import LeapHandModel

    return LeapHandModel("right")


@pytest.fixture(scope="session")
def left_hand():
    from vihateleop_envs.teleop.hand_model import LeapHandModel

    return LeapHandModel("left")
