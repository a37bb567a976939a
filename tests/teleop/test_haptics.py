"""Haptic mapping: deformation -> PWM duty, clipping, first-order low-pass."""

from __future__ import annotations

import numpy as np
import pytest

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.haptics import HapticMapper, HapticsConfig, duties_for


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


def test_contact_events_take_their_share_of_the_duty_on_a_rise_of_the_pad_map():
    s = 0.3
    c = HapticsConfig(tau_s=0.0, transient_share=s, transient_tau_s=0.45, transient_rise=0.5, transient_floor_mm=5.0, dt_s=0.05)
    assert c.beta == pytest.approx(0.1)
    mapper = HapticMapper(c)
    held, peak = np.array([100.0, 40.0, 0.0]), np.array([2.0, 0.8, 0.0])
    for _ in range(200):  # a steady grip: the level catches up, no event; (1 - s) of the paper's duty
        duty = mapper.update(peak, held)
    np.testing.assert_allclose(duty, (1 - s) * c.mapping(peak), atol=1e-6)
    # the held object lands: the thumb's map rises 50% over its level, the index's 25%
    landed = held * np.array([1.5, 1.25, 1.0])
    duty = mapper.update(peak, landed)
    np.testing.assert_allclose(duty - (1 - s) * c.mapping(peak), [s * 255.0, s * 255.0 * 0.5, 0.0], atol=1e-3)
    # and fades as the level follows: B - S shrinks by (1 - beta) each step
    later = [mapper.update(peak, landed)[0] - (1 - s) * 255.0 for _ in range(30)]
    assert later[0] < s * 255.0 and np.all(np.diff(later) <= 1e-9) and later[-1] < 0.05 * s * 255.0
    # from no contact a touch counts against the floor
    mapper.reset()
    np.testing.assert_allclose(mapper.update(np.zeros(3), np.array([1.25, 0.0, 0.0])), [s * 255.0 * 0.5, 0.0, 0.0])


def test_without_a_share_the_pad_maps_sum_changes_nothing():
    paper, events = HapticMapper(HapticsConfig()), HapticMapper(HapticsConfig(transient_share=0.3))
    rng = np.random.default_rng(1)
    maps = rng.uniform(0.0, 2.0, (50, 3, 16, 16)) * (rng.uniform(size=(50, 3, 1, 1)) > 0.3)
    plain = np.array([paper.update(m.reshape(3, -1).max(1)) for m in maps])
    np.testing.assert_allclose(duties_for(maps, HapticsConfig()), plain)
    rendered = duties_for(maps, HapticsConfig(transient_share=0.3))
    assert np.all(rendered <= 255.0) and np.all(rendered >= 0.0) and not np.allclose(rendered, plain)
    with pytest.raises(ConfigError, match="summed deformations"):
        events.update(np.ones(3))


@pytest.mark.parametrize("kwargs", [{"transient_share": 1.0}, {"transient_share": -0.1}, {"transient_tau_s": 0.0},
                                    {"transient_rise": float("nan")}, {"transient_floor_mm": -1.0}])  # fmt: skip
def test_bad_event_settings(kwargs):
    with pytest.raises(ConfigError):
        HapticsConfig(**kwargs)
