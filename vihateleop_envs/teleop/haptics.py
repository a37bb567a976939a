"""Vibrotactile feedback: per-finger pad deformation -> LRA PWM duty (paper section III).

For each finger i (thumb, index, middle: the three pads of one hand, `PAD_FINGERS` order), with
delta_i the maximum deformation over the pad's taxels (mm) at control step k:

    v_i[k] = clip(PWM_max (delta_i[k] - delta_min) / (delta_max - delta_min), 0, PWM_max)
    u_i[k] = u_i[k-1] + alpha (v_i[k] - u_i[k-1]),     alpha = dt / (tau + dt),

the first-order low-pass (backward-Euler discretisation of tau du/dt = v - u, unity DC gain,
time constant `tau_s`, step response 1 - (1 - alpha)^k) starting from u = 0. Clipping comes
before the filter, so u stays within [0, PWM_max] as well. `delta_min`/`delta_max` are the
calibrated thresholds: below delta_min nothing vibrates (the gel's noise floor and light
brushes), at delta_max the motor is at full duty. The defaults are estimates for the simulated
9DTact gel (0-2 mm working range), to be tuned in pilot trials as the paper did.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vihateleop_envs.errors import ConfigError

N_FINGERS = 3
"""Thumb, index, middle: one LRA ring each."""


@dataclass(frozen=True)
class HapticsConfig:
    """Haptic mapping constants.

    Attributes:
        pwm_max: full-scale duty value sent to the driver (8-bit PWM: 255).
        delta_min_mm: deformation threshold below which the duty is 0.
        delta_max_mm: deformation giving full duty.
        tau_s: low-pass time constant (0 disables the filter).
        dt_s: update period (the 20 Hz control period).
    """

    pwm_max: int = 255
    delta_min_mm: float = 0.1
    delta_max_mm: float = 1.5
    tau_s: float = 0.05
    dt_s: float = 0.05

    def __post_init__(self) -> None:
        if not isinstance(self.pwm_max, (int, np.integer)) or isinstance(self.pwm_max, bool) or not 1 <= self.pwm_max <= 255:
            raise ConfigError(f"pwm_max must be an integer in [1, 255] (one byte on the wire), got {self.pwm_max!r}")
        if not (0 <= self.delta_min_mm < self.delta_max_mm):
            raise ConfigError(
                f"haptics needs 0 <= delta_min_mm < delta_max_mm, got {self.delta_min_mm!r}, {self.delta_max_mm!r}"
            )
        if not (self.tau_s >= 0 and np.isfinite(self.tau_s)):
            raise ConfigError(f"tau_s must be a finite number >= 0, got {self.tau_s!r}")
        if not self.dt_s > 0:
            raise ConfigError(f"dt_s must be > 0, got {self.dt_s!r}")

    @property
    def alpha(self) -> float:
        """Low-pass gain per update, dt / (tau + dt)."""
        return self.dt_s / (self.tau_s + self.dt_s)

    def mapping(self, delta_mm: np.ndarray) -> np.ndarray:
        """v = clip(PWM_max (delta - delta_min) / (delta_max - delta_min), 0, PWM_max), unfiltered."""
        scale = (np.asarray(delta_mm, float) - self.delta_min_mm) / (self.delta_max_mm - self.delta_min_mm)
        return np.clip(self.pwm_max * scale, 0.0, float(self.pwm_max))


class HapticMapper:
    """Stateful per-hand mapping from pad peaks (mm) to filtered duties (module docstring)."""

    def __init__(self, config: HapticsConfig | None = None):
        self.config = config or HapticsConfig()
        self._u = np.zeros(N_FINGERS)

    def reset(self) -> None:
        """Filter state back to 0 (motors off)."""
        self._u = np.zeros(N_FINGERS)

    @property
    def duty(self) -> np.ndarray:
        """The filtered duties u (3,), in [0, PWM_max]; a copy."""
        return self._u.copy()

    def update(self, peak_mm: np.ndarray) -> np.ndarray:
        """Advance one step with the pad peaks delta (3,) mm (NaN counts as no contact); returns u."""
        delta = np.asarray(peak_mm, dtype=float)
        if delta.shape != (N_FINGERS,):
            raise ConfigError(f"haptics expects 3 pad peaks (thumb, index, middle), got shape {delta.shape}")
        v = self.config.mapping(np.nan_to_num(delta, nan=0.0, posinf=self.config.delta_max_mm, neginf=0.0))
        self._u = self._u + self.config.alpha * (v - self._u)
        return self._u.copy()

    def update_from_tactile(self, tactile_mm: np.ndarray) -> np.ndarray:
        """Advance one step from the hand's three deformation maps (3, H, W) in mm."""
        maps = np.asarray(tactile_mm, dtype=float)
        if maps.ndim != 3 or maps.shape[0] != N_FINGERS:
            raise ConfigError(f"haptics expects tactile maps of shape (3, H, W), got {maps.shape}")
        return self.update(maps.reshape(N_FINGERS, -1).max(axis=1))

    @staticmethod
    def to_bytes(duty: np.ndarray) -> np.ndarray:
        """Duties rounded to uint8 for the wire."""
        return np.clip(np.rint(duty), 0, 255).astype(np.uint8)
