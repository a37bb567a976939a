"""Optional dependencies, named as the package's extras.

The plain install (`pip install vihateleop-sim`) is the simulation and teleoperation stack: the
environments, sensors, teleop, demonstration recording and the study runner. Converting demos to
LeRobot datasets, training and evaluating policies, the dataset viewer and the Ray backend are
extras, so that `gym.make("ViHaTeleop/PegInHole-v0")` does not pull torch, LeRobot and diffusers
(several GB).
"""

from __future__ import annotations

import importlib.util

from vihateleop_envs.errors import MissingExtraError

EXTRAS: dict[str, tuple[str, ...]] = {
    "dataset": ("lerobot",),
    "training": ("torch", "lerobot", "diffusers"),
    "viewer": ("rerun", "lerobot"),
    "ray": ("ray",),
}
"""Extra -> the modules it provides (what `require` looks for)."""


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ImportError:  # a finder that refuses the name
        return False


def require(extra: str, purpose: str) -> None:
    """Raise `MissingExtraError` naming the pip command if a module of `extra` is not installed."""
    missing = [module for module in EXTRAS[extra] if not _installed(module)]
    if missing:
        raise MissingExtraError(
            f"{purpose} needs {', '.join(missing)}, which the plain install leaves out: pip install \"vihateleop-sim[{extra}]\""
        )
