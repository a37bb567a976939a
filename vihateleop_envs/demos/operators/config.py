"""The synthetic operator's fixed parameters: timing, noise, perception, touch.

One `OperatorConfig` is used for every task and for both feedback conditions; it was fixed
before any success rate was measured. Per-episode variation (speed, reaction time, approach
heights and offsets, tremor phases, perception biases) is drawn from the episode's seed within
the ranges given here. Values are estimates from the motor-control literature, rounded, unless
marked as a choice:

- visual feedback delay about 150 ms, tactile about 100 ms (reaction to a felt contact);
- reaction time before the first movement 250-450 ms; pauses between sub-movements 0.1-0.3 s;
- Fitts' law with a = 0.25 s, b = 0.15 s/bit (pointing with the hand), per-operator speed
  factor 0.85-1.2;
- physiological tremor 8-12 Hz, about 0.2 mm RMS at the wrist; a tracker (Vive-class) adds
  0.2 mm / 0.1 degree of white noise; slow postural drift 0.5 mm with a 1 s correlation time;
- hand keypoints as a hand tracker fitting a hand model reports them: the whole hand jitters
  rigidly (1 mm, 0.5 degree, correlated over 0.1 s), and the finger joints (not the palm points,
  which a model-based tracker keeps on one rigid palm) move independently by 0.3 mm each, also
  correlated over 0.1 s. Independent jitter of the palm points would rotate the hand frame that
  the retargeter rebuilds from keypoints 0, 5 and 9 (26 mm apart) and swing every robot
  fingertip by millimetres; the retargeter's projection band also multiplies thumb-finger
  distance changes by about 4 on the robot, so raw MediaPipe noise (several mm) is beyond a
  usable pinch in either condition;
- perception of where things are: a fixed 0.6 mm bias per object and episode, 0.25 mm per look;
  of how wide they are: 4 % (a Weber fraction for visual size), at least 0.5 mm (what a screen
  view resolves of a thin object);
- a felt contact is a duty above 25 / 255 (10 %) on the thumb and on a pinching finger; a felt
  change while holding (a landing, where the haptic mapping renders contact events) is a rise of
  40 % on some finger, its duty over the last 0.2 s against 0.5-0.2 s before (twice the 20 %
  order of the discrimination threshold for vibration amplitude: a carried cube's duty
  fluctuates by up to 25 %, and at 30 % one landing in twenty was felt before it happened), which
  the operator attends to from 10 mm above where it sees the object resting (a choice);
- a seen contact is a fingertip gap that looks 1 mm or less on the thumb and on a pinching
  finger; each finger's gap to an object is misjudged by a fixed 1.5 mm (standard deviation,
  per episode: depth on a screen) plus 0.5 mm per look.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from vihateleop_envs.errors import ConfigError


@dataclass(frozen=True)
class OperatorConfig:
    """Attributes (seconds, metres, radians; ranges are (low, high) drawn per episode):

    Timing: reaction_time_s, dwell_s, visual_delay_s, haptic_delay_s, fitts_a_s, fitts_b_s,
    speed_factor, free_speed_m_s (peak speed moving freely), carry_speed_m_s (carrying),
    fine_speed_m_s (descending onto a surface or into a hole).
    Noise: tremor_rms_m, tremor_rms_rad, drift_sigma_m, drift_tau_s, tracking_noise_m,
    tracking_noise_rad, hand_jitter_m, hand_jitter_rad (rigid jitter of the whole keypoint set),
    keypoint_noise_m (finger joints), keypoint_noise_tau_s (both).
    Perception: object_bias_m, look_noise_m, size_error_fraction, size_error_floor_m.
    Contact: contact_duty (felt contact, duty units 0-255); seen_contact_gap_m (seen contact),
    gap_bias_m, gap_look_noise_m (how fingertip gaps are misjudged).
    Hand (robot aperture rates): close_fast_m_s (closing in free air, and onto robust objects),
    close_slow_m_s (onto fragile objects, from near_margin_m above the seen width on),
    open_fast_m_s, open_slow_m_s (letting go of robust / fragile objects).
    Reaching: approach_height_m (pre-grasp height above the grasp point), approach_offset_m
    (random horizontal offset of the pre-grasp point), correction_gain, correction_tolerance_m,
    max_corrections (visual corrective sub-movements per reach), grasp_attempts, grasp_spread_m
    (where along the pinched faces the operator takes hold: the pinch centre shifted by a uniform
    draw in +-grasp_spread_m along the horizontal axis across the pinch axis, per attempt; 0, the
    default, aims at the centre; a choice, for demonstrations in which the held object sits off
    the pinch centre and the placing must make up for it), grasp_miss_share (the share of picks
    whose first attempt is misjudged: the pinch closes grasp_miss_m above where it should, the
    lift shows the object stayed down, and the operator opens, rises and tries again; that
    attempt is not counted among grasp_attempts; 0, the default, never; a choice, for
    demonstrations that show the recovery from a failed grasp).
    Placing: place_height_spread_m (how much higher than the task's carry height over a place
    target the operator comes in: a uniform draw in [0, place_height_spread_m] per place; 0, the
    default, no draw; a choice, for demonstrations that come down onto the target from a range of
    heights). A placed object is lowered to 3 mm below where it looks resting and let go; with
    haptics on and a mapping that renders contact events (`HapticsConfig.transient_share` > 0)
    the operator lowers it at most landing_search_m below that and stops where it feels the
    landing (a felt rise of landing_rise of the duty, attended to from landing_attend_m above;
    module docstring), pressing 3 mm past where the felt change began before letting go.
    Inserting: hole_align_tolerance_m (how closely the operator lines a held object up with a
    hole by eye before and after lowering it to the rim: PegInHole's tube bottom on the hole's
    axis; 0.8 mm by default, under the hole's 1.5 mm clearance; a choice: coarser, the push
    leaves the centring to the pinch's compliance, which takes the tube in from about 3 mm off);
    push_slip_drop (with haptics on, the operator stops a push where it feels the held object slip
    in its fingers: the pinching finger's felt duty over the last 0.2 s falls by this share
    against 0.5-0.2 s before, as it does when a jammed tube stays put and the fingers slide down
    it; then it lifts, lines up and pushes again; 0, the default, never: it pushes the whole way
    and looks; a choice, for demonstrations in which the reaction to a jammed push is felt);
    retry_align_tolerance_m (how closely it lines the object up again after a jammed push; 0,
    the default, as closely as the first time; a choice: an operator who pushed after a coarse
    line-up and jammed looks more carefully).
    Tracker: wrist_start_m (the right wrist at engagement in the tracker frame; the left one
    mirrored in y), wrist_start_jitter_m.
    """

    reaction_time_s: tuple[float, float] = (0.25, 0.45)
    dwell_s: tuple[float, float] = (0.1, 0.3)
    visual_delay_s: float = 0.15
    haptic_delay_s: float = 0.1
    fitts_a_s: float = 0.25
    fitts_b_s: float = 0.15
    speed_factor: tuple[float, float] = (0.85, 1.2)
    free_speed_m_s: float = 0.4
    carry_speed_m_s: float = 0.25
    fine_speed_m_s: float = 0.04

    tremor_rms_m: float = 0.0002
    tremor_rms_rad: float = 0.0009
    drift_sigma_m: float = 0.0005
    drift_tau_s: float = 1.0
    tracking_noise_m: float = 0.0002
    tracking_noise_rad: float = 0.0017
    hand_jitter_m: float = 0.001
    hand_jitter_rad: float = 0.0087
    keypoint_noise_m: float = 0.0003
    keypoint_noise_tau_s: float = 0.1

    object_bias_m: float = 0.0006
    look_noise_m: float = 0.00025
    size_error_fraction: float = 0.04
    size_error_floor_m: float = 0.0005

    contact_duty: float = 25.0
    seen_contact_gap_m: float = 0.001
    gap_bias_m: float = 0.0015
    gap_look_noise_m: float = 0.0005

    close_fast_m_s: float = 0.05
    close_slow_m_s: float = 0.008
    near_margin_m: float = 0.006
    open_fast_m_s: float = 0.06
    open_slow_m_s: float = 0.02

    approach_height_m: tuple[float, float] = (0.06, 0.09)
    approach_offset_m: float = 0.01
    correction_gain: float = 0.85
    correction_tolerance_m: float = 0.0015
    max_corrections: int = 3
    grasp_attempts: int = 2
    grasp_spread_m: float = 0.0
    grasp_miss_share: float = 0.0
    grasp_miss_m: float = 0.04
    place_height_spread_m: float = 0.0
    landing_search_m: float = 0.003
    landing_attend_m: float = 0.01
    landing_rise: float = 0.4
    hole_align_tolerance_m: float = 0.0008
    push_slip_drop: float = 0.0
    retry_align_tolerance_m: float = 0.0

    wrist_start_m: tuple[float, float, float] = (0.30, -0.20, 1.00)
    wrist_start_jitter_m: float = 0.03

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if f.name == "wrist_start_m":
                continue
            if not all(isinstance(v, (int, float)) and v >= 0 for v in values):
                raise ConfigError(f"operator {f.name} must be >= 0, got {value!r}")
            if isinstance(value, tuple) and (len(value) != 2 or value[0] > value[1]):
                raise ConfigError(f"operator {f.name} must be a (low, high) range, got {value!r}")
        for name in ("fitts_b_s", "free_speed_m_s", "carry_speed_m_s", "fine_speed_m_s", "close_fast_m_s",
                     "close_slow_m_s", "open_fast_m_s", "open_slow_m_s", "drift_tau_s", "keypoint_noise_tau_s"):  # fmt: skip
            if not getattr(self, name) > 0:
                raise ConfigError(f"operator {name} must be > 0, got {getattr(self, name)!r}")
        if not self.grasp_miss_share <= 1:
            raise ConfigError(f"operator grasp_miss_share is a share of the picks, at most 1, got {self.grasp_miss_share!r}")
        if not self.push_slip_drop < 1:
            raise ConfigError(f"operator push_slip_drop is a share of the felt duty, below 1, got {self.push_slip_drop!r}")
        if self.speed_factor[0] <= 0:
            raise ConfigError(f"operator speed_factor must be > 0, got {self.speed_factor!r}")
        if not isinstance(self.max_corrections, int) or not isinstance(self.grasp_attempts, int) or self.grasp_attempts < 1:
            raise ConfigError("operator max_corrections must be an integer >= 0 and grasp_attempts >= 1")
        if len(self.wrist_start_m) != 3:
            raise ConfigError(f"wrist_start_m must be 3 numbers, got {self.wrist_start_m!r}")
