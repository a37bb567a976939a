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

TASKS: dict[str, str] = {
    "PegInHole": "vihateleop_envs.tasks.peg_in_hole:PegInHoleEnv",
    "CubeStack": "vihateleop_envs.tasks.cube_stack:CubeStackEnv",
    "FruitPlace": "vihateleop_envs.tasks.fruit_place:FruitPlaceEnv",
    "BimanualHandover": "vihateleop_envs.tasks.bimanual_handover:BimanualHandoverEnv",
    "EggTransfer": "vihateleop_envs.tasks.egg_transfer:EggTransferEnv",
    "ChipGrasp": "vihateleop_envs.tasks.chip_grasp:ChipGraspEnv",
}
"""Task name -> entry point; the Gymnasium id is `ViHaTeleop/<name>-v0`."""

_EPISODE_STEPS = {"PegInHole": 800, "CubeStack": 1200, "FruitPlace": 900, "BimanualHandover": 800, "EggTransfer": 600, "ChipGrasp": 600}


def env_id(task: str) -> str:
    """Gymnasium id of a task name, e.g. "PegInHole" -> "ViHaTeleop/PegInHole-v0"."""
    if task not in TASKS:
        raise KeyError(f"unknown task {task!r}; available: {sorted(TASKS)}")
    return f"ViHaTeleop/{task}-v0"


for _task, _entry in TASKS.items():
    if env_id(_task) not in gym.registry:
        gym.register(id=env_id(_task), entry_point=_entry, max_episode_steps=_EPISODE_STEPS[_task])
