"""Haptic mapping: deformation -> PWM duty, clipping, first-order low-pass."""

from __future__ import annotations

import numpy as np
import pytest

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.haptics import HapticMapper, HapticsConfig


def test_mapping_is_the_papers_linear_ramp_clipped():
    c = HapticsConfig(pwm_max=200, delta_min_mm=0.2, delta_max_mm=1.2)
    delta = np.array([0.0, 0.2, 0.45, 0.7, 1.2, 2.0, -1.0])
    np.testing.assert_allclose(c.mapping(delta), [0.0, 0.0, 50.0, 100.0, 200.0, 200.0, 0.0])


def test_low_pass_step_response():
    c = HapticsConfig(pwm_max=255, delta_min_mm=0.0, delta_max_mm=1.0, tau_s=0.15, dt_s=0.05)
    mapper = HapticMapper(c)
    alpha = 0.05 / 0.2
    out = [mapper.update(np.array([1.0, 0.5, 0.0]))[0] for _ in range(30)]
    expected = 255.0 * (1 - (1 - alpha) ** np.arange(1, 31))
    np.testing.assert_allclose(out, expected)
    assert out[-1] == pytest.approx(255.0, rel=1e-3)  # unity DC gain
    np.testing.assert_allclose(mapper.duty[1:], [127.5 * (1 - (1 - alpha) ** 30), 0.0])
    # release: decays with the same constant, never below 0
    decay = [mapper.update(np.zeros(3))[0] for _ in range(5)]
    np.testing.assert_allclose(decay, out[-1] * (1 - alpha) ** np.arange(1, 6))
    mapper.reset()
    np.testing.assert_array_equal(mapper.duty, 0.0)


def test_filter_can_be_disabled_and_output_stays_in_range():
    mapper = HapticMapper(HapticsConfig(tau_s=0.0))
    rng = np.random.default_rng(0)
    for _ in range(50):
        delta = rng.uniform(-1.0, 4.0, 3)
        duty = mapper.update(delta)
        np.testing.assert_allclose(duty, mapper.config.mapping(delta))
        assert np.all((duty >= 0) & (duty <= 255))
    np.testing.assert_array_equal(HapticMapper.to_bytes(np.array([-3.0, 127.6, 300.0])), [0, 128, 255])


def test_tactile_maps_feed_the_per_finger_peaks():
    mapper = HapticMapper(HapticsConfig(tau_s=0.0, delta_min_mm=0.0, delta_max_mm=2.0))
    maps = np.zeros((3, 16, 16))
    maps[0, 3, 4] = 1.0
    maps[2, 10, 10] = 2.5
    np.testing.assert_allclose(mapper.update_from_tactile(maps), [127.5, 0.0, 255.0])
    np.testing.assert_allclose(mapper.update(np.array([np.nan, 0.5, 1.0])), [0.0, 63.75, 127.5])
    with pytest.raises(ConfigError):
        mapper.update_from_tactile(np.zeros((6, 16, 16)))


@pytest.mark.parametrize("kwargs", [{"pwm_max": 0}, {"pwm_max": 300}, {"delta_min_mm": 1.0, "delta_max_mm": 0.5}, {"tau_s": -1.0}, {"dt_s": 0.0}])
def test_bad_configuration(kwargs):
    with pytest.raises(ConfigError):
        HapticsConfig(**kwargs)
