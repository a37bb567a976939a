"""Offscreen RGB rendering for people: `render()` frames and videos (not an observation).

CPU rasterisers (Mesa llvmpipe under EGL or OSMesa) are bound by triangles: the visual meshes
(about 680k triangles) render at 2-4 frames/s, the collision geometry at 10-30 frames/s at
640 x 480. `geoms="collision"` (the default) shows task objects, FR3 collision meshes and LEAP
collision boxes with the tactile pads; `"visual"` shows the Menagerie visual meshes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

from vihateleop_envs.errors import ConfigError, ViHaTeleopError
from vihateleop_envs.scene import COLLISION_GROUPS, VISUAL_GROUPS


class RenderError(ViHaTeleopError, RuntimeError):
    """No OpenGL context could be created."""


@dataclass(frozen=True)
class RenderConfig:
    width: int = 640
    height: int = 480
    camera: str = "overview"
    geoms: Literal["collision", "visual"] = "collision"

    def __post_init__(self) -> None:
        if self.geoms not in ("collision", "visual"):
            raise ConfigError(f"render geoms must be 'collision' or 'visual', got {self.geoms!r}")
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise ConfigError(f"render size must lie in [16, 4096], got {self.width} x {self.height}")


class SceneRenderer:
    """Lazily creates a `mujoco.Renderer` (and its GL context) on the first frame.

    Holds no GL state until then, so an env that owns one can be pickled for async vector envs.
    """

    def __init__(self, model: mujoco.MjModel, config: RenderConfig | None = None):
        self.config = config or RenderConfig()
        self._model = model
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.config.camera) < 0:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise ConfigError(f"camera {self.config.camera!r} does not exist; available: {names}")
        self._groups = COLLISION_GROUPS if self.config.geoms == "collision" else VISUAL_GROUPS
        self._renderer: mujoco.Renderer | None = None
        self._option: mujoco.MjvOption | None = None

    def render(self, data: mujoco.MjData, camera: str | None = None) -> np.ndarray:
        """(height, width, 3) uint8 RGB frame from `camera` (default: the configured one)."""
        if self._renderer is None:
            try:
                self._renderer = mujoco.Renderer(self._model, self.config.height, self.config.width)
            except Exception as exc:
                raise RenderError(
                    f"could not create an offscreen OpenGL context ({exc}). Without a display, set "
                    "MUJOCO_GL=egl (or osmesa) before mujoco is first imported; importing vihateleop_envs "
                    "first sets it for you."
                ) from exc
            self._option = mujoco.MjvOption()
            for g in range(len(self._option.geomgroup)):
                self._option.geomgroup[g] = int(g in self._groups)
        self._renderer.update_scene(data, camera=camera or self.config.camera, scene_option=self._option)
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = self._option = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderer"] = state["_option"] = None
        return state
