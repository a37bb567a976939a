"""The synthetic operator: a scripted person behind the real teleoperation stack.

A `SyntheticOperator` is an `OperatorInput`. Each `read(t_s)` (one per 20 Hz control step) it
looks at the scene (`OperatorView`), advances its task script by one step, and reports what a
wrist tracker and a hand-tracking camera would: per hand a wrist pose in the tracker frame and
21 MediaPipe-ordered keypoints (metres, tracker frame), engaged throughout.

What the operator intends, per hand (`HandIntent`): where the robot's pinch centre should be
(world), how the robot hand should be turned (flange rotation, world), the robot aperture it
wants between thumb and fingers, and how far its hand is formed (0 flat, 1 the grasp shape).
It turns that into its own movements with its knowledge of the stack:
- arm: the relative mapping of `teleop/arm.py` run backwards. At engagement (the first frame)
  the references are its wrist pose W0 and the robot flange pose E0 it sees (home); for a
  wanted flange pose F, the wrist goes to p_w = p_w0 + (p_F - p_E0) / s and R_w = R_F R_E0^T
  R_w0, with the tracker calibration applied (`TrackerCalibration`);
- hand: the rehearsed grasp shapes (`grasps.py`): the human shape that gives the wanted robot
  aperture, and the pinch centre that shape puts relative to the flange, so the flange goes to
  F = centre - R_F c_flange + a visual correction learned on the way (`correct_reach`).

Human-likeness: point-to-point movements are minimum-jerk with Fitts-law durations and a
per-episode speed factor; a reaction time before the first movement, short pauses between
sub-movements, and the visual delay on everything seen; corrective sub-movements after looking
(intermittent control rather than continuous servoing); tremor, drift and tracker noise on the
wrist; rigid jitter of the whole hand and correlated jitter of the finger joints on the
keypoints (`OperatorConfig`).

Feedback: the operator closes its hand until it perceives contact on the thumb and a pinching
finger, then squeezes by the grasp's squeeze and stops. With a `HapticFeedback` (haptics on) it
perceives contact by touch: the duties the session sent, `haptic_delay_s` late, above
`contact_duty`. Without one (haptics off) it acts on sight alone: fingertip gaps to the object
that look closed (`OperatorView.gaps`: visual delay, a per-episode misjudgement of depth, look
noise). Nothing else differs: same parameters, same script, same seeds.

Randomness: one seed per episode; `reset()` re-seeds, so an operator replays identically.

This module holds the operator as an input device (intent -> wrist pose and keypoints, with the
noise model) and its movement primitives; the grasp skills built on them are in `skills.py`.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

import numpy as np

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.frames import Pose, rotation_angle_rad
from vihateleop_envs.teleop.inputs import HandInput, OperatorFrame, OperatorInput
from vihateleop_envs.teleop.session import SessionConfig
from vihateleop_envs.demos.operators.config import OperatorConfig
from vihateleop_envs.demos.operators.feedback import HapticFeedback
from vihateleop_envs.demos.operators.grasps import GraspShape, grasp_spec
from vihateleop_envs.demos.operators.motion import OrnsteinUhlenbeck, Steps, Tremor, fitts_duration_s, min_jerk, rotvec_to_mat, slerp
from vihateleop_envs.demos.operators.skills import GraspSkills
from vihateleop_envs.demos.operators.view import OperatorView

logger = logging.getLogger(__name__)


R_PALM_DOWN: dict[str, np.ndarray] = {
    # columns: x_H, y_H, z_H of the operator hand frame in the robot base axes, palm down,
    # fingers forward (+x): right thumb to +y (x_H out of the palm = down), left thumb to -y
    # (x_H out of the back of the hand = up).
    "right": np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),
    "left": np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]),
}
FINGER_JOINTS = np.array([2, 3, 4, 6, 7, 8, 10, 11, 12, 14, 15, 16, 18, 19, 20])
"""Keypoints off the rigid palm (the palm points 0, 1, 5, 9, 13, 17 jitter only with the hand)."""
ROTATION_LENGTH_M = 0.1
"""A radian of wrist rotation counts as this much distance in movement durations."""


@dataclass
class HandIntent:
    """What the operator wants one robot hand to do now (module docstring)."""

    shape: GraspShape
    aperture_m: float
    """Robot thumb-finger aperture wanted."""
    preshape: float
    """0 flat hand, 1 the grasp shape fully formed."""
    centre_m: np.ndarray
    """Robot pinch centre, world."""
    R_flange: np.ndarray
    """Robot flange rotation, world."""
    offset_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Visual correction added to the flange position (learned by `correct_reach`)."""
    engaged: bool = True


@dataclass
class _Noise:
    tremor: Tremor
    tremor_rot: Tremor
    drift: OrnsteinUhlenbeck
    hand_shift: OrnsteinUhlenbeck
    hand_turn: OrnsteinUhlenbeck
    joints: OrnsteinUhlenbeck


class SyntheticOperator(GraspSkills, OperatorInput):
    """Base class of the task operators: subclasses set `task`, `watched` and write `script()`, a
    generator yielding once per control step. The grasps are the env's grasp table
    (`ViHaTeleopEnv.grasps`), each turned into a `GraspShape` for its hand.

    Args:
        env: the ViHaTeleop env the session drives (wrappers allowed).
        seed: the episode seed (every random draw of the operator comes from it).
        session_config: the session's settings, the operator's knowledge of the stack (its
            `parallel`, None meaning the task's `retarget_parallelism`, is the one the session runs).
        config: timing, noise and perception parameters.
        feedback: the haptic channel (haptics on), or None (haptics off).
    """

    task: ClassVar[str] = ""
    watched: ClassVar[tuple[str, ...]] = ()

    def __init__(self, env, seed: int, session_config: SessionConfig | None = None, config: OperatorConfig | None = None,
                 feedback: HapticFeedback | None = None):  # fmt: skip
        self.env = env.unwrapped
        self.seed = int(seed)
        self.session_config = session_config or SessionConfig()
        parallel = self.session_config.parallel
        self.parallel = bool(self.env.retarget_parallelism) if parallel is None else bool(parallel)
        self.config = config or OperatorConfig()
        self.feedback = feedback
        self.sides = [robot.side for robot in self.env.robots]
        if feedback is not None and set(self.sides) - set(feedback.sides):
            raise ConfigError(f"the feedback channel covers {feedback.sides}, the env has hands {self.sides}")
        self.dt_s = float(self.env.control_dt_s)
        retargeting = self.session_config.retargeting
        self.grasps = dict(self.env.grasps)
        self.shapes = {
            name: GraspShape.get(grasp_spec(g), g.side, retargeting, self.parallel, self.session_config.wrist_offset_m)
            for name, g in self.grasps.items()
        }
        self.view: OperatorView | None = None
        self.hands: dict[str, HandIntent] = {}
        self.events: list[dict[str, Any]] = []
        self.gave_up: str | None = None
        """Why the operator stopped trying (None while it has not)."""
        self._script: Steps | None = None
        self._done = False
        self.step_index = 0

    # ------------------------------------------------------------------ OperatorInput
    def reset(self) -> None:
        """New episode (call after `env.reset`): new draws from the seed, look at the scene."""
        c = self.config
        self.rng = np.random.default_rng([self.seed, 0x0DE0])
        view_rng = np.random.default_rng([self.seed, 0x0E7E])
        self.view = OperatorView(self.env, self.watched, view_rng, c)
        self.view.reset()
        if self.feedback is not None:
            self.feedback.clear()
        self.speed_factor = float(self.rng.uniform(*c.speed_factor))
        self.reaction_time_s = float(self.rng.uniform(*c.reaction_time_s))
        self.haptic_delay_steps = int(round(c.haptic_delay_s / self.dt_s))
        self.noise = {}
        self._wrist0: dict[str, Pose] = {}
        self._flange0: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.hands = {}
        for side in self.sides:
            self.noise[side] = _Noise(
                tremor=Tremor(self.rng, c.tremor_rms_m), tremor_rot=Tremor(self.rng, c.tremor_rms_rad),
                drift=OrnsteinUhlenbeck(self.rng, c.drift_sigma_m, c.drift_tau_s, self.dt_s),
                hand_shift=OrnsteinUhlenbeck(self.rng, c.hand_jitter_m, c.keypoint_noise_tau_s, self.dt_s),
                hand_turn=OrnsteinUhlenbeck(self.rng, c.hand_jitter_rad, c.keypoint_noise_tau_s, self.dt_s),
                joints=OrnsteinUhlenbeck(self.rng, c.keypoint_noise_m, c.keypoint_noise_tau_s, self.dt_s, (len(FINGER_JOINTS), 3)),
            )  # fmt: skip
            start = np.array(c.wrist_start_m) * ([1.0, 1.0, 1.0] if side == "right" else [1.0, -1.0, 1.0])
            start = start + self.rng.uniform(-c.wrist_start_jitter_m, c.wrist_start_jitter_m, 3)
            self._wrist0[side] = self._to_tracker(side, Pose.from_rotation(start, R_PALM_DOWN[side]))
            p_e0, R_e0 = self.view.flange(side)
            self._flange0[side] = (p_e0, R_e0)
            shape = self.shapes[self.first_grasp(side)]
            aperture = shape.spec.open_m
            a = shape.shape_for_aperture(aperture)
            self.hands[side] = HandIntent(shape, aperture, 0.0, p_e0 + R_e0 @ shape.centre_flange_m(a), R_e0.copy())
        self.events = []
        self.gave_up = None
        self.step_index = 0
        self._done = False
        self._script = self._run()

    def read(self, t_s: float) -> OperatorFrame:
        if self._script is None:
            raise ConfigError("SyntheticOperator.read needs reset() first")
        if self.step_index > 0:
            self.view.capture()
        if not self._done:
            try:
                next(self._script)
            except StopIteration:
                self._done = True
        frame = OperatorFrame(float(t_s), {side: self._hand_input(side, t_s) for side in self.sides})
        self.step_index += 1
        return frame

    @property
    def finished(self) -> bool:
        """True once the script has run to its end (the operator then holds still)."""
        return self._done

    # ------------------------------------------------------------------ subclass API
    def first_grasp(self, side: str) -> str:
        """The grasp shape a hand starts with (the first of the task's grasps for that side)."""
        for name, grasp in self.grasps.items():
            if grasp.side == side:
                return name
        raise ConfigError(f"{type(self).__name__} has no grasp for the {side} hand")

    def script(self) -> Steps:
        raise NotImplementedError

    def _run(self) -> Steps:
        yield from self.wait(self.reaction_time_s)
        yield from self.script()

    def give_up(self, reason: str) -> None:
        """Stop trying (the script returns after this); `finished` turns True."""
        self.gave_up = reason
        self.log("gave_up", reason=reason)

    def log(self, event: str, **values) -> None:
        row = {"t_s": round(self.step_index * self.dt_s, 3), "event": event}
        row.update({k: (round(float(v), 5) if isinstance(v, (float, np.floating)) else v) for k, v in values.items()})
        self.events.append(row)
        logger.debug("operator %s", row)

    def describe(self) -> dict[str, Any]:
        """The operator's settings and this episode's draws (for the episode metadata)."""
        return {
            "operator": type(self).__name__,
            "config": asdict(self.config),
            "haptics": self.feedback is not None,
            "parallel": self.parallel,
            "grasps": {name: {"side": g.side, **asdict(grasp_spec(g))} for name, g in self.grasps.items()},
            "draws": {"speed_factor": round(self.speed_factor, 4), "reaction_time_s": round(self.reaction_time_s, 4)},
            "object_widths_m": {name: self.env.episode_grasp(name).width_m for name in self.grasps},  # this episode's
        }

    # ------------------------------------------------------------------ output
    def _to_tracker(self, side: str, T_base_wrist: Pose) -> Pose:
        return self.session_config.arm_for(side).calibration.T_base_tracker.inverse() @ T_base_wrist

    def _base_pos(self, side: str) -> np.ndarray:
        return np.asarray(self.env.scene_config.base_pos_m(side), float)

    def flange_target(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """The flange pose (world) the operator's intent asks for."""
        hand = self.hands[side]
        a = hand.shape.shape_for_aperture(hand.aperture_m)
        return hand.centre_m - hand.R_flange @ hand.shape.centre_flange_m(a) + hand.offset_m, hand.R_flange

    def _hand_input(self, side: str, t_s: float) -> HandInput:
        hand = self.hands[side]
        c = self.config
        noise = self.noise[side]
        mapping = self.session_config.arm_for(side)
        cal = mapping.calibration.T_base_tracker
        p_f, R_f = self.flange_target(side)
        p_e0, R_e0 = self._flange0[side]
        base = self._base_pos(side)
        W0 = cal @ self._wrist0[side]  # base frame
        p_w = W0.pos_m + ((p_f - base) - (p_e0 - base)) / mapping.translation_scale
        R_w = R_f @ R_e0.T @ W0.rotation
        wrist = cal.inverse() @ Pose.from_rotation(p_w, R_w)
        # the person's own motion noise and the tracker's, in the tracker frame
        dp = noise.tremor.sample(t_s) + noise.drift.step() + c.tracking_noise_m * self.rng.standard_normal(3)
        dR = rotvec_to_mat(noise.tremor_rot.sample(t_s) + c.tracking_noise_rad * self.rng.standard_normal(3))
        wrist = Pose.from_rotation(wrist.pos_m + dp, dR @ wrist.rotation)
        a = hand.shape.shape_for_aperture(hand.aperture_m)
        kp_H = hand.shape.keypoints_H(a, hand.preshape)
        kp_H[FINGER_JOINTS] += noise.joints.step()
        kp_H = kp_H @ rotvec_to_mat(noise.hand_turn.step()).T + noise.hand_shift.step()
        keypoints = wrist.pos_m + kp_H @ wrist.rotation.T
        return HandInput(wrist, keypoints, hand.engaged)

    # ------------------------------------------------------------------ primitives
    def wait(self, duration_s: float) -> Steps:
        for _ in range(max(0, int(round(duration_s / self.dt_s)))):
            yield

    def dwell(self) -> Steps:
        yield from self.wait(self.rng.uniform(*self.config.dwell_s))

    def duration(self, distance_m: float, precision_m: float, max_speed_m_s: float) -> float:
        c = self.config
        return fitts_duration_s(distance_m, precision_m, c.fitts_a_s, c.fitts_b_s, self.speed_factor, max_speed_m_s)

    def move(self, side: str, centre=None, R=None, aperture_m: float | None = None, preshape: float | None = None,
             precision_m: float = 0.01, max_speed_m_s: float | None = None, duration_s: float | None = None) -> Steps:  # fmt: skip
        """A minimum-jerk movement of one hand's intent to new values (None keeps a value)."""
        hand = self.hands[side]
        c0, R0, a0, s0 = hand.centre_m.copy(), hand.R_flange.copy(), hand.aperture_m, hand.preshape
        c1 = c0 if centre is None else np.asarray(centre, float)
        R1 = R0 if R is None else np.asarray(R, float)
        a1 = a0 if aperture_m is None else float(aperture_m)
        s1 = s0 if preshape is None else float(preshape)
        if duration_s is None:
            distance = float(np.linalg.norm(c1 - c0)) + ROTATION_LENGTH_M * rotation_angle_rad(R0.T @ R1)
            duration_s = self.duration(distance, precision_m, max_speed_m_s or self.config.free_speed_m_s)
            duration_s = max(duration_s, abs(s1 - s0) * 0.6, abs(a1 - a0) / self.config.close_fast_m_s)
        n = max(1, int(round(duration_s / self.dt_s)))
        for k in range(1, n + 1):
            s = float(min_jerk(k / n))
            hand.centre_m = c0 + s * (c1 - c0)
            hand.R_flange = slerp(R0, R1, s)
            hand.aperture_m = a0 + s * (a1 - a0)
            hand.preshape = s0 + s * (s1 - s0)
            yield
