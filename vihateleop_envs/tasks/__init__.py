"""The task environments, one module each; `vihateleop_envs` registers them with Gymnasium."""

from importlib import import_module


def task_class(task: str) -> type:
    """The env class of a task name ("PegInHole" -> PegInHoleEnv), for its class attributes."""
    import vihateleop_envs

    if task not in vihateleop_envs.TASKS:
        raise KeyError(f"unknown task {task!r}; available: {sorted(vihateleop_envs.TASKS)}")
    module, cls = vihateleop_envs.TASKS[task].split(":")
    return getattr(import_module(module), cls)
