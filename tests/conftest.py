"""Shared fixtures. The robot models come from a local Menagerie copy (`MENAGERIE_ROOT`)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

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
