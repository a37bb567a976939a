"""The raw episode format: round trip, atomic writes, and corrupt files named in clear errors."""

import json
import zipfile

import numpy as np
import pytest

from vihateleop_envs.demos.format import CorruptEpisodeError, Episode, episode_path, list_episodes, read_episode, read_meta, write_episode


def small_episode(T: int = 5, A: int = 23, N: int = 16, P: int = 3, H: int = 4, W: int = 4) -> Episode:
    rng = np.random.default_rng(0)
    arrays = {
        "observation.agent_pos": rng.normal(size=(T, A)).astype(np.float32),
        "observation.point_cloud": rng.normal(size=(T, N, 3)).astype(np.float32),
        "observation.tactile": rng.random((T, P, H, W)).astype(np.float32),
        "observation.tactile_points": rng.normal(size=(T, P * H * W, 4)).astype(np.float32),
        "action": rng.normal(size=(T, A)).astype(np.float32),
        "reward": rng.normal(size=T).astype(np.float32),
        "timestamp_s": np.arange(T) * 0.05,
        "is_success": np.zeros(T, bool),
        "pad_force_n": rng.random((T, P)).astype(np.float32),
    }
    meta = {"format_version": 1, "task": "PegInHole", "env_id": "ViHaTeleop/PegInHole-v0", "seed": 3, "source": "expert",
            "success": False, "failure": None, "n_steps": T, "control_dt_s": 0.05}  # fmt: skip
    return Episode(arrays=arrays, meta=meta)


def test_round_trip_preserves_every_array_and_the_metadata(tmp_path):
    episode = small_episode()
    path = write_episode(episode_path(tmp_path, 7), episode)
    assert path.name == "episode_000007.npz"
    loaded = read_episode(path)
    assert loaded.meta == episode.meta and read_meta(path) == episode.meta
    for key, value in episode.arrays.items():
        np.testing.assert_array_equal(loaded.arrays[key], value)
        assert loaded.arrays[key].dtype == value.dtype
    assert list_episodes(tmp_path) == [path]


def test_a_failed_write_leaves_no_episode_behind(tmp_path, monkeypatch):
    def crash(*args, **kwargs):
        raise KeyboardInterrupt("killed mid-write")

    monkeypatch.setattr(np, "savez_compressed", crash)
    with pytest.raises(KeyboardInterrupt):
        write_episode(episode_path(tmp_path, 0), small_episode())
    assert list(tmp_path.iterdir()) == []


def test_inconsistent_episodes_are_refused_at_write(tmp_path):
    episode = small_episode()
    episode.arrays["reward"] = episode.arrays["reward"][:-1]
    with pytest.raises(CorruptEpisodeError, match="reward has 4 steps, action has 5"):
        write_episode(episode_path(tmp_path, 0), episode)
    assert not episode_path(tmp_path, 0).exists()


def _corrupt(path, how):
    if how == "truncated":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif how == "not a zip":
        path.write_bytes(b"hello")
    elif how == "zeroed block":  # the zip directory survives, a member's compressed data does not
        data = bytearray(path.read_bytes())
        data[len(data) // 3 : len(data) // 3 + 2048] = bytes(2048)
        path.write_bytes(bytes(data))
    elif how in ("missing array", "nan", "wrong shape", "colours unlike the cloud", "no metadata"):
        with np.load(path) as archive:
            content = {k: archive[k] for k in archive.files}
        if how == "missing array":
            del content["action"]
        elif how == "nan":
            content["observation.point_cloud"][2, 3, 0] = np.nan
        elif how == "wrong shape":
            content["observation.tactile_points"] = content["observation.tactile_points"][:, :5]
        elif how == "colours unlike the cloud":
            content["observation.point_cloud_rgb"] = np.zeros_like(content["observation.point_cloud"][:, :-1])
        else:
            del content["meta"]
        with open(path, "wb") as f:
            np.savez(f, **content)


@pytest.mark.parametrize(
    "how, message",
    [
        ("truncated", "not an episode archive"),
        ("not a zip", "not an episode archive"),
        ("zeroed block", "unreadable"),
        ("missing array", "missing arrays \\['action'\\]"),
        ("nan", "observation.point_cloud holds NaN"),
        ("wrong shape", "tactile_points"),
        ("colours unlike the cloud", "observation.point_cloud_rgb is \\(15, 3\\) per step, the cloud \\(16, 3\\)"),
        ("no metadata", "no metadata"),
    ],
)
def test_corrupt_files_are_named_in_the_error(tmp_path, how, message):
    path = write_episode(episode_path(tmp_path, 2), small_episode())
    _corrupt(path, how)
    with pytest.raises(CorruptEpisodeError, match=message) as err:
        read_episode(path)
    assert err.value.path == path and "episode_000002.npz" in str(err.value)


def test_meta_is_plain_json(tmp_path):
    path = write_episode(episode_path(tmp_path, 0), small_episode())
    with zipfile.ZipFile(path) as archive:
        assert "meta.npy" in archive.namelist()
    assert json.loads(json.dumps(read_meta(path)))["seed"] == 3
