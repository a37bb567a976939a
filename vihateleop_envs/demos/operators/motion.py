"""Human-like motion: minimum-jerk profiles, Fitts-law durations, tremor and tracking noise.

Minimum jerk (Flash and Hogan 1985): a point-to-point reach from x0 to x1 in time T follows

    x(t) = x0 + (x1 - x0) s(tau),   s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5,   tau = t / T,

zero velocity and acceleration at both ends, peak speed 1.875 |x1 - x0| / T at mid-time.
Rotations use the same profile on the geodesic (slerp).

Durations follow Fitts' law, T = a + b log2(1 + D / W): D the distance, W the precision the
reach needs (the target's tolerance), a the reaction / start-up term and b the information
rate; a per-operator speed factor scales T, and a speed cap keeps the peak speed below what the
operator allows for the phase (carrying, descending).

Noise (all metres / radians, one sample per control step, reproducible from one
`numpy.random.Generator`):
- `Tremor`: physiological tremor, a sum of sinusoids at 8-12 Hz with random phases (sampled at
  20 Hz it aliases, as it would in a 20 Hz tracker stream);
- `OrnsteinUhlenbeck`: a first-order Gauss-Markov process (stationary std `sigma`, correlation
  time `tau_s`), for slow postural drift and for the temporally correlated jitter of a smoothed
  hand tracker;
- white tracking noise (drawn directly from the generator by the caller).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.frames import mat_to_quat, quat_to_mat

Steps = Iterator[None]
"""An operator's script or movement: a generator advanced once per control step."""


def min_jerk(tau: float | np.ndarray) -> float | np.ndarray:
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 for tau clipped to [0, 1]."""
    t = np.clip(tau, 0.0, 1.0)
    return t**3 * (10.0 - 15.0 * t + 6.0 * t**2)


def fitts_duration_s(distance_m: float, width_m: float, a_s: float, b_s: float, speed_factor: float = 1.0,
                     max_speed_m_s: float | None = None) -> float:  # fmt: skip
    """T = speed_factor (a + b log2(1 + D / W)), lengthened so that the min-jerk peak speed
    1.875 D / T stays below `max_speed_m_s`."""
    if width_m <= 0 or a_s < 0 or b_s < 0 or speed_factor <= 0:
        raise ConfigError(f"fitts_duration_s needs width_m > 0, a_s, b_s >= 0, speed_factor > 0; got {width_m}, {a_s}, {b_s}, {speed_factor}")
    duration = speed_factor * (a_s + b_s * np.log2(1.0 + max(distance_m, 0.0) / width_m))
    if max_speed_m_s is not None and max_speed_m_s > 0:
        duration = max(duration, 1.875 * distance_m / max_speed_m_s)
    return float(duration)


def slerp(R0: np.ndarray, R1: np.ndarray, s: float) -> np.ndarray:
    """Rotation a fraction `s` of the way from R0 to R1 along the geodesic."""
    q0, q1 = mat_to_quat(R0), mat_to_quat(R1)
    dot = float(q0 @ q1)
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + s * (q1 - q0)
    else:
        theta = np.arccos(np.clip(dot, -1.0, 1.0))
        q = (np.sin((1 - s) * theta) * q0 + np.sin(s * theta) * q1) / np.sin(theta)
    return quat_to_mat(q / np.linalg.norm(q))


def rotvec_to_mat(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrix of an axis-angle vector (rad)."""
    v = np.asarray(rotvec, float)
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.eye(3)
    k = v / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


class Tremor:
    """Physiological tremor: per axis, the sum of `n_components` sinusoids at frequencies drawn
    uniformly in `band_hz`, random phases, scaled so that the stationary RMS per axis is `rms`.

    Args:
        rng: the random source (frequencies and phases are drawn once, here).
        rms: RMS amplitude per axis (m or rad).
        dims: number of axes.
    """

    def __init__(self, rng: np.random.Generator, rms: float, dims: int = 3, band_hz: tuple[float, float] = (8.0, 12.0),
                 n_components: int = 3):  # fmt: skip
        if rms < 0:
            raise ConfigError(f"tremor rms must be >= 0, got {rms}")
        self.freq_hz = rng.uniform(*band_hz, size=(n_components, dims))
        self.phase = rng.uniform(0.0, 2 * np.pi, size=(n_components, dims))
        self.amplitude = rms * np.sqrt(2.0 / n_components)

    def sample(self, t_s: float) -> np.ndarray:
        return self.amplitude * np.sin(2 * np.pi * self.freq_hz * t_s + self.phase).sum(axis=0)


class OrnsteinUhlenbeck:
    """x[k+1] = phi x[k] + sigma sqrt(1 - phi^2) n[k], phi = exp(-dt / tau): stationary std sigma,
    correlation time tau; starts from a stationary draw."""

    def __init__(self, rng: np.random.Generator, sigma: float, tau_s: float, dt_s: float, shape=(3,)):
        if sigma < 0 or tau_s <= 0 or dt_s <= 0:
            raise ConfigError(f"OrnsteinUhlenbeck needs sigma >= 0, tau_s > 0, dt_s > 0; got {sigma}, {tau_s}, {dt_s}")
        self._rng = rng
        self.sigma = float(sigma)
        self.phi = float(np.exp(-dt_s / tau_s))
        self.value = sigma * rng.standard_normal(shape)

    def step(self) -> np.ndarray:
        innovation = self.sigma * np.sqrt(1.0 - self.phi**2) * self._rng.standard_normal(self.value.shape)
        self.value = self.phi * self.value + innovation
        return self.value.copy()
