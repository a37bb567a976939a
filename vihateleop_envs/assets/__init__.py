"""Robot models from MuJoCo Menagerie and the procedural task objects."""

from vihateleop_envs.assets.menagerie import MENAGERIE_ROOT_ENV, model_path

__all__ = ["MENAGERIE_ROOT_ENV", "model_path"]
