"""Demonstrations: the raw episode format, the recorder, scripted experts and the collection CLI."""


def by_task(base: type) -> dict[str, type]:
    """Task name -> class, for every subclass of `base` at any depth that names a `task` (the
    registries of the scripted experts and of the synthetic operators)."""
    found, todo = {}, list(base.__subclasses__())
    while todo:
        cls = todo.pop(0)
        if getattr(cls, "task", None):
            found[cls.task] = cls
        todo += cls.__subclasses__()
    return found
