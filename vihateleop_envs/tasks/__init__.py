"""The task environments, one module each.

A module here that defines a `ViHaTeleopEnv` subclass with a `task_name` is a task: `TASKS` finds
it and `vihateleop_envs` registers it with Gymnasium (`max_episode_steps` from its `episode_s`).
The class is the task's whole specification: scene, start distribution, success and failure,
reward terms, time limit, point-cloud crop box, retargeting parallelism, privileged bodies.
Adding a task is adding its module, plus a scripted expert (`demos/experts.py`) and a synthetic
operator (`demos/operators/tasks.py`) where it should have demonstrations.
"""

from __future__ import annotations

import pkgutil
from importlib import import_module

from vihateleop_envs.env import ViHaTeleopEnv


def _discover() -> dict[str, type[ViHaTeleopEnv]]:
    found: dict[str, type[ViHaTeleopEnv]] = {}
    for info in pkgutil.iter_modules(__path__):
        module = import_module(f"{__name__}.{info.name}")
        for value in vars(module).values():
            if isinstance(value, type) and issubclass(value, ViHaTeleopEnv) and value.__module__ == module.__name__ and value.task_name:
                if value.task_name in found:
                    raise RuntimeError(f"task name {value.task_name!r} is declared by {found[value.task_name]} and {value}")
                found[value.task_name] = value
    return found


TASKS: dict[str, type[ViHaTeleopEnv]] = _discover()
"""Task name -> env class, for every task module in this package."""


def task_class(task: str) -> type[ViHaTeleopEnv]:
    """The env class of a task name ("PegInHole" -> PegInHoleEnv), for its class attributes."""
    if task not in TASKS:
        raise KeyError(f"unknown task {task!r}; available: {sorted(TASKS)}")
    return TASKS[task]


def privileged_layout(task: str, body: str) -> tuple[slice, slice | None]:
    """Where `body`'s position and the task's target position (x, y; None if it has none) lie in
    the task env's privileged state (`ViHaTeleopEnv.privileged_state`)."""
    env_cls = task_class(task)
    if body not in env_cls.privileged_bodies:
        raise ValueError(f"{task} records the poses of {list(env_cls.privileged_bodies)}, not {body!r}")
    arms = 2 if env_cls.bimanual else 1
    start = 3 * arms + 7 * env_cls.privileged_bodies.index(body)
    targets = 3 * arms + 7 * len(env_cls.privileged_bodies)
    return slice(start, start + 3), slice(targets, targets + 2) if env_cls.privileged_target_dim >= 2 else None
