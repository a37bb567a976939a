"""DexPilot-style hand retargeting to the 16 LEAP joints, with smooth schedules and parallelism.

Given the operator's 21 keypoints in the hand frame H (`keypoints.py`), find LEAP joints q by

    minimise_q  f(q) = sum_i w_i H_delta(|r_i(q) - t_i|)
                       + lambda |q - q_prev|^2
                       + sum_{j in (if, mf, rf)} p_j l^2 (n_th(q) . n_j(q) + 1)^2
    subject to  q_low <= q <= q_high,

where, with points (wrist, th, if, mf, rf) of `hand_model.py` in the palm frame (metres):
- r_i(q) = x_b(q) - x_a(q): ten robot vectors: thumb to each finger (3), finger to finger
  (index-middle, index-ring, middle-ring) and wrist to each of the four tips (4);
- v_i: the same ten human vectors (keypoints 0, 4, 8, 12, 16) rotated into the palm frame
  (`R_PALM_HAND`); d_j = |v_i| of the thumb-finger vectors is the pinch distance (human, m);
- t_i = s rho_i v_i / |v_i|, s the scale factor (1.6 for LEAP); rho_i = |v_i| except for the
  thumb-finger vectors, where rho = rho(d_j) below, the DexPilot projection;
- H_delta the Huber function, x^2 / 2 for x <= delta, delta (x - delta / 2) beyond;
- w_i = 1 except for the thumb-finger vectors, where w_i = w(d_j);
- lambda |q - q_prev|^2 the joint-motion regulariser (q_prev the previous solution), counted in
  the objective value and its gradient alike;
- n_th, n_j the outward fingertip normals (pads; ring: its fingertip face) and p_j the
  parallelism weight; l (`parallel_length_m`) converts the dimensionless alignment error into the
  objective's units (m^2): one l of fingertip error costs as much as perpendicular normals.

Schedules (`schedule="smooth"`, the paper's section III made continuous), all distances human-side:

    eta(d)   = clip(eta_min + (d - d0) / (d_max - d0) (eta_max - eta_min), eta_min, eta_max)
    w(d)     = clip(w_min + (d_max - d) / (d_max - d_min) (w_max - w_min), w_min, w_max)
    rho(d)   = eta(d) if d < d_max else d
    p(d)     = w_p sigma(d)^2,   sigma(d) = (w(d) - w_min) / (w_max - w_min) in [0, 1]

with d_min = d0 = 30 mm, d_max = 50 mm, eta_min = 0.1 mm, eta_max = d_max, w_min = 1,
w_max = w_p = 200. The printed ramps go negative outside 30-50 mm (eta(10 mm) = -49.8 mm,
w(70 mm) = -198), hence the clips. eta is a human-side distance, scaled by s like every target,
so rho is continuous at d_max (eta(d_max) = d_max); w and p are continuous everywhere: no target
or weight jumps, hence no snapping. The parallelism weight is ramped with w(d) (0 at d_max, w_p
at d_min) instead of being switched on at d_max; it follows sigma squared so that it also enters
the band with zero slope: with sigma itself, the alignment term (about 1 for an open hand)
took over within a millimetre of d_max and swung the thumb by up to 0.2 rad per millimetre of
operator motion (measured on the recorded human frames). `schedule="hard"` is DexPilot's
thresholding at d_min, kept for comparison: rho = eta_min, w = w_max, p = w_p when d < d_min,
else rho = d, w = w_min, p = 0.

Solver
------
`solver="lm"` (default): projected Levenberg-Marquardt on the Gauss-Newton matrix of f (Huber by
iteratively reweighted least squares, exact for the regulariser and the squared alignment
residuals), joints at a bound with an outward gradient held, steps clipped to the limits,
accepted only when f decreases. `solver="lbfgsb"`: scipy's L-BFGS-B on the same f and gradient.
Both warm-start from the previous solution and use the analytic gradient (positions from
`mj_jacSite`, normals dn/dq = omega x n); they reach the same optimum, LM in 5-7 iterations
where L-BFGS-B needs 15-20 (`benchmarks/bench_teleop.py`). Internally the objective is
multiplied by 1e4 m^-2 (a 1 cm error then costs ~1) so the solvers' tolerances mean something.

Faults of the public implementation avoided here: the regulariser is part of the objective
value (not only its gradient); every solver exception and any non-finite result are caught and
answered by holding the previous solution (reported in the result, never raised into the
control loop); the schedules are stateless functions of the current frame, and `reset()` clears
the warm start, so no state leaks from one episode into the next.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.optimize import minimize

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.errors import TeleopInputError
from vihateleop_envs.teleop.hand_model import LeapHandModel
from vihateleop_envs.teleop.keypoints import R_PALM_HAND, validate_keypoints

logger = logging.getLogger(__name__)

Schedule = Literal["smooth", "hard"]
Solver = Literal["lm", "lbfgsb"]

# Points: 0 wrist, 1 th, 2 if, 3 mf, 4 rf (hand_model.POINTS); their human keypoints:
_HUMAN_INDEX = np.array([0, 4, 8, 12, 16])
_ORIGIN = np.array([1, 1, 1, 2, 2, 3, 0, 0, 0, 0])
_TASK = np.array([2, 3, 4, 3, 4, 4, 1, 2, 3, 4])
VECTOR_NAMES: tuple[str, ...] = (
    "th-if", "th-mf", "th-rf", "if-mf", "if-rf", "mf-rf", "wrist-th", "wrist-if", "wrist-mf", "wrist-rf",
)  # fmt: skip
N_VECTORS = len(VECTOR_NAMES)
_THUMB = slice(0, 3)
"""The thumb-finger vectors (index, middle, ring), which the schedules act on."""
_WRIST = slice(6, 10)
_COST_SCALE = 1e4
"""L-BFGS-B minimises f * 1e4 m^-2."""
_LM_GRAD_TOL = 1e-9
"""LM stops when every free gradient component is below this (m^2 / rad): 0.01 rad more would
change f by 1e-11 m^2."""
_LM_RETRIES = 8
_LM_STEP_TOL_RAD = 1e-4
"""LM also stops once no joint moved more than this in an iteration."""
# Selection matrix: r = A @ positions, so J_r = A @ J_positions in one product.
_A = np.zeros((N_VECTORS, 5))
_A[np.arange(N_VECTORS), _TASK] = 1.0
_A[np.arange(N_VECTORS), _ORIGIN] -= 1.0


@dataclass(frozen=True)
class RetargetingConfig:
    """Retargeting constants (paper section III; lengths human-side unless named robot).

    Attributes:
        scale: robot / human size ratio s applied to every target vector (1.6 for LEAP).
        d_min_m: distance below which the projection is complete and w = w_max.
        d0_m: distance at which eta reaches eta_min (the paper uses d0 = d_min).
        d_max_m: distance above which nothing is projected (w = w_min, rho = d).
        eta_min_m: projected thumb-finger distance in a pinch.
        eta_max_m: eta at d_max; None means d_max (the paper's choice, continuous there).
        w_min, w_max: thumb-finger vector weights far from / in a pinch.
        parallel: the fingertip parallelism term on or off (per task).
        parallel_weight: w_p, the parallelism weight in a pinch.
        parallel_length_m: l, the length that makes the dimensionless alignment term
            commensurate with the vector terms (m).
        huber_delta_m: Huber threshold delta (robot side, m).
        regularisation: lambda, weight of |q - q_prev|^2 (m^2 / rad^2).
        schedule: "smooth" (paper) or "hard" (DexPilot's thresholding at d_min).
        max_iterations: solver iteration cap per frame.
        solver: "lm" (projected Levenberg-Marquardt on the Gauss-Newton matrix, the fast default)
            or "lbfgsb" (scipy's L-BFGS-B); both minimise the same f.
        rest_posture_rad: the warm start after `reset()`; None is the open, flat hand (q = 0).
    """

    scale: float = 1.6
    d_min_m: float = 0.03
    d0_m: float = 0.03
    d_max_m: float = 0.05
    eta_min_m: float = 1e-4
    eta_max_m: float | None = None
    w_min: float = 1.0
    w_max: float = 200.0
    parallel: bool = True
    parallel_weight: float = 200.0
    parallel_length_m: float = 0.02
    huber_delta_m: float = 0.02
    regularisation: float = 1e-2
    schedule: Schedule = "smooth"
    max_iterations: int = 60
    solver: Solver = "lm"
    rest_posture_rad: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        for name in ("scale", "d_min_m", "d0_m", "d_max_m", "eta_min_m", "w_min", "huber_delta_m", "parallel_length_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ConfigError(f"retargeting {name} must be a finite number > 0, got {value!r}")
        for name in ("parallel_weight", "regularisation"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise ConfigError(f"retargeting {name} must be a finite number >= 0, got {value!r}")
        if not (self.d_min_m < self.d_max_m and self.d0_m < self.d_max_m):
            raise ConfigError(
                f"retargeting needs d_min_m < d_max_m and d0_m < d_max_m, got d_min_m={self.d_min_m}, "
                f"d0_m={self.d0_m}, d_max_m={self.d_max_m}"
            )
        if not self.eta_min_m < self.eta_max:
            raise ConfigError(f"retargeting eta_min_m ({self.eta_min_m}) must be < eta_max_m ({self.eta_max})")
        if not self.w_min < self.w_max:
            raise ConfigError(f"retargeting w_min ({self.w_min}) must be < w_max ({self.w_max})")
        if self.schedule not in ("smooth", "hard"):
            raise ConfigError(f"retargeting schedule must be 'smooth' or 'hard', got {self.schedule!r}")
        if self.solver not in ("lm", "lbfgsb"):
            raise ConfigError(f"retargeting solver must be 'lm' or 'lbfgsb', got {self.solver!r}")
        if not isinstance(self.max_iterations, int) or self.max_iterations < 1:
            raise ConfigError(f"retargeting max_iterations must be an integer >= 1, got {self.max_iterations!r}")
        if self.rest_posture_rad is not None and len(self.rest_posture_rad) != 16:
            raise ConfigError(f"rest_posture_rad must hold 16 joint angles, got {len(self.rest_posture_rad)}")

    @property
    def eta_max(self) -> float:
        """eta_max in metres (d_max when `eta_max_m` is None)."""
        return self.d_max_m if self.eta_max_m is None else float(self.eta_max_m)

    def eta_m(self, d_m: np.ndarray) -> np.ndarray:
        """eta(d), clamped to [eta_min, eta_max] (m)."""
        d = np.asarray(d_m, dtype=float)
        ramp = self.eta_min_m + (d - self.d0_m) / (self.d_max_m - self.d0_m) * (self.eta_max - self.eta_min_m)
        return np.clip(ramp, self.eta_min_m, self.eta_max)

    def weight(self, d_m: np.ndarray) -> np.ndarray:
        """w(d), clamped to [w_min, w_max]."""
        d = np.asarray(d_m, dtype=float)
        ramp = self.w_min + (self.d_max_m - d) / (self.d_max_m - self.d_min_m) * (self.w_max - self.w_min)
        return np.clip(ramp, self.w_min, self.w_max)

    def schedules(self, d_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rho(d) m, w(d), p(d)) of the thumb-finger vectors, per the configured schedule."""
        d = np.asarray(d_m, dtype=float)
        if self.schedule == "hard":
            pinch = d < self.d_min_m
            rho = np.where(pinch, self.eta_min_m, d)
            w = np.where(pinch, self.w_max, self.w_min)
            p = np.where(pinch, self.parallel_weight, 0.0)
        else:
            rho = np.where(d < self.d_max_m, self.eta_m(d), d)
            w = self.weight(d)
            ramp = (w - self.w_min) / (self.w_max - self.w_min)
            p = self.parallel_weight * ramp**2
        if not self.parallel:
            p = np.zeros_like(d)
        return rho, w, p


@dataclass(frozen=True)
class RetargetTargets:
    """One frame's targets (palm frame, robot side)."""

    targets_m: np.ndarray
    """(10, 3) t_i in `VECTOR_NAMES` order."""
    weights: np.ndarray
    """(10,) w_i."""
    parallel_weights: np.ndarray
    """(3,) p_j for index, middle, ring."""
    pinch_distances_m: np.ndarray
    """(3,) human thumb-tip to index / middle / ring tip distances d_j."""

    @property
    def parallel_active(self) -> bool:
        """Whether any parallelism weight is non-zero this frame."""
        return bool(self.parallel_weights.max() > 0.0)


@dataclass(frozen=True)
class RetargetResult:
    """The outcome of one frame.

    Attributes:
        q: LEAP joint targets (16,), rad, within the limits (the previous ones when not `success`).
        success: the solver ran and returned a finite posture.
        cost: f(q) of the module docstring (m^2), nan when not `success`.
        iterations: solver iterations.
        solve_time_s: wall time of the call.
        message: the solver's message or why the previous posture was held.
        targets: the frame's targets and weights (None when the input was rejected).
    """

    q: np.ndarray
    success: bool
    cost: float
    iterations: int
    solve_time_s: float
    message: str
    targets: RetargetTargets | None


class Retargeter:
    """DexPilot retargeting with smooth schedules and fingertip parallelism (module docstring).

    Args:
        hand: the LEAP kinematics of the side to drive.
        config: constants; the defaults are the paper's.
    """

    def __init__(self, hand: LeapHandModel, config: RetargetingConfig | None = None):
        self.hand = hand
        self.config = config or RetargetingConfig()
        self._R_palm_hand = R_PALM_HAND[hand.side]
        self._bounds = list(zip(hand.q_low.tolist(), hand.q_high.tolist()))
        rest = self.config.rest_posture_rad
        self._q_rest = hand.clip(np.zeros(16) if rest is None else np.asarray(rest, float))
        self._q_prev = self._q_rest.copy()

    # ------------------------------------------------------------------ state
    def reset(self, q: np.ndarray | None = None) -> None:
        """Forget the previous solution: the next frame starts from `q` (default the rest posture)."""
        self._q_prev = self._q_rest.copy() if q is None else self.hand.clip(np.asarray(q, float))

    @property
    def previous(self) -> np.ndarray:
        """The last solution (the warm start of the next frame); a copy."""
        return self._q_prev.copy()

    # ------------------------------------------------------------------ pieces
    def targets(self, keypoints_H: np.ndarray) -> RetargetTargets:
        """Target vectors and weights of one frame of keypoints in the hand frame H.

        Raises:
            TeleopInputError: bad shape, non-finite values, or coincident fingertips.
        """
        kp = validate_keypoints(keypoints_H)
        points = kp[_HUMAN_INDEX] @ self._R_palm_hand.T
        v = _A @ points
        lengths = np.linalg.norm(v, axis=1)
        if np.any(lengths[3:] < 1e-6):
            raise TeleopInputError("degenerate hand keypoints: two fingertips (or a tip and the wrist) coincide")
        d = lengths[_THUMB].copy()
        rho, w_thumb, p = self.config.schedules(d)
        rho_all = lengths.copy()
        rho_all[_THUMB] = rho
        weights = np.ones(N_VECTORS)
        weights[_THUMB] = w_thumb
        unit = v / np.maximum(lengths, 1e-9)[:, None]
        return RetargetTargets(self.config.scale * rho_all[:, None] * unit, weights, p, d)

    def _evaluate(self, q: np.ndarray, targets: RetargetTargets, q_prev: np.ndarray, hessian: bool):
        """f(q), its gradient, and (optionally) the Gauss-Newton matrix of f (see `objective`)."""
        c = self.config
        kin = self.hand.kinematics(q)
        r = _A @ kin.positions_m
        J_r = (_A @ kin.jac_positions.reshape(5, -1)).reshape(3 * N_VECTORS, -1)
        e = r - targets.targets_m
        norm = np.sqrt(np.einsum("ij,ij->i", e, e))
        delta = c.huber_delta_m
        quad = norm <= delta
        huber = np.where(quad, 0.5 * norm**2, delta * (norm - 0.5 * delta))
        # dH/de = psi e with psi = 1 (quadratic part) or delta / |e| (linear part)
        psi_w = np.where(quad, 1.0, delta / np.maximum(norm, 1e-12)) * targets.weights
        value = float(targets.weights @ huber)
        grad = (psi_w[:, None] * e).reshape(-1) @ J_r
        dq = q - q_prev
        value += c.regularisation * float(dq @ dq)
        grad = grad + 2.0 * c.regularisation * dq
        gn = None
        if hessian:
            weighted = J_r * np.repeat(psi_w, 3)[:, None]
            gn = J_r.T @ weighted
            gn.flat[:: gn.shape[0] + 1] += 2.0 * c.regularisation
        p = targets.parallel_weights
        if targets.parallel_active:
            n, J_n = kin.normals, kin.jac_normals
            align = n[1:] @ n[0] + 1.0  # (3,) n_th . n_j + 1
            k = p * c.parallel_length_m**2
            value += float(k @ align**2)
            # d(n_th . n_j) = n_j^T J_n,th + n_th^T J_n,j
            d_align = n[1:] @ J_n[0] + np.einsum("i,jik->jk", n[0], J_n[1:])
            grad = grad + (2.0 * k * align) @ d_align
            if hessian:
                gn += (d_align.T * (2.0 * k)) @ d_align
        return value, grad, gn

    def objective(self, q: np.ndarray, targets: RetargetTargets, q_prev: np.ndarray) -> tuple[float, np.ndarray]:
        """f(q) (m^2) of the module docstring and its gradient df/dq (16,), m^2 / rad."""
        value, grad, _ = self._evaluate(q, targets, q_prev, hessian=False)
        return value, grad

    # ------------------------------------------------------------------ solve
    def retarget(self, keypoints_H: np.ndarray) -> RetargetResult:
        """Joint targets for one frame of keypoints in the hand frame H (21, 3), metres.

        Never raises on bad data: a rejected frame or a failed solve holds the previous
        solution and says why in the result.
        """
        start = time.perf_counter()
        q_prev = self._q_prev
        try:
            targets = self.targets(keypoints_H)
        except TeleopInputError as err:
            logger.warning("retargeting input rejected, holding the previous posture: %s", err)
            return RetargetResult(q_prev.copy(), False, float("nan"), 0, time.perf_counter() - start, str(err), None)
        try:
            if self.config.solver == "lm":
                q, cost, iterations, message = self._solve_lm(targets, q_prev)
            else:
                q, cost, iterations, message = self._solve_lbfgsb(targets, q_prev)
            ok = bool(np.all(np.isfinite(q)) and np.isfinite(cost))
            if not ok:
                message = f"non-finite solution rejected ({message})"
        except Exception as err:  # noqa: BLE001 - a real-time loop must survive any solver failure
            ok, iterations, message = False, 0, f"solver raised {type(err).__name__}: {err}"
        if not ok:
            logger.warning("retargeting failed, holding the previous posture: %s", message)
            return RetargetResult(q_prev.copy(), False, float("nan"), iterations, time.perf_counter() - start, message, targets)
        q = self.hand.clip(q)
        self._q_prev = q
        return RetargetResult(q.copy(), True, cost, iterations, time.perf_counter() - start, message, targets)

    def _solve_lbfgsb(self, targets: RetargetTargets, q_prev: np.ndarray) -> tuple[np.ndarray, float, int, str]:
        def fun(q: np.ndarray) -> tuple[float, np.ndarray]:
            value, grad, _ = self._evaluate(q, targets, q_prev, hessian=False)
            return value * _COST_SCALE, grad * _COST_SCALE

        sol = minimize(
            fun, q_prev, jac=True, method="L-BFGS-B", bounds=self._bounds,
            options={"maxiter": self.config.max_iterations, "ftol": 1e-10, "gtol": 1e-7},
        )  # fmt: skip
        return np.asarray(sol.x, dtype=float), float(sol.fun) / _COST_SCALE, int(sol.nit), str(sol.message)

    def _solve_lm(self, targets: RetargetTargets, q_prev: np.ndarray) -> tuple[np.ndarray, float, int, str]:
        """Projected Levenberg-Marquardt on f with the Gauss-Newton matrix G (IRLS for Huber).

        Step: (G_FF + mu diag(G_FF) + mu eps I) dq_F = -g_F over the free joints F (a joint at a
        bound whose gradient pushes outwards is held), q <- clip(q + dq); accepted when f drops
        (mu /= 3), else mu *= 4 and retried (at most `_LM_RETRIES` times). Stops when the free
        gradient, the step or the relative decrease is negligible.
        """
        low, high = self.hand.q_low, self.hand.q_high
        q = self.hand.clip(q_prev.copy())
        value, grad, gn = self._evaluate(q, targets, q_prev, hessian=True)
        mu = 1e-3
        iterations = 0
        message = "max iterations"
        for iterations in range(1, self.config.max_iterations + 1):
            held = ((q <= low) & (grad > 0)) | ((q >= high) & (grad < 0))
            if held.any():
                free = ~held
                G, g = gn[np.ix_(free, free)], grad[free]
            else:
                free, G, g = slice(None), gn, grad
            if float(np.max(np.abs(g), initial=0.0)) < _LM_GRAD_TOL:
                message = "converged"
                break
            diag = G.flat[:: G.shape[0] + 1].copy()
            step = np.zeros_like(q)
            accepted = False
            for _ in range(_LM_RETRIES):
                A = G.copy()
                A.flat[:: A.shape[0] + 1] += mu * (diag + 1e-6)
                step[free] = np.linalg.solve(A, -g)
                q_new = np.clip(q + step, low, high)
                new_value, new_grad, new_gn = self._evaluate(q_new, targets, q_prev, hessian=True)
                if new_value <= value:
                    accepted = True
                    break
                mu *= 4.0
            if not accepted:
                message = "converged (no further decrease)"
                break
            moved = float(np.max(np.abs(q_new - q)))
            decrease = value - new_value
            q, value, grad, gn = q_new, new_value, new_grad, new_gn
            mu = max(mu / 3.0, 1e-7)
            if moved < _LM_STEP_TOL_RAD or decrease <= 1e-10 * max(value, 1e-12) + 1e-16:
                message = "converged"
                break
        return q, value, iterations, message


def tip_directions(positions_m: np.ndarray) -> np.ndarray:
    """Unit wrist-to-tip directions (4, 3) of (wrist, th, if, mf, rf) points (5, 3)."""
    v = positions_m[1:] - positions_m[0]
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def human_points_palm(keypoints_H: np.ndarray, side: str) -> np.ndarray:
    """The human (wrist, th, if, mf, rf) keypoints (5, 3) rotated into the LEAP palm frame."""
    return validate_keypoints(keypoints_H)[_HUMAN_INDEX] @ R_PALM_HAND[side].T
