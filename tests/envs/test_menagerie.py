from pathlib import Path

import pytest

from vihateleop_envs.assets import MENAGERIE_ROOT_ENV, model_path
from vihateleop_envs.errors import AssetNotFoundError
from vihateleop_envs.scene import SceneConfig, build_scene_spec


def test_models_resolve_from_menagerie_root(menagerie_root):
    assert model_path("fr3") == (menagerie_root / "franka_fr3" / "fr3.xml").resolve()
    assert model_path("leap_right").name == "right_hand.xml"
    assert model_path("leap_left", root=menagerie_root).name == "left_hand.xml"


def test_missing_models_name_the_variable_to_set(tmp_path, monkeypatch):
    monkeypatch.setenv(MENAGERIE_ROOT_ENV, str(tmp_path))
    with pytest.raises(AssetNotFoundError, match=MENAGERIE_ROOT_ENV) as err:
        model_path("fr3")
    assert "franka_fr3/fr3.xml" in str(err.value)
    with pytest.raises(AssetNotFoundError, match=MENAGERIE_ROOT_ENV):
        build_scene_spec(SceneConfig(menagerie_root=tmp_path / "nowhere"))


def test_unknown_robot_lists_the_choices():
    with pytest.raises(AssetNotFoundError, match="leap_right"):
        model_path("shadow_hand")  # type: ignore[arg-type]


def test_explicit_root_beats_the_environment(menagerie_root, monkeypatch):
    monkeypatch.setenv(MENAGERIE_ROOT_ENV, "/nonexistent")
    assert model_path("fr3", root=Path(menagerie_root)).is_file()
