"""Perturbed execution (DART): the noise process has the stated size and correlation, touches
only the arm joints and is seeded (the collection through the teleop stack is tested in
test_operators_collect.py)."""

from __future__ import annotations

import numpy as np
import pytest

from vihateleop_envs.demos.perturbation import ArmPerturbation, PerturbationConfig
from vihateleop_envs.errors import ConfigError

DT_S = 0.05


def test_the_noise_has_its_stationary_size_and_correlation_and_spares_the_hands():
    config = PerturbationConfig(sigma_rad=0.01, tau_s=0.5)
    perturb = ArmPerturbation(config, DT_S, [23, 23], seed=3)
    action = np.linspace(-1.0, 1.0, 46)
    offsets = np.array([perturb(action) - action for _ in range(40_000)])
    arm = np.r_[0:7, 23:30]
    hand = np.setdiff1d(np.arange(46), arm)
    assert np.all(offsets[:, hand] == 0.0)
    x = offsets[2000:, arm]  # past the start-up (Var = sigma^2 (1 - a^2k))
    np.testing.assert_allclose(x.std(0), 0.01, rtol=0.1)
    a = np.exp(-DT_S / 0.5)
    lag1 = [np.corrcoef(x[:-1, j], x[1:, j])[0, 1] for j in range(x.shape[1])]
    np.testing.assert_allclose(lag1, a, atol=0.01)
    # it starts at zero: the first step's offset is one innovation, sigma sqrt(1 - a^2)
    first = ArmPerturbation(config, DT_S, [23], seed=3)(np.zeros(23))[:7]
    assert np.abs(first).max() < 4 * 0.01 * np.sqrt(1 - a**2)


def test_the_noise_is_seeded():
    config = PerturbationConfig(0.003)
    runs = [[ArmPerturbation(config, DT_S, [23], seed=s)(np.zeros(23)) for _ in range(5)] for s in (0, 0, 1)]
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.allclose(runs[0], runs[2])


def test_bad_settings_are_named():
    with pytest.raises(ConfigError, match="sigma_rad must be finite and >= 0"):
        PerturbationConfig(-0.001)
    with pytest.raises(ConfigError, match="tau_s must be finite and > 0"):
        PerturbationConfig(0.003, tau_s=0.0)
    with pytest.raises(ConfigError, match="actions of 23 joints"):
        ArmPerturbation(PerturbationConfig(0.003), DT_S, [23], seed=0)(np.zeros(46))
