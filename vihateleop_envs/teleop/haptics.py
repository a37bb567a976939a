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

Contact events (optional, `transient_share` > 0; 0 is the paper's mapping above, unchanged). A
firm grip keeps delta_i at full scale, so the pressure term cannot show a contact made through
the held object (a cube landing on the one below, a tube meeting a rim): the pad map changes, its
peak does not. The event term reserves a share s of the duty for rises of the pad's summed
deformation S_i (mm over all taxels) above its recent level B_i:

    B_i[k] = B_i[k-1] + beta (S_i[k-1] - B_i[k-1]),     beta = dt / (tau_event + dt),  B_i[0] = 0
    r_i[k] = clip((S_i[k] - B_i[k]) / (rise max(B_i[k], S_floor)), 0, 1)
    v_i[k] = (1 - s) clip(PWM_max (delta_i[k] - delta_min) / (delta_max - delta_min), 0, PWM_max) + s PWM_max r_i[k]

so a relative rise of `transient_rise` over the last ~tau_event seconds (or an absolute rise of
rise * S_floor from a light touch) plays the reserved share at full duty, and a steady grip plays
(1 - s) of the paper's duty. v_i then goes through the same low-pass. Rendering contact
transients on top of a pressure cue is what event-based haptic displays do. The event constants'
defaults, with s = 0.3, were chosen by replaying recorded CubeStack demonstrations
(`scripts/touchdown_cues.py --transient-share`): 94% of the landings, and 17% of windows 1 s
earlier, then change some finger's duty by more than 20%.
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
        transient_share: share s of full duty reserved for contact events (0: the paper's mapping).
        transient_tau_s: time constant of the recent level B the event term compares against.
        transient_rise: relative rise of the summed deformation that plays the share at full duty.
        transient_floor_mm: summed deformation below which rises count as absolute (rise * floor).
    """

    pwm_max: int = 255
    delta_min_mm: float = 0.1
    delta_max_mm: float = 1.5
    tau_s: float = 0.05
    dt_s: float = 0.05
    transient_share: float = 0.0
    transient_tau_s: float = 0.5
    transient_rise: float = 0.5
    transient_floor_mm: float = 5.0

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
        if not 0.0 <= self.transient_share < 1.0:
            raise ConfigError(f"transient_share must be in [0, 1) (a share of the duty), got {self.transient_share!r}")
        for name in ("transient_tau_s", "transient_rise", "transient_floor_mm"):
            value = getattr(self, name)
            if not (value > 0 and np.isfinite(value)):
                raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")

    @property
    def alpha(self) -> float:
        """Low-pass gain per update, dt / (tau + dt)."""
        return self.dt_s / (self.tau_s + self.dt_s)

    def mapping(self, delta_mm: np.ndarray) -> np.ndarray:
        """v = clip(PWM_max (delta - delta_min) / (delta_max - delta_min), 0, PWM_max), unfiltered."""
        scale = (np.asarray(delta_mm, float) - self.delta_min_mm) / (self.delta_max_mm - self.delta_min_mm)
        return np.clip(self.pwm_max * scale, 0.0, float(self.pwm_max))

    @property
    def beta(self) -> float:
        """Update gain of the event term's recent level B, dt / (tau_event + dt)."""
        return self.dt_s / (self.transient_tau_s + self.dt_s)

    def event(self, total_mm: np.ndarray, level_mm: np.ndarray) -> np.ndarray:
        """r = clip((S - B) / (rise max(B, S_floor)), 0, 1) for summed deformations S and recent levels B."""
        rise = np.asarray(total_mm, float) - level_mm
        return np.clip(rise / (self.transient_rise * np.maximum(level_mm, self.transient_floor_mm)), 0.0, 1.0)


class HapticMapper:
    """Stateful per-hand mapping from pad peaks (mm) to filtered duties (module docstring)."""

    def __init__(self, config: HapticsConfig | None = None):
        self.config = config or HapticsConfig()
        self.reset()

    def reset(self) -> None:
        """Filter state back to 0 (motors off, no recent contact)."""
        self._u = np.zeros(N_FINGERS)
        self._level = np.zeros(N_FINGERS)
        self._last_total = np.zeros(N_FINGERS)

    @property
    def duty(self) -> np.ndarray:
        """The filtered duties u (3,), in [0, PWM_max]; a copy."""
        return self._u.copy()

    def update(self, peak_mm: np.ndarray, total_mm: np.ndarray | None = None) -> np.ndarray:
        """Advance one step with the pad peaks delta (3,) mm (NaN counts as no contact) and, where
        contact events are rendered, the pads' summed deformations S (3,) mm; returns u."""
        c = self.config
        delta = _per_finger(peak_mm, "pad peaks")
        v = c.mapping(np.nan_to_num(delta, nan=0.0, posinf=c.delta_max_mm, neginf=0.0))
        if c.transient_share > 0:
            if total_mm is None:
                raise ConfigError("contact events (transient_share > 0) need the pads' summed deformations; "
                                  "use update_from_tactile or pass total_mm")  # fmt: skip
            total = np.nan_to_num(_per_finger(total_mm, "summed deformations"), nan=0.0, posinf=0.0, neginf=0.0)
            self._level = self._level + c.beta * (self._last_total - self._level)
            self._last_total = total
            v = (1.0 - c.transient_share) * v + c.transient_share * c.pwm_max * c.event(total, self._level)
        self._u = self._u + c.alpha * (v - self._u)
        return self._u.copy()

    def update_from_tactile(self, tactile_mm: np.ndarray) -> np.ndarray:
        """Advance one step from the hand's three deformation maps (3, H, W) in mm."""
        maps = np.asarray(tactile_mm, dtype=float)
        if maps.ndim != 3 or maps.shape[0] != N_FINGERS:
            raise ConfigError(f"haptics expects tactile maps of shape (3, H, W), got {maps.shape}")
        flat = maps.reshape(N_FINGERS, -1)
        return self.update(flat.max(axis=1), np.clip(flat, 0.0, None).sum(axis=1))

    @staticmethod
    def to_bytes(duty: np.ndarray) -> np.ndarray:
        """Duties rounded to uint8 for the wire."""
        return np.clip(np.rint(duty), 0, 255).astype(np.uint8)


def duties_for(tactile_mm: np.ndarray, config: HapticsConfig) -> np.ndarray:
    """The duties (T, 3) a fresh mapper sends for a sequence of one hand's deformation maps (T, 3, H, W)."""
    mapper = HapticMapper(config)
    return np.array([mapper.update_from_tactile(maps) for maps in np.asarray(tactile_mm)]).reshape(-1, N_FINGERS)


def _per_finger(values: np.ndarray, what: str) -> np.ndarray:
    x = np.asarray(values, dtype=float)
    if x.shape != (N_FINGERS,):
        raise ConfigError(f"haptics expects 3 {what} (thumb, index, middle), got shape {x.shape}")
    return x
