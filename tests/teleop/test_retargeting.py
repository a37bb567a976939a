"""Retargeting pieces: schedules, the objective and its gradient, the solvers, robustness."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.retargeting import VECTOR_NAMES, Retargeter, RetargetingConfig


# ----------------------------------------------------------------------------- schedules
def test_schedules_are_the_papers_ramps_clamped():
    c = RetargetingConfig()
    d = np.array([0.010, 0.030, 0.040, 0.050, 0.070])
    np.testing.assert_allclose(c.eta_m(d), [1e-4, 1e-4, (1e-4 + 0.05) / 2, 0.05, 0.05])
    np.testing.assert_allclose(c.weight(d), [200.0, 200.0, 100.5, 1.0, 1.0])
    # unclamped, the printed formulas go negative outside the band
    assert c.eta_min_m + (0.010 - c.d0_m) / (c.d_max_m - c.d0_m) * (c.eta_max - c.eta_min_m) == pytest.approx(-0.0498)
    assert c.w_min + (c.d_max_m - 0.070) / (c.d_max_m - c.d_min_m) * (c.w_max - c.w_min) == pytest.approx(-198.0)
    rho, w, p = c.schedules(d)
    np.testing.assert_allclose(rho, [1e-4, 1e-4, (1e-4 + 0.05) / 2, 0.05, 0.07])
    np.testing.assert_allclose(p, [200.0, 200.0, 200.0 * 0.5**2, 0.0, 0.0])


def test_smooth_schedules_are_continuous_and_hard_ones_jump():
    step_m = 1e-6
    d = np.arange(0.0, 0.08, step_m)
    rho, w, p = RetargetingConfig().schedules(d)
    # Lipschitz with the ramps' slopes: eta 49.9 mm / 20 mm, w 199 / 20 mm, p 2 w_p sigma / 20 mm
    assert np.abs(np.diff(rho)).max() <= 1.01 * (0.0499 / 0.02) * step_m
    assert np.abs(np.diff(w)).max() <= 1.01 * (199.0 / 0.02) * step_m
    assert np.abs(np.diff(p)).max() <= 1.01 * (2 * 200.0 / 0.02) * step_m
    assert np.all(rho > 0) and np.all((w >= 1.0) & (w <= 200.0)) and np.all((p >= 0) & (p <= 200.0))
    far = d >= 0.05  # above d_max nothing is projected: the target is the scaled human distance
    np.testing.assert_allclose(rho[far], d[far])
    hard_rho, hard_w, hard_p = RetargetingConfig(schedule="hard").schedules(d)
    assert np.abs(np.diff(hard_rho)).max() > 0.029
    assert np.abs(np.diff(hard_w)).max() == pytest.approx(199.0)
    assert np.abs(np.diff(hard_p)).max() == pytest.approx(200.0)


def test_parallelism_can_be_switched_off():
    _, _, p = RetargetingConfig(parallel=False).schedules(np.array([0.01, 0.04]))
    np.testing.assert_array_equal(p, 0.0)


@pytest.mark.parametrize(
    "field, value",
    [("scale", 0.0), ("d_max_m", 0.02), ("w_max", 0.5), ("schedule", "soft"), ("solver", "newton"),
     ("max_iterations", 0), ("regularisation", -1.0), ("eta_max_m", 1e-5), ("rest_posture_rad", (0.0,) * 3)],
)  # fmt: skip
def test_config_rejects_bad_values(field, value):
    with pytest.raises(ConfigError, match=field.split("_m")[0] if field != "eta_max_m" else "eta"):
        RetargetingConfig(**{field: value})


# ----------------------------------------------------------------------------- objective
def _pinch_targets(retargeter: Retargeter, human_mano: np.ndarray, d_band: bool):
    d = np.linalg.norm(human_mano[:, 8] - human_mano[:, 4], axis=1)
    index = int(np.flatnonzero((d > 0.03) & (d < 0.05))[0] if d_band else np.argmin(d))
    return retargeter.targets(human_mano[index])


@pytest.mark.parametrize("regime", ["pinch", "band"])
def test_gradient_matches_finite_differences(right_hand, human_mano, regime):
    """Huber (both branches), regulariser and parallelism gradients against central differences."""
    retargeter = Retargeter(right_hand, RetargetingConfig(huber_delta_m=0.01))
    targets = _pinch_targets(retargeter, human_mano, d_band=regime == "band")
    assert targets.parallel_active
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = rng.uniform(right_hand.q_low, right_hand.q_high) * 0.7
        q_prev = q + rng.normal(0, 0.2, 16)
        value, grad = retargeter.objective(q, targets, q_prev)
        eps = 1e-6
        fd = np.array([(retargeter.objective(q + eps * e, targets, q_prev)[0] - retargeter.objective(q - eps * e, targets, q_prev)[0]) / (2 * eps)
                       for e in np.eye(16)])  # fmt: skip
        np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-9 * max(1.0, np.abs(fd).max()))
        assert value > 0


def test_regulariser_is_part_of_the_objective_value(right_hand, human_mano):
    base = Retargeter(right_hand, RetargetingConfig(regularisation=0.0))
    reg = Retargeter(right_hand, RetargetingConfig(regularisation=0.05))
    targets = base.targets(human_mano[100])
    q = np.full(16, 0.3)
    q_prev = np.zeros(16)
    v0, g0 = base.objective(q, targets, q_prev)
    v1, g1 = reg.objective(q, targets, q_prev)
    assert v1 - v0 == pytest.approx(0.05 * np.sum((q - q_prev) ** 2))
    np.testing.assert_allclose(g1 - g0, 2 * 0.05 * (q - q_prev), atol=1e-12)


def test_targets_scale_the_human_vectors(right_hand, human_mano):
    retargeter = Retargeter(right_hand)
    kp = human_mano[0]
    targets = retargeter.targets(kp)
    d = np.linalg.norm(kp[[8, 12, 16]] - kp[4], axis=1)
    assert np.all(d > 0.05)  # an open hand: nothing projected
    lengths = np.linalg.norm(targets.targets_m, axis=1)
    human = np.linalg.norm(kp[[8, 12, 16, 12, 16, 16, 4, 8, 12, 16]] - kp[[4, 4, 4, 8, 8, 12, 0, 0, 0, 0]], axis=1)
    np.testing.assert_allclose(lengths, 1.6 * human)
    np.testing.assert_array_equal(targets.weights, 1.0)
    assert len(VECTOR_NAMES) == 10


# ----------------------------------------------------------------------------- solvers
def test_lm_and_lbfgsb_reach_the_same_optimum(right_hand, human_mano):
    for frame in (0, 255, 400):
        results = {}
        for solver in ("lm", "lbfgsb"):
            retargeter = Retargeter(right_hand, RetargetingConfig(solver=solver, max_iterations=200))
            results[solver] = retargeter.retarget(human_mano[frame])
        assert results["lm"].success and results["lbfgsb"].success
        assert results["lm"].cost <= results["lbfgsb"].cost * (1 + 1e-3) + 1e-9, frame
        assert results["lm"].iterations <= results["lbfgsb"].iterations


def test_warm_start_and_reset(right_hand, human_mano):
    retargeter = Retargeter(right_hand)
    first = retargeter.retarget(human_mano[255])
    np.testing.assert_array_equal(retargeter.previous, first.q)
    # the same frame again and again: each solve starts at (and is pulled towards) the last one,
    # so the posture creeps towards the unregularised optimum by shrinking steps
    changes = []
    q = first.q
    for _ in range(40):
        q_next = retargeter.retarget(human_mano[255]).q
        changes.append(np.abs(q_next - q).max())
        q = q_next
    assert changes[-1] < 0.1 * changes[0]
    assert all(b <= a for a, b in zip(changes[:10], changes[1:11]))
    retargeter.reset()
    np.testing.assert_array_equal(retargeter.previous, np.zeros(16))
    retargeter.reset(np.full(16, 10.0))
    np.testing.assert_array_equal(retargeter.previous, right_hand.q_high)


@pytest.mark.parametrize("bad", ["nan", "shape", "coincident"])
def test_bad_frames_hold_the_previous_posture(right_hand, human_mano, bad):
    retargeter = Retargeter(right_hand)
    good = retargeter.retarget(human_mano[300])
    kp = human_mano[301].copy()
    if bad == "nan":
        kp[8] = np.nan
    elif bad == "shape":
        kp = kp[:20]
    else:
        kp[:] = 0.0
    result = retargeter.retarget(kp)
    assert not result.success
    np.testing.assert_array_equal(result.q, good.q)
    np.testing.assert_array_equal(retargeter.previous, good.q)


class _FailingRetargeter(Retargeter):
    """Fault injection: the objective raises something other than RuntimeError."""

    def _evaluate(self, q, targets, q_prev, hessian):
        raise ValueError("injected failure")


@pytest.mark.parametrize("solver", ["lm", "lbfgsb"])
def test_any_solver_exception_holds_the_previous_posture(right_hand, human_mano, solver):
    retargeter = _FailingRetargeter(right_hand, RetargetingConfig(solver=solver))
    retargeter.reset(np.full(16, 0.2))
    result = retargeter.retarget(human_mano[10])
    assert not result.success and "ValueError" in result.message
    np.testing.assert_array_equal(result.q, np.full(16, 0.2))


def test_hard_schedule_is_selectable(right_hand, human_mano):
    d = np.linalg.norm(human_mano[:, 8] - human_mano[:, 4], axis=1)
    frame = human_mano[int(np.argmin(np.abs(d - 0.035)))]
    smooth = Retargeter(right_hand).targets(frame)
    hard = Retargeter(right_hand, replace(RetargetingConfig(), schedule="hard")).targets(frame)
    assert hard.weights[0] == 1.0 and smooth.weights[0] > 50.0
    # 35 mm: smooth eta = 12.8 mm, hard still the full distance (x 1.6 both)
    assert np.linalg.norm(hard.targets_m[0]) > 2.5 * np.linalg.norm(smooth.targets_m[0])
