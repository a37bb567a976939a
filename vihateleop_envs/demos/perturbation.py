"""Perturbed execution: demonstrations that show the way back (DART, Laskey et al., CoRL 2017).

A policy cloned from demonstrations drifts off the states its demonstrator visited, and nothing
in the data says how to come back. DART injects noise into what the robot executes while the
recording keeps what the demonstrator commanded: the robot is pushed off the path, the
demonstrator keeps commanding the path (correcting by what it sees), and the recorded labels
lead back to it from states a little off it, the states a cloned policy reaches.

`ArmPerturbation` adds to each arm's joint targets (never the hand's: a jolt of the fingers drops
the object instead of teaching a recovery) an Ornstein-Uhlenbeck process of stationary standard
deviation `sigma_rad` and correlation time `tau_s`, zero at the episode start, per control step
of `dt` seconds:

    x[k+1] = a x[k] + sigma sqrt(1 - a^2) eps[k],    a = exp(-dt / tau),    eps[k] ~ N(0, I)

so that Var x[k] = sigma^2 (1 - a^(2k)) approaches sigma^2, and neighbouring steps are
correlated by a (white noise at 20 Hz would be filtered away by the arm's position control;
`tau_s` of about half a second moves the hand by millimetres, the scale of a placing error).
The noise is drawn from its own stream, seeded by the episode seed, so the operator's own draws
are those of the unperturbed episode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vihateleop_envs.errors import ConfigError

ARM_JOINTS = 7
STREAM = 0x0DA27
"""Mixed into the episode seed: the noise's generator is not the operator's."""


@dataclass(frozen=True)
class PerturbationConfig:
    """Arm joint-target noise of a collection (module docstring).

    Attributes:
        sigma_rad: stationary standard deviation per arm joint, rad (0 turns it off).
        tau_s: correlation time, s.
    """

    sigma_rad: float
    tau_s: float = 0.5

    def __post_init__(self) -> None:
        if not (np.isfinite(self.sigma_rad) and self.sigma_rad >= 0):
            raise ConfigError(f"perturbation sigma_rad must be finite and >= 0, got {self.sigma_rad}")
        if not (np.isfinite(self.tau_s) and self.tau_s > 0):
            raise ConfigError(f"perturbation tau_s must be finite and > 0, got {self.tau_s}")


class ArmPerturbation:
    """Adds the noise to the arm joints of an action laid out as [arm (7), hand (n)] per side."""

    def __init__(self, config: PerturbationConfig, dt_s: float, joints_per_side: list[int] | tuple[int, ...], seed: int):
        self.config = config
        self.decay = float(np.exp(-dt_s / config.tau_s))
        self._arm = np.concatenate([start + np.arange(ARM_JOINTS) for start in np.cumsum([0, *joints_per_side[:-1]])])
        self._dim = int(sum(joints_per_side))
        self._rng = np.random.default_rng([int(seed), STREAM])
        self.offset_rad = np.zeros(len(self._arm))
        """The noise added at the latest step, per arm joint (right arm first)."""

    def __call__(self, action: np.ndarray) -> np.ndarray:
        """The action to execute: `action` with the next noise sample added to its arm joints."""
        action = np.asarray(action, float)
        if action.shape != (self._dim,):
            raise ConfigError(f"perturbation expects actions of {self._dim} joints, got shape {action.shape}")
        innovation = self.config.sigma_rad * np.sqrt(1.0 - self.decay**2) * self._rng.standard_normal(len(self._arm))
        self.offset_rad = self.decay * self.offset_rad + innovation
        executed = action.copy()
        executed[self._arm] += self.offset_rad
        return executed
