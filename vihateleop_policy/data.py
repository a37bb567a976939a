"""Fast training windows over a LeRobot dataset, held in memory.

LeRobotDataset's windowed reads (`delta_timestamps`) decode every requested column per query
and measured 27-37 samples/s on point-cloud datasets here; training needs thousands. This loader
reads the dataset's parquet columns once into NumPy arrays and gathers windows by indexing.

Windows follow LeRobot exactly (tested against `LeRobotDataset(delta_timestamps=...)`): for
frame i of an episode spanning frames [s, e) and a key with delta indices D, the window holds
frames clip(i + d, s, e - 1) for d in D, and `<key>_is_pad` marks the d with i + d outside
[s, e). For a diffusion policy with n_obs_steps observations and a horizon of actions, the
observation deltas are 1 - n_obs_steps .. 0 and the action deltas 1 - n_obs_steps ..
horizon - n_obs_steps (`WindowSpec`).

Optionally the action targets are low-passed per episode (`lowpass_actions`), for teleoperated
demonstrations whose commands carry the operator's tremor and the tracker's noise.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch


@dataclass(frozen=True)
class WindowSpec:
    """Which keys to window and how far: observation history and action horizon, in frames."""

    n_obs_steps: int = 2
    horizon: int = 16
    observation_keys: tuple[str, ...] = ("observation.state", "observation.point_cloud", "observation.tactile_points")
    action_key: str = "action"
    episode_start_keys: tuple[str, ...] = ()
    """Keys whose value at the first frame of the window's episode is added as `<key>.episode_start`."""

    def __post_init__(self) -> None:
        if self.n_obs_steps < 1 or self.horizon < self.n_obs_steps:
            raise ValueError(f"need 1 <= n_obs_steps <= horizon, got n_obs_steps={self.n_obs_steps}, horizon={self.horizon}")

    @property
    def observation_deltas(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1))

    @property
    def action_deltas(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1 - self.n_obs_steps + self.horizon))

    def delta_indices(self) -> dict[str, list[int]]:
        out = {key: self.observation_deltas for key in self.observation_keys}
        out[self.action_key] = self.action_deltas
        return out

    def delta_timestamps(self, fps: float) -> dict[str, list[float]]:
        """The same windows in LeRobotDataset's terms."""
        return {key: [d / fps for d in deltas] for key, deltas in self.delta_indices().items()}


def mistake_windows(episode_index: np.ndarray, frame_index: np.ndarray, mistakes: Mapping[str, Sequence[Sequence[int]]],
                    action_deltas: Sequence[int]) -> np.ndarray:  # fmt: skip
    """Which frames' windows (bool, per frame) have an action target inside a mistaken span:
    frame t of an episode with spans [a, b] (`operator_mistakes`, frames inclusive) is one where
    t + min(deltas) <= b and t + max(deltas) >= a."""
    out = np.zeros(len(frame_index), dtype=bool)
    low, high = min(action_deltas), max(action_deltas)
    for episode, spans in mistakes.items():
        rows = episode_index == int(episode)
        for a, b in spans:
            out[rows] |= (frame_index[rows] + low <= b) & (frame_index[rows] + high >= a)
    return out


def check_lowpass_cutoff(cutoff_hz: float, fps: float) -> None:
    """A cutoff must lie strictly between 0 and the Nyquist frequency fps / 2."""
    if not 0 < cutoff_hz < fps / 2:
        raise ValueError(f"action_lowpass_hz must lie in (0, {fps / 2}) Hz for a {fps} fps dataset, got {cutoff_hz}")


def lowpass_actions(actions: np.ndarray, episode_index: np.ndarray, fps: float, cutoff_hz: float) -> np.ndarray:
    """Zero-phase low-pass of each episode's action sequence (T, A), episodes never mixed.

    A second-order Butterworth filter run forwards and backwards (`scipy.signal.filtfilt`): no
    phase lag, so a filtered target does not trail the motion; the pair's gain is the filter's
    squared magnitude, |H(f)|^2 = 1 / (1 + (f / f_c)^4) (bilinear-warped), -6 dB at the cutoff
    f_c. Episodes too short for the filter's edge padding keep their actions.
    """
    from scipy.signal import butter, filtfilt

    check_lowpass_cutoff(cutoff_hz, fps)
    b, a = butter(2, cutoff_hz / (fps / 2))
    out = np.array(actions, dtype=np.float64, copy=True)
    starts = np.flatnonzero(np.r_[True, episode_index[1:] != episode_index[:-1]])
    for s, e in zip(starts, np.r_[starts[1:], len(out)]):
        if e - s > 3 * max(len(a), len(b)):
            out[s:e] = filtfilt(b, a, out[s:e], axis=0)
    return out.astype(actions.dtype)


class WindowDataset(torch.utils.data.Dataset):
    """All frames of a LeRobot dataset, windowed per `WindowSpec`, from arrays in memory.

    `dataset[i]` returns what `LeRobotDataset(root, delta_timestamps=spec.delta_timestamps(fps))[i]`
    returns for the windowed keys (tensors with a leading time axis, plus `<key>_is_pad`), and
    `episode_index`, `frame_index`, `index`. `batch(indices)` gathers many at once. With
    `action_lowpass_hz` the action column is replaced by `lowpass_actions` of it, episode by episode.
    """

    def __init__(self, root: str | Path, spec: WindowSpec, episodes: Sequence[int] | None = None, action_lowpass_hz: float | None = None):
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        from vihateleop_envs.demos.dataset_check import local_file_problems

        self.root = Path(root)
        self.spec = spec
        problems = local_file_problems(self.root)
        if problems:
            raise FileNotFoundError(f"dataset {self.root} is incomplete: " + "; ".join(problems))
        source = LeRobotDataset(f"local/{self.root.name}", root=self.root, episodes=list(episodes) if episodes else None, video_backend="pyav")
        self.meta = source.meta
        self.fps = source.meta.fps
        missing = [k for k in spec.delta_indices() if k not in source.meta.features]
        if missing:
            raise KeyError(f"dataset {self.root} lacks {missing}; it has {sorted(source.meta.features)}")
        keys = list(dict.fromkeys(list(spec.delta_indices()) + list(spec.episode_start_keys))) + ["episode_index", "frame_index", "index"]
        columns = source.hf_dataset.with_format("numpy", columns=keys)[:]
        self.arrays: dict[str, np.ndarray] = {k: np.ascontiguousarray(columns[k]) for k in keys}
        n = len(self.arrays["index"])
        episode = self.arrays["episode_index"]
        if action_lowpass_hz is not None:
            self.arrays[spec.action_key] = lowpass_actions(self.arrays[spec.action_key], episode, self.fps, action_lowpass_hz)
        # Episode bounds per frame, in positions of this (possibly episode-filtered) table.
        starts = np.flatnonzero(np.r_[True, episode[1:] != episode[:-1]])
        ends = np.r_[starts[1:], n]
        lengths = ends - starts
        self._start = np.repeat(starts, lengths)
        self._end = np.repeat(ends, lengths)
        self._deltas = {k: np.asarray(d, dtype=np.int64) for k, d in spec.delta_indices().items()}
        self._frame_keys: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.arrays["index"])

    def transform_column(self, key: str, fn) -> None:
        """Replace a column by `fn(column)` (N, ...) -> (N, ...), one row per frame: the policy's
        own terms for a recorded quantity (the flange pose of the recorded joints, say)."""
        column = fn(self.arrays[key])
        if len(column) != len(self.arrays[key]):
            raise ValueError(f"transforming {key} gave {len(column)} rows for {len(self.arrays[key])} frames")
        self.arrays[key] = np.ascontiguousarray(column)

    def add_frame_column(self, key: str, values: np.ndarray) -> None:
        """A per-frame column (N, ...) derived from the table, given with each window's frame (B, ...)."""
        if len(values) != len(self):
            raise ValueError(f"column {key} has {len(values)} rows for {len(self)} frames")
        self.arrays[key] = np.ascontiguousarray(values)
        self._frame_keys = (*self._frame_keys, key)

    def batch(self, indices: Sequence[int] | np.ndarray) -> dict[str, torch.Tensor]:
        """Windows for many frames: each windowed key (B, T, ...), `<key>_is_pad` (B, T)."""
        idx = np.asarray(indices, dtype=np.int64)
        out: dict[str, torch.Tensor] = {}
        start, end = self._start[idx, None], self._end[idx, None]
        for key, deltas in self._deltas.items():
            query = idx[:, None] + deltas[None, :]
            out[key] = torch.from_numpy(self.arrays[key][np.clip(query, start, end - 1)])
            out[f"{key}_is_pad"] = torch.from_numpy((query < start) | (query >= end))
        for key in self.spec.episode_start_keys:
            out[f"{key}.episode_start"] = torch.from_numpy(self.arrays[key][self._start[idx]])
        for key in ("episode_index", "frame_index", "index", *self._frame_keys):
            out[key] = torch.from_numpy(self.arrays[key][idx])
        return out

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return {k: v[0] for k, v in self.batch([i]).items()}


class RandomWindowSampler:
    """Endless shuffled mini-batches of windows, reproducible from a seed and resumable.

    The order is a sequence of permutations of all frames (or of `indices`, e.g. the frames of the
    training episodes) drawn from `np.random.default_rng(seed)`; `state()` / `load_state()` carry
    the position, so a resumed run sees the same batches.
    """

    def __init__(self, dataset: WindowDataset, batch_size: int, seed: int = 0, indices: np.ndarray | None = None):
        self.dataset = dataset
        self.batch_size = batch_size
        self.seed = seed
        self.indices = np.arange(len(dataset)) if indices is None else np.asarray(indices, dtype=np.int64)
        self._epoch = 0
        self._offset = 0
        self._order = self._permutation(0)

    def _permutation(self, epoch: int) -> np.ndarray:
        return self.indices[np.random.default_rng([self.seed, epoch]).permutation(len(self.indices))]

    def next_indices(self) -> np.ndarray:
        picked = []
        need = self.batch_size
        while need:
            take = self._order[self._offset : self._offset + need]
            picked.append(take)
            self._offset += len(take)
            need -= len(take)
            if self._offset >= len(self._order):
                self._epoch += 1
                self._offset = 0
                self._order = self._permutation(self._epoch)
        return np.concatenate(picked)

    def state(self) -> dict[str, int]:
        return {"seed": self.seed, "epoch": self._epoch, "offset": self._offset}

    def load_state(self, state: Mapping[str, int]) -> None:
        if state["seed"] != self.seed:
            raise ValueError(f"sampler state is for seed {state['seed']}, this sampler has seed {self.seed}")
        self._epoch, self._offset = int(state["epoch"]), int(state["offset"])
        self._order = self._permutation(self._epoch)
