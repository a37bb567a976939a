"""Locating the MuJoCo Menagerie models (Franka FR3, LEAP Hand).

The models are resolved through the `mujoco-menagerie` package, which downloads them on first use.
Offline, point `MENAGERIE_ROOT` at a folder holding `franka_fr3/fr3.xml` and
`leap_hand/right_hand.xml` (CI and the tests use `../shared/menagerie`), or pass `root` explicitly.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

from vihateleop_envs.errors import AssetNotFoundError

MENAGERIE_ROOT_ENV = "MENAGERIE_ROOT"

Side = Literal["right", "left"]

_ROBOT_FILES: dict[str, str] = {
    "fr3": "franka_fr3/fr3.xml",
    "leap_right": "leap_hand/right_hand.xml",
    "leap_left": "leap_hand/left_hand.xml",
}


def _from_root(root: Path, relative: str) -> Path:
    path = root / relative
    if not path.is_file():
        raise AssetNotFoundError(
            f"{path} does not exist. {MENAGERIE_ROOT_ENV} (or the explicit root) must name a "
            f"MuJoCo Menagerie folder holding {', '.join(sorted(_ROBOT_FILES.values()))}; "
            f"got {root}."
        )
    return path


def _from_package(relative: str) -> Path:
    robot_dir, file_name = relative.split("/")
    try:
        import mujoco_menagerie
    except ImportError as exc:  # pragma: no cover - it is a hard dependency
        raise AssetNotFoundError(
            f"mujoco-menagerie is not installed and {MENAGERIE_ROOT_ENV} is not set; "
            f"install it or set {MENAGERIE_ROOT_ENV} to a local Menagerie copy."
        ) from exc
    try:
        return Path(mujoco_menagerie.get(robot_dir).path()) / file_name
    except Exception as exc:  # download errors, unknown robot, checksum
        raise AssetNotFoundError(
            f"could not fetch {robot_dir!r} through mujoco-menagerie ({exc}). Without internet, "
            f"set {MENAGERIE_ROOT_ENV} to a local Menagerie copy (folders franka_fr3/, leap_hand/)."
        ) from exc


def model_path(robot: Literal["fr3", "leap_right", "leap_left"], root: str | Path | None = None) -> Path:
    """Path of a robot's MJCF file.

    Args:
        robot: "fr3", "leap_right" or "leap_left".
        root: a Menagerie folder; defaults to `$MENAGERIE_ROOT`, then the mujoco-menagerie cache.

    Raises:
        AssetNotFoundError: naming the variable to set when the model cannot be found.
    """
    if robot not in _ROBOT_FILES:
        raise AssetNotFoundError(f"unknown robot {robot!r}; available: {sorted(_ROBOT_FILES)}")
    relative = _ROBOT_FILES[robot]
    root = root if root is not None else os.environ.get(MENAGERIE_ROOT_ENV)
    if root:
        return _from_root(Path(root).expanduser().resolve(), relative)
    return _from_package(relative)
