"""Gel law of the 9DTact-like pad: normal force (N) -> peak deformation (mm).

9DTact (Lin et al. 2023) has a 2.5 mm gel that deforms up to about 2 mm, calibrated by pressing a
4 mm-radius ball. For a sphere on an elastic half-space, Hertz gives delta = c F^(2/3). The gel
cannot deform past its thickness, so the law saturates smoothly there:

    delta(F) = delta_sat * tanh(c F^(2/3) / delta_sat),

with c chosen so that delta(`full_scale_force_n`) = `full_scale_depth_mm`. It is 0 at F = 0,
strictly increasing, Hertzian for small forces and below `delta_sat` = the gel thickness. The
constants are estimates that span 0-2 mm over the LEAP Hand's fingertip force range (a tip of the
kp = 3 hand cannot push much more than 5 N), not a calibration of a physical sensor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vihateleop_envs.errors import ConfigError


@dataclass(frozen=True)
class GelLaw:
    full_scale_force_n: float = 5.0
    full_scale_depth_mm: float = 2.0
    gel_thickness_mm: float = 2.5
    """Saturation depth `delta_sat`."""

    def __post_init__(self) -> None:
        if not 0 < self.full_scale_depth_mm < self.gel_thickness_mm:
            raise ConfigError(
                f"full_scale_depth_mm must lie in (0, gel_thickness_mm={self.gel_thickness_mm}), "
                f"got {self.full_scale_depth_mm}"
            )
        if self.full_scale_force_n <= 0:
            raise ConfigError(f"full_scale_force_n must be > 0, got {self.full_scale_force_n}")

    @property
    def hertz_coefficient(self) -> float:
        """c in mm / N^(2/3), from delta(full_scale_force_n) = full_scale_depth_mm."""
        sat = self.gel_thickness_mm
        return float(np.arctanh(self.full_scale_depth_mm / sat) * sat / self.full_scale_force_n ** (2 / 3))

    def depth_mm(self, force_n: np.ndarray | float) -> np.ndarray:
        """Peak deformation (mm) for a normal force (N); negative forces count as 0."""
        force = np.maximum(np.asarray(force_n, dtype=float), 0.0)
        sat = self.gel_thickness_mm
        return sat * np.tanh(self.hertz_coefficient * force ** (2 / 3) / sat)
