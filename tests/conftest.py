"""Shared fixtures. The robot models come from a local Menagerie copy (`MENAGERIE_ROOT`)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

# Headless rendering; must be decided before anything imports mujoco.
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
_LOCAL_MENAGERIE = REPO.parent / "shared" / "menagerie"
if not os.environ.get("MENAGERIE_ROOT") and _LOCAL_MENAGERIE.is_dir():
    os.environ["MENAGERIE_ROOT"] = str(_LOCAL_MENAGERIE)


@pytest.fixture(scope="session")
def menagerie_root() -> Path:
    root = os.environ.get("MENAGERIE_ROOT")
    if not root:
        pytest.fail("MENAGERIE_ROOT is not set and ../shared/menagerie does not exist")
    return Path(root)
