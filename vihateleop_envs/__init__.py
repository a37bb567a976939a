"""ViHaTeleop-Sim environments: Franka FR3 + LEAP Hand with 9DTact-like tactile pads in MuJoCo.

Importing the package picks MuJoCo's headless EGL renderer on Linux machines without a display
(unless `MUJOCO_GL` is already set), so `render()` works on servers and in CI.
"""

import os
import sys

if sys.platform.startswith("linux") and "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"
