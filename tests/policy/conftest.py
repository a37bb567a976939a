"""A tiny real LeRobot dataset in which the action chunk is a function of what the policy sees."""

from __future__ import annotations

import numpy as np
import pytest

N_VISUAL, P, H, W = 24, 3, 2, 2
STATE_DIM = ACTION_DIM = 4
EPISODES, FRAMES = 4, 20


def tiny_frames(episode: int):
    """Episode e: a point cluster at its own place and its own pad deformation; the action ramps
    from the state towards a target set by both the cluster and the deformation."""
    rng = np.random.default_rng(episode)
    centre = np.array([0.35 + 0.1 * episode, -0.2 + 0.12 * episode, 0.05], np.float32)
    cloud = (centre + 0.01 * rng.standard_normal((N_VISUAL, 3))).astype(np.float32)
    deformation = 0.4 * (episode % 2) + 0.2
    taxels = np.zeros((P * H * W, 4), np.float32)
    taxels[:, :3] = centre + np.array([0.0, 0.0, 0.1], np.float32) + 0.005 * rng.standard_normal((P * H * W, 3))
    taxels[:, 3] = deformation
    target = np.array([centre[0], centre[1], deformation, -deformation], np.float32) * 2.0
    for t in range(FRAMES):
        alpha = t / (FRAMES - 1)
        state = (1 - alpha) * np.zeros(STATE_DIM, np.float32) + alpha * target
        action = (1 - min(1.0, alpha + 1 / (FRAMES - 1))) * np.zeros(ACTION_DIM, np.float32) + min(1.0, alpha + 1 / (FRAMES - 1)) * target
        yield {
            "observation.state": state.astype(np.float32),
            "observation.point_cloud": cloud,
            "observation.tactile": np.full((P, H, W), deformation, np.float32),
            "observation.tactile_points": taxels,
            "action": action.astype(np.float32),
        }


COLOURS = np.array([[0.85, 0.2, 0.15], [0.15, 0.35, 0.85]], np.float32)


def colour_twin_frames(episode: int):
    """Episodes 0 and 1 (and 2, 3) see one and the same cloud, red in 0 and blue in 1; the action
    is a target that only the colour tells apart, which the state then ramps to."""
    rng = np.random.default_rng(0)
    cloud = (np.array([0.5, 0.0, 0.05], np.float32) + 0.01 * rng.standard_normal((N_VISUAL, 3))).astype(np.float32)
    rgb = np.repeat(COLOURS[episode % 2][None], N_VISUAL, axis=0)
    target = np.array([1.0, -1.0, 0.5, -0.5], np.float32) * (1 if episode % 2 else -1)
    for t in range(FRAMES):
        alpha = t / (FRAMES - 1)
        yield {
            "observation.state": (alpha * target).astype(np.float32),
            "observation.point_cloud": cloud,
            "observation.point_cloud_rgb": rgb,
            "action": target,
        }


def write_colour_twin_dataset(root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {
        "observation.state": {"dtype": "float32", "shape": (STATE_DIM,), "names": [f"q{i}" for i in range(STATE_DIM)]},
        "observation.point_cloud": {"dtype": "float32", "shape": (N_VISUAL, 3), "names": ["point", "xyz"]},
        "observation.point_cloud_rgb": {"dtype": "float32", "shape": (N_VISUAL, 3), "names": ["point", "rgb"]},
        "action": {"dtype": "float32", "shape": (ACTION_DIM,), "names": [f"q{i}" for i in range(ACTION_DIM)]},
    }
    ds = LeRobotDataset.create("local/twins", fps=20, features=features, root=root, robot_type="test", use_videos=False, video_backend="pyav")
    for e in range(EPISODES):
        for frame in colour_twin_frames(e):
            ds.add_frame(frame | {"task": "reach"})
        ds.save_episode()
    ds.finalize()
    return root


def write_tiny_dataset(root, with_tactile: bool = True):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {
        "observation.state": {"dtype": "float32", "shape": (STATE_DIM,), "names": [f"q{i}" for i in range(STATE_DIM)]},
        "observation.point_cloud": {"dtype": "float32", "shape": (N_VISUAL, 3), "names": ["point", "xyz"]},
        "action": {"dtype": "float32", "shape": (ACTION_DIM,), "names": [f"q{i}" for i in range(ACTION_DIM)]},
    }
    if with_tactile:
        features["observation.tactile"] = {"dtype": "float32", "shape": (P, H, W), "names": ["pad", "row", "col"]}
        features["observation.tactile_points"] = {"dtype": "float32", "shape": (P * H * W, 4), "names": ["taxel", "xyzd"]}
    ds = LeRobotDataset.create("local/tiny", fps=20, features=features, root=root, robot_type="test", use_videos=False, video_backend="pyav")
    for e in range(EPISODES):
        for frame in tiny_frames(e):
            ds.add_frame({k: v for k, v in frame.items() if k in features} | {"task": "reach"})
        ds.save_episode()
    ds.finalize()
    return root


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    return write_tiny_dataset(tmp_path_factory.mktemp("tiny") / "tiny")


@pytest.fixture(scope="session")
def tiny_dataset_without_tactile(tmp_path_factory):
    return write_tiny_dataset(tmp_path_factory.mktemp("tiny_vision") / "tiny", with_tactile=False)


@pytest.fixture(scope="session")
def colour_twin_dataset(tmp_path_factory):
    return write_colour_twin_dataset(tmp_path_factory.mktemp("twins") / "twins")


TINY_POLICY = dict(
    point_encoder_dims=(16, 32), point_feature_dim=32, state_feature_dim=16, down_dims=(16, 32),
    kernel_size=3, n_groups=4, diffusion_step_embed_dim=16, horizon=8, n_action_steps=4,
)  # fmt: skip
