"""Reading a converted dataset back: its provenance, a fingerprint, missing files, `--check`.

`vihateleop-convert` writes `meta/vihateleop_source.json` beside LeRobot's own metadata
(`PROVENANCE_FILE`); training reads it for the demonstration seeds, the control period and the
crop box, and fingerprints the dataset to tell a resumed run that its data changed.
`local_file_problems` is checked before LeRobot opens a local dataset (LeRobot would fall back
to the Hub and report a network error instead of the broken file); `check` validates a whole
dataset (`vihateleop-convert --check DIR`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from vihateleop_envs.extras import require
from vihateleop_envs.scene import SceneConfig

PROVENANCE_FILE = "meta/vihateleop_source.json"


def dataset_provenance(root: Path | str) -> dict[str, Any]:
    """What `vihateleop-convert` recorded for a converted dataset ({} for other datasets)."""
    path = Path(root) / PROVENANCE_FILE
    try:
        return json.loads(path.read_text()) if path.is_file() else {}
    except json.JSONDecodeError:
        return {}


def dataset_fingerprint(root: Path | str) -> str:
    """SHA-1 over a LeRobot dataset's metadata files and the names and sizes of its data files:
    changes whenever the dataset is converted again from other episodes (cheap: no data is read),
    and only then. JSON files count by their content with sorted keys: LeRobot writes the
    features of `stats.json` in set order, which Python's string hashing changes from process to
    process, so the same episodes converted twice differ in key order only."""
    import hashlib

    root = Path(root)
    digest = hashlib.sha1()
    for path in sorted(p for p in (root / "meta").rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(root)).encode())
        content = path.read_bytes()
        if path.suffix == ".json":
            try:
                content = json.dumps(json.loads(content), sort_keys=True).encode()
            except json.JSONDecodeError:
                pass  # an unreadable file counts by its bytes
        digest.update(content)
    for path in sorted(p for p in (root / "data").rglob("*") if p.is_file()):
        digest.update(f"{path.relative_to(root)}:{path.stat().st_size}".encode())
    return digest.hexdigest()


def local_file_problems(root: Path | str) -> list[str]:
    """What is missing or unreadable among a local LeRobot dataset's files, each naming the file.

    Checked before LeRobot opens a dataset: given a local root whose files are incomplete,
    LeRobot falls back to downloading from the Hugging Face Hub, and the user sees a network
    error instead of the name of the broken file. Reads only the parquet footers.
    """
    import pyarrow.parquet as pq

    root = Path(root)
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        return [f"{info_path} is missing: not a LeRobot dataset (or an unfinished one)"]
    try:
        info = json.loads(info_path.read_text())
    except json.JSONDecodeError as exc:
        return [f"{info_path} is not valid JSON ({exc})"]
    problems = []
    for name in ("stats.json", "tasks.parquet"):
        if not (root / "meta" / name).is_file():
            problems.append(f"{root / 'meta' / name} is missing")
    rows = 0
    data_files = sorted((root / "data").rglob("*.parquet"))
    if not data_files:
        problems.append(f"{root / 'data'} holds no parquet files")
    for path in data_files + sorted((root / "meta" / "episodes").rglob("*.parquet")):
        try:
            footer = pq.read_metadata(path)
        except Exception as exc:  # pyarrow raises ArrowInvalid, OSError... for damaged files
            problems.append(f"{path} is unreadable ({type(exc).__name__}: {exc})")
            continue
        if path.is_relative_to(root / "data"):
            rows += footer.num_rows
    if data_files and not problems and rows != info.get("total_frames"):
        problems.append(f"the data files hold {rows} frames, {info_path} says {info.get('total_frames')}: a data file is missing")
    return problems


def check(root: Path | str) -> dict[str, Any]:
    """Validate an existing LeRobot dataset; returns {"ok": bool, "problems": [...], ...}."""
    require("dataset", "checking a LeRobot dataset")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(root)
    problems = local_file_problems(root)
    if problems:
        return {"ok": False, "problems": problems}
    dataset = LeRobotDataset(f"local/{root.name}", root=root, video_backend="pyav")
    meta = dataset.meta
    control_dt_s = dataset_provenance(root).get("control_dt_s", SceneConfig.control_dt_s)
    if meta.fps != round(1.0 / control_dt_s):
        problems.append(f"fps is {meta.fps}, the episodes' control period {control_dt_s} s means {round(1.0 / control_dt_s)}")
    numeric = [k for k, f in meta.features.items() if f["dtype"] not in ("image", "video", "string")]
    data = dataset.hf_dataset.with_format("numpy", columns=numeric)[:]
    if len(data["index"]) != meta.total_frames:
        problems.append(f"{len(data['index'])} frames stored, metadata says {meta.total_frames}")
    episode_index = data["episode_index"]
    if len(np.unique(episode_index)) != meta.total_episodes:
        problems.append(f"{len(np.unique(episode_index))} episodes stored, metadata says {meta.total_episodes}")
    timestamps, frame_index = data["timestamp"], data["frame_index"]
    expected_ts = frame_index / meta.fps
    if not np.allclose(timestamps, expected_ts, atol=1e-4):
        problems.append("timestamps are not frame_index / fps")
    for key, feature in meta.features.items():
        if feature["dtype"] not in ("float32", "float64"):
            continue
        values = np.asarray(data[key])
        if values.shape[1:] != tuple(feature["shape"]) and not (tuple(feature["shape"]) == (1,) and values.ndim == 1):
            problems.append(f"{key} stored as {values.shape[1:]}, declared {tuple(feature['shape'])}")
        if not np.all(np.isfinite(values)):
            problems.append(f"{key} holds NaN or inf")
        stats = meta.stats.get(key) if meta.stats else None
        if stats is None:
            problems.append(f"no statistics for {key}")
            continue
        for name in ("mean", "std", "min", "max"):
            if not np.all(np.isfinite(np.asarray(stats[name]))):
                problems.append(f"statistics {key}.{name} are not finite")
    if meta.stats and "observation.point_cloud" in meta.stats:
        pc = meta.stats["observation.point_cloud"]
        if np.asarray(pc["min"]).shape != (3,):
            problems.append(f"point cloud statistics should be per xyz channel (3,), got {np.asarray(pc['min']).shape}")
    tasks = list(meta.tasks.index) if hasattr(meta.tasks, "index") else list(meta.tasks)
    if not tasks or any(not str(t).strip() for t in tasks):
        problems.append("empty task strings")
    return {
        "ok": not problems,
        "problems": problems,
        "episodes": meta.total_episodes,
        "frames": meta.total_frames,
        "features": sorted(meta.features),
        "tasks": [str(t) for t in tasks],
    }
