"""ViHaTeleop-Sim environments: Franka FR3 + LEAP Hand with 9DTact-like tactile pads in MuJoCo.

Importing the package picks MuJoCo's headless EGL renderer on Linux machines without a display
(unless `MUJOCO_GL` is already set), so `render()` works on servers and in CI.
"""

import os
import sys

if sys.platform.startswith("linux") and "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"

import gymnasium as gym

from vihateleop_envs.tasks import TASKS  # noqa: E402  (after MUJOCO_GL is chosen: the tasks import MuJoCo)


def env_id(task: str) -> str:
    """Gymnasium id of a task name, e.g. "PegInHole" -> "ViHaTeleop/PegInHole-v0"."""
    if task not in TASKS:
        raise KeyError(f"unknown task {task!r}; available: {sorted(TASKS)}")
    return f"ViHaTeleop/{task}-v0"


for _task, _cls in TASKS.items():
    if env_id(_task) not in gym.registry:
        gym.register(id=env_id(_task), entry_point=f"{_cls.__module__}:{_cls.__name__}", max_episode_steps=_cls.episode_steps())
