"""The raw demonstration format: one `.npz` file per episode, written atomically.

File: `<folder>/episode_<index:06d>.npz`, a NumPy zip archive of arrays plus one JSON metadata
string. T is the number of control steps; frame t pairs the observation seen before step t with
the action sent at step t (LeRobot's frame convention); the final observation is not stored.

Arrays (float32 unless stated):

| key | shape | content |
| --- | --- | --- |
| observation.agent_pos | (T, A) | joint positions, rad (A = 23, or 46 bimanual) |
| observation.point_cloud | (T, N, 3) | front-camera cloud, m, robot base frame |
| observation.point_cloud_rgb | (T, N, 3) | colour of each cloud point, 0-1 (absent in episodes recorded before it) |
| observation.tactile | (T, P, H, W) | pad deformation, mm |
| observation.tactile_points | (T, P*H*W, 4) | taxel xyz (m) + deformation (mm) |
| observation.pixels | (T, h, w, 3) uint8 | optional front-camera RGB |
| observation.privileged_state | (T, K) | optional ground truth (object poses, targets; the env's `privileged_state`), for diagnostics |
| action | (T, A) | joint-position targets sent (commanded), rad |
| action.executed | (T, A) | optional: what the robot executed, where a perturbed collection disturbed it (`demos/perturbation.py`) |
| reward | (T,) | env reward of step t |
| timestamp_s | (T,) float64 | t * control period |
| is_success | (T,) bool | `info["is_success"]` after step t |
| pad_force_n | (T, P) | normal force on each pad's face after step t, N |
| peak_finger_force_n | (T,) | fragile tasks: largest single-finger force so far, N |
| operator.wrist_pose | (T, n_arms, 7) | teleop: wrist pose in the tracker frame, xyz (m) + quaternion wxyz |
| operator.keypoints | (T, n_arms, 21, 3) | teleop: MediaPipe-ordered hand keypoints, m |
| operator.engaged | (T, n_arms) bool | teleop: clutch / engagement per arm |
| haptics.duty | (T, n_arms, 3) | teleop: vibration duty per finger (thumb, index, middle) sent |

`meta` (a 0-d unicode array) holds JSON: `format_version`, `task`, `env_id`, `env_kwargs`, `seed`,
`source` ("expert", "operator" or "teleop"), `source_config`, `success`, `failure` (reason or
null), `truncation_reason`, `n_steps`, `control_dt_s`, `completion_time_s` (time of success, or
null), `progress`, `peak_contact_force_n`, `peak_finger_force_n` (`vihateleop_envs.episode`;
absent in episodes recorded before them), `created_utc`, `software_version`.

Writes go to a hidden temporary file in the same folder and are renamed into place, so a crash
never leaves a half episode under an episode name. `read_episode` validates everything it loads
and raises `CorruptEpisodeError` naming the file and the problem.
"""

from __future__ import annotations

import io
import json
import re
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vihateleop_envs.errors import ViHaTeleopError
from vihateleop_envs.files import write_bytes_atomic

FORMAT_VERSION = 1
EPISODE_PATTERN = re.compile(r"^episode_(\d{6})\.npz$")

REQUIRED_KEYS: tuple[str, ...] = (
    "observation.agent_pos",
    "observation.point_cloud",
    "observation.tactile",
    "observation.tactile_points",
    "action",
    "reward",
    "timestamp_s",
    "is_success",
    "pad_force_n",
)
OPTIONAL_KEYS: tuple[str, ...] = (
    "observation.point_cloud_rgb",
    "observation.pixels",
    "observation.privileged_state",
    "peak_finger_force_n",
    "operator.wrist_pose",
    "operator.keypoints",
    "operator.engaged",
    "haptics.duty",
    "action.executed",
)
REQUIRED_META: tuple[str, ...] = ("format_version", "task", "env_id", "seed", "source", "success", "failure", "n_steps", "control_dt_s")
_FLOAT_KEYS = {k for k in REQUIRED_KEYS + OPTIONAL_KEYS if k not in ("observation.pixels", "is_success", "operator.engaged")}


class CorruptEpisodeError(ViHaTeleopError):
    """An episode file is unreadable, incomplete or inconsistent."""

    def __init__(self, path: Path | str, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path = Path(path)
        self.reason = reason


@dataclass
class Episode:
    """One recorded episode: arrays keyed as in the table above, and its metadata."""

    arrays: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_steps(self) -> int:
        return int(len(self.arrays["action"]))

    @property
    def success(self) -> bool:
        return bool(self.meta["success"])


def episode_path(folder: Path | str, index: int) -> Path:
    return Path(folder) / f"episode_{index:06d}.npz"


def list_episodes(folder: Path | str) -> list[Path]:
    """Episode files in a folder, by index (temporary and set-aside files are not listed)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if EPISODE_PATTERN.match(p.name))


def validate(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> str | None:
    """The first problem found with an episode's content, or None if it is consistent."""
    missing = [k for k in REQUIRED_KEYS if k not in arrays]
    if missing:
        return f"missing arrays {missing}"
    missing_meta = [k for k in REQUIRED_META if k not in meta]
    if missing_meta:
        return f"missing metadata {missing_meta}"
    if meta["format_version"] != FORMAT_VERSION:
        return f"format_version {meta['format_version']} (this code reads {FORMAT_VERSION})"
    unknown = sorted(set(arrays) - set(REQUIRED_KEYS) - set(OPTIONAL_KEYS))
    if unknown:
        return f"unknown arrays {unknown}"
    T = len(arrays["action"])
    if T == 0:
        return "no steps"
    if meta["n_steps"] != T:
        return f"metadata says {meta['n_steps']} steps, the arrays hold {T}"
    for key, value in arrays.items():
        if value.shape[:1] != (T,):
            return f"{key} has {value.shape[0] if value.ndim else 'no'} steps, action has {T}"
        if key in _FLOAT_KEYS and not np.all(np.isfinite(value)):
            return f"{key} holds NaN or inf"
    A = arrays["action"].shape[1:]
    if arrays["observation.agent_pos"].shape[1:] != A:
        return f"observation.agent_pos is {arrays['observation.agent_pos'].shape[1:]} per step, action {A}"
    P, H, W = arrays["observation.tactile"].shape[1:]
    if arrays["observation.tactile_points"].shape[1:] != (P * H * W, 4):
        return f"observation.tactile_points is {arrays['observation.tactile_points'].shape[1:]} per step, expected {(P * H * W, 4)}"
    if arrays["observation.point_cloud"].ndim != 3 or arrays["observation.point_cloud"].shape[2] != 3:
        return f"observation.point_cloud is {arrays['observation.point_cloud'].shape[1:]} per step, expected (N, 3)"
    executed = arrays.get("action.executed")
    if executed is not None and executed.shape[1:] != A:
        return f"action.executed is {executed.shape[1:]} per step, action {A}"
    rgb = arrays.get("observation.point_cloud_rgb")
    if rgb is not None and rgb.shape != arrays["observation.point_cloud"].shape:
        return f"observation.point_cloud_rgb is {rgb.shape[1:]} per step, the cloud {arrays['observation.point_cloud'].shape[1:]}"
    return None


def write_episode(path: Path | str, episode: Episode) -> Path:
    """Validate and write an episode atomically (temporary file + rename). Returns the path."""
    path = Path(path)
    problem = validate(episode.arrays, episode.meta)
    if problem:
        raise CorruptEpisodeError(path, f"refusing to write an inconsistent episode: {problem}")
    buffer = io.BytesIO()
    np.savez_compressed(buffer, meta=np.array(json.dumps(episode.meta)), **episode.arrays)
    return write_bytes_atomic(path, buffer.getvalue())


def read_meta(path: Path | str) -> dict[str, Any]:
    """Only the metadata of an episode (cheap: one zip member)."""
    path = Path(path)
    if not zipfile.is_zipfile(path):
        raise CorruptEpisodeError(path, "not an episode archive (an .npz file is a zip archive; this one is not, or it is truncated)")
    try:
        with np.load(path, allow_pickle=False) as archive:
            return json.loads(str(archive["meta"]))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, zlib.error, EOFError, json.JSONDecodeError) as exc:
        raise CorruptEpisodeError(path, f"unreadable metadata ({type(exc).__name__}: {exc})") from exc


def read_episode(path: Path | str) -> Episode:
    """Load and validate an episode file.

    Raises:
        CorruptEpisodeError: the file is truncated, not a zip, lacks arrays or metadata, or its
            arrays disagree in length or shape or hold NaN.
    """
    path = Path(path)
    if not path.is_file():
        raise CorruptEpisodeError(path, "no such file")
    if not zipfile.is_zipfile(path):
        raise CorruptEpisodeError(path, "not an episode archive (an .npz file is a zip archive; this one is not, or it is truncated)")
    try:
        with np.load(path, allow_pickle=False) as archive:
            if "meta" not in archive.files:
                raise CorruptEpisodeError(path, "no metadata")
            meta = json.loads(str(archive["meta"]))
            arrays = {k: archive[k] for k in archive.files if k != "meta"}
    except CorruptEpisodeError:
        raise
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, zlib.error, EOFError, json.JSONDecodeError) as exc:
        raise CorruptEpisodeError(path, f"unreadable ({type(exc).__name__}: {exc})") from exc
    problem = validate(arrays, meta)
    if problem:
        raise CorruptEpisodeError(path, problem)
    return Episode(arrays=arrays, meta=meta)
