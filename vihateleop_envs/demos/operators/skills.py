"""The grasp skills of a synthetic operator: how it takes up a grasp shape, closes on an object
(by touch with haptics on, by sight without), corrects its reach, picks, places and goes home.

`GraspSkills` is a part of `SyntheticOperator` (its base class): the skills use the operator's
hands (`HandIntent`), view, feedback channel, config and its two movement primitives, `move`
(a minimum-jerk movement of one hand's intent) and `wait`. Every skill is a generator advanced
once per control step (`Steps`), so a task script composes them with `yield from`.
"""

from __future__ import annotations

import itertools

import numpy as np

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.demos.operators.motion import Steps, min_jerk


PLACE_PRESS_M = 0.003
"""How far past resting a set-down presses the object onto what it is set on."""
FELT_NOW_S, FELT_BEFORE_S = 0.2, 0.5
"""`felt_change` compares the duties felt over the last FELT_NOW_S with those from FELT_BEFORE_S to FELT_NOW_S ago."""


class GraspSkills:
    """Pick, place and their parts, for `SyntheticOperator` (module docstring)."""

    def switch_grasp(self, side: str, name: str) -> Steps:
        """Flatten the hand, take up another grasp shape (the flange does not move)."""
        hand = self.hands[side]
        if hand.shape is self.shapes[name]:
            return
        if hand.preshape > 0:
            yield from self.move(side, preshape=0.0, duration_s=0.5)
        p_f, _ = self.flange_target(side)
        shape = self.shapes[name]
        hand.shape = shape
        hand.aperture_m = shape.spec.open_m
        a = shape.shape_for_aperture(hand.aperture_m)
        hand.centre_m = p_f - hand.offset_m + hand.R_flange @ shape.centre_flange_m(a)

    def form_pinch(self, side: str, centre=None, R=None) -> Steps:
        """Shape the hand into its pinch at the grasp's closed aperture (while moving to `centre`,
        `R`); opening it from there keeps the thumb opposed (`GraspShape._rehearse`)."""
        hand = self.hands[side]
        yield from self.move(side, centre=centre, R=R, aperture_m=hand.shape.spec.closed_m, preshape=1.0)

    def pinching(self, side: str) -> list[int]:
        """The pinching fingers of `side`'s grasp as columns of the thumb, index, middle order
        that duties and fingertip gaps share (the thumb is column 0)."""
        return [1 + ("if", "mf").index(f) for f in self.hands[side].shape.spec.fingers]

    def touching(self, side: str) -> bool:
        """Contact felt (haptics on only): thumb and a pinching finger above the threshold."""
        if self.feedback is None:
            return False
        duty = self.feedback.felt(side, self.haptic_delay_steps)
        return bool(duty[0] >= self.config.contact_duty and duty[self.pinching(side)].max() >= self.config.contact_duty)

    def feels_events(self) -> bool:
        """Whether this operator can feel contact made through a held object: haptics on, and a
        mapping that renders contact events (`HapticsConfig.transient_share` > 0)."""
        return self.feedback is not None and self.session_config.haptics.transient_share > 0

    def felt_change(self, side: str) -> np.ndarray:
        """Each finger's felt duty over the last `FELT_NOW_S` relative to the `FELT_BEFORE_S` to
        `FELT_NOW_S` before (duties below `contact_duty` count as `contact_duty`): how a person
        compares vibration amplitudes, integrated over a fraction of a second, not step by step."""
        def mean(first_s: float, last_s: float) -> np.ndarray:
            steps = range(int(round(first_s / self.dt_s)), int(round(last_s / self.dt_s)))
            return np.mean([self.feedback.felt(side, self.haptic_delay_steps + k) for k in steps], axis=0)

        return mean(0.0, FELT_NOW_S) / np.maximum(mean(FELT_NOW_S, FELT_BEFORE_S), self.config.contact_duty) - 1.0

    def lower_until_felt(self, side: str, centre_m, max_speed_m_s: float) -> Steps:
        """Lower the hand towards `landing_search_m` below `centre_m` (where the held object looks
        resting), stopping where a landing is felt: within `landing_attend_m` above it, some
        finger's `felt_change` above `landing_rise`, during the descent or the moment after it.
        Felt, the hand goes to `PLACE_PRESS_M` below where it was when the felt change began (the
        haptic delay and `FELT_NOW_S` ago): the light press a sighted set-down aims at, which holds
        the object while the fingers open, rather than the further press its own delay made."""
        c = self.config
        rest = np.asarray(centre_m, float)
        hand = self.hands[side]
        lag = self.haptic_delay_steps + int(round(FELT_NOW_S / self.dt_s))
        path = []
        descent = self.move(side, centre=rest - [0.0, 0.0, c.landing_search_m], precision_m=0.003, max_speed_m_s=max_speed_m_s)
        for _ in itertools.chain(descent, self.wait(lag * self.dt_s)):  # still attending while the last of it is felt
            path.append(hand.centre_m.copy())
            height = float(hand.centre_m[2] - rest[2])
            if height < c.landing_attend_m and np.any(self.felt_change(side) > c.landing_rise):
                self.log("landing_felt", side=side, above_seen_rest_mm=height * 1e3)
                pressed = path[max(0, len(path) - 1 - lag)] - [0.0, 0.0, PLACE_PRESS_M]
                pressed[2] = max(pressed[2], hand.centre_m[2])
                yield from self.move(side, centre=pressed, duration_s=0.2)
                return
            yield
        self.log("no_landing_felt", side=side)

    def sees_contact(self, side: str, obj: str) -> bool:
        """Contact seen: the thumb's and a pinching finger's gaps to `obj` look closed."""
        gaps = self.view.gaps(side, obj)
        threshold = self.config.seen_contact_gap_m
        return bool(gaps[0] <= threshold and gaps[self.pinching(side)].min() <= threshold)

    def close_on(self, side: str, obj: str, seen_width_m: float, squeeze_m: float | None = None) -> Steps:
        """Close the hand on `obj` (judged `seen_width_m` wide) until contact is perceived -- felt
        with haptics, seen without -- then squeeze by the grasp's squeeze and stop (module
        docstring). Fast in free air; onto fragile objects slowly from `near_margin_m` above the
        seen width. Never perceiving contact, it closes to the bottom of the rehearsed family.
        `squeeze_m` overrides the grasp's squeeze. Sets `self.last_close` to what happened."""
        c = self.config
        hand = self.hands[side]
        spec = hand.shape.spec
        squeeze = spec.squeeze_m if squeeze_m is None else float(squeeze_m)
        lowest = float(np.min(hand.shape.closing.aperture_robot_m))
        near = seen_width_m + c.near_margin_m
        goal = lowest
        sense = "felt" if self.feedback is not None else "seen"
        contact_at = None
        while hand.aperture_m > goal + 1e-9:
            if contact_at is None and (self.touching(side) if self.feedback is not None else self.sees_contact(side, obj)):
                contact_at = hand.aperture_m
                goal = max(contact_at - squeeze, lowest)
                self.log(f"contact_{sense}", side=side, aperture_m=contact_at)
            slow = spec.fragile and (hand.aperture_m <= near or contact_at is not None)
            rate = c.close_slow_m_s if slow else c.close_fast_m_s
            hand.aperture_m = max(hand.aperture_m - rate * self.dt_s, goal)
            yield
        if contact_at is None:
            self.log(f"no_contact_{sense}", side=side, aperture_m=hand.aperture_m)
        self.last_close = {"sense": sense, "contact_at_m": contact_at, "aperture_m": hand.aperture_m, "seen_width_m": seen_width_m}
        self.log("closed", side=side, aperture_m=hand.aperture_m, seen_width_m=seen_width_m)

    def open_to(self, side: str, aperture_m: float) -> Steps:
        """Open (or close) the hand to a robot aperture, slowly off fragile objects."""
        hand = self.hands[side]
        rate = self.config.open_slow_m_s if hand.shape.spec.fragile else self.config.open_fast_m_s
        yield from self.move(side, aperture_m=aperture_m, duration_s=max(abs(aperture_m - hand.aperture_m) / rate, 0.2))

    def correct_reach(self, side: str) -> Steps:
        """Look at where the robot's pinch centre is against where it was meant to be and make up
        the difference with small corrective movements (the correction is kept: a learned bias)."""
        c = self.config
        hand = self.hands[side]
        for _ in range(c.max_corrections):
            yield from self.wait(c.visual_delay_s)
            yield from self.dwell()
            error = hand.centre_m - self.view.pinch_point(side, hand.shape.spec.fingers)
            if np.linalg.norm(error) < c.correction_tolerance_m:
                return
            step = c.correction_gain * error
            offset0 = hand.offset_m.copy()
            n = max(1, int(round(self.duration(float(np.linalg.norm(step)), c.correction_tolerance_m, c.fine_speed_m_s) / self.dt_s)))
            for k in range(1, n + 1):
                hand.offset_m = offset0 + float(min_jerk(k / n)) * step
                yield
            self.log("reach_correction", side=side, error_mm=float(np.linalg.norm(error) * 1e3))

    # ------------------------------------------------------------------ pick and place
    def pick(self, grasp: str, obj: str, grasp_point=None, axis_world=None, approach_m: float | None = None,
             settle_s: float = 0.4, check_lift: bool = True) -> Steps:  # fmt: skip
        """Reach, close on and lift `obj` with the task's grasp `grasp` (its hand, width, approach
        and lift); retries up to `grasp_attempts` times, each time squeezing more (the grasp's
        squeeze times the attempt), when the object did not come up with the hand. With a
        `grasp_miss_share` draw the first attempt closes `grasp_miss_m` too high and is not
        counted among those (a misjudged reach: the lift shows it and the operator tries again).
        `grasp_point(pos, R)` maps the seen object pose to the wanted pinch centre (default: the
        grasp's `offset_z_m` above the centre), shifted across the pinch axis by the config's
        `grasp_spread_m` draw; `axis_world` overrides the grasp's pinch axis (a box's, which
        depends on its seen pose). Sets `self.picked` (bool)."""
        g = self.grasps[grasp]
        side, width_m, approach_world, lift_m = g.side, g.width_m, g.approach_world, g.lift_m
        axis_world = g.axis_world if axis_world is None else axis_world
        if axis_world is None:
            raise ConfigError(f"grasp {grasp!r} has no fixed pinch axis: pass axis_world (the box's face axis)")
        grasp_point = grasp_point or (lambda pos, R: pos + [0.0, 0.0, g.offset_z_m])
        c = self.config
        self.picked = False
        self.log("pick", side=side, obj=obj)
        missed = c.grasp_miss_share > 0 and bool(self.rng.uniform() < c.grasp_miss_share)  # no draw at 0
        for attempt in range(1, c.grasp_attempts + 1 + missed):
            yield from self.switch_grasp(side, grasp)
            hand = self.hands[side]
            shape = hand.shape
            pos, R_obj = self.view.pose(obj)
            z_before = pos[2]
            centre = np.asarray(grasp_point(pos, R_obj), float)
            across = np.cross([0.0, 0.0, 1.0], axis_world)
            if c.grasp_spread_m > 0 and np.linalg.norm(across) > 1e-6:  # no draw at 0: the default's episodes stay as they were
                across /= np.linalg.norm(across)
                shift = float(self.rng.uniform(-c.grasp_spread_m, c.grasp_spread_m))
                centre = centre + shift * across
                self.log("grasp_spread", obj=obj, shift_m=shift, across=across.tolist())
            if missed and attempt == 1:
                centre = centre + [0.0, 0.0, c.grasp_miss_m]
                self.log("grasp_miss", obj=obj, high_m=c.grasp_miss_m)
            R = shape.flange_rotation(axis_world, approach_world)
            approach_dir = R[:, 2]
            height = approach_m if approach_m is not None else self.rng.uniform(*c.approach_height_m)
            lateral = self.rng.uniform(-c.approach_offset_m, c.approach_offset_m, 3)
            lateral -= (lateral @ approach_dir) * approach_dir
            above = centre - approach_dir * height + lateral
            seen_width = self.view.width(obj, self.env.episode_grasp(grasp).width_m)
            widest = float(np.max(shape.closing.aperture_robot_m))
            open_m = min(seen_width + shape.spec.open_margin_m, widest)
            if hand.preshape < 1.0:  # form the pinch small on the way, then open it to size
                yield from self.form_pinch(side, hand.centre_m + 0.5 * (above - hand.centre_m), R)
            yield from self.move(side, centre=above, R=R, aperture_m=open_m, preshape=1.0)
            yield from self.dwell()
            yield from self.correct_reach(side)
            yield from self.move(side, centre=centre - approach_dir * 0.01, precision_m=0.003, max_speed_m_s=c.carry_speed_m_s)
            yield from self.move(side, centre=centre, precision_m=0.002, max_speed_m_s=c.fine_speed_m_s)
            # a grasp that slipped is tried again a little firmer (squeeze x attempt; a misjudged one is not counted)
            yield from self.close_on(side, obj, seen_width, squeeze_m=shape.spec.squeeze_m * max(1, attempt - missed))
            yield from self.wait(settle_s)
            if lift_m > 0:
                yield from self.move(side, centre=centre + [0.0, 0.0, lift_m], precision_m=0.01, max_speed_m_s=c.carry_speed_m_s)
                yield from self.wait(c.visual_delay_s)
            if not check_lift or lift_m <= 0:
                self.picked = True
                return
            seen, _ = self.view.pose(obj)
            risen = seen[2] - z_before
            held = np.linalg.norm(seen - hand.centre_m) < 0.04 + width_m
            if risen > 0.5 * lift_m and held:
                self.picked = True
                self.log("picked", obj=obj, attempt=attempt)
                return
            self.log("grasp_failed", obj=obj, attempt=attempt, risen_m=float(risen))
            yield from self.open_to(side, min(seen_width + shape.spec.open_margin_m, widest))
            yield from self.move(side, centre=hand.centre_m + [0.0, 0.0, 0.06], max_speed_m_s=c.carry_speed_m_s)
            yield from self.dwell()

    def carried_offset(self, side: str, obj: str, point=None) -> np.ndarray:
        """Seen object point (default its centre) minus the intended pinch centre."""
        pos, R = self.view.pose(obj)
        seen = pos if point is None else point(pos, R)
        return seen - self.hands[side].centre_m

    def place(self, side: str, obj: str, target_m, *, above_m: float = 0.06, descend_speed_m_s: float | None = None,
              retreat_m: float = 0.1, release: bool = True, rest_m=None) -> Steps:  # fmt: skip
        """Carry the held object `above_m` over `target_m` (plus the config's
        `place_height_spread_m` draw), look and correct, lower it there, let go and retreat upwards.
        `rest_m` is where the object's centre rests on what it is set on; an operator who
        `feels_events` lowers it until the landing is felt (`lower_until_felt`) instead of to `target_m`."""
        c = self.config
        hand = self.hands[side]
        self.log("place", side=side, obj=obj)
        if c.place_height_spread_m > 0:  # no draw at 0: the default's episodes stay as they were
            above_m += float(self.rng.uniform(0.0, c.place_height_spread_m))
            self.log("place_height", obj=obj, above_m=above_m)
        target = np.asarray(target_m, float)
        offset = self.carried_offset(side, obj)
        yield from self.move(side, centre=target - offset + [0.0, 0.0, above_m], precision_m=0.005, max_speed_m_s=c.carry_speed_m_s)
        yield from self.wait(0.4)
        for _ in range(c.max_corrections):  # look where the object is and nudge it over the target
            seen, _ = self.view.pose(obj)
            error = (target + [0.0, 0.0, above_m]) - seen
            error[2] = 0.0
            if np.linalg.norm(error) < c.correction_tolerance_m:
                break
            yield from self.move(side, centre=hand.centre_m + c.correction_gain * error, precision_m=c.correction_tolerance_m,
                                 max_speed_m_s=c.fine_speed_m_s)  # fmt: skip
            yield from self.wait(c.visual_delay_s)
        offset = self.carried_offset(side, obj)
        if rest_m is not None and self.feels_events():
            yield from self.lower_until_felt(side, np.asarray(rest_m, float) - offset, descend_speed_m_s or c.fine_speed_m_s)
        else:
            yield from self.move(side, centre=target - offset, precision_m=0.003, max_speed_m_s=descend_speed_m_s or c.fine_speed_m_s)
        if release:
            yield from self.open_to(side, hand.shape.spec.release_m)
            yield from self.move(side, centre=hand.centre_m + [0.0, 0.0, retreat_m], max_speed_m_s=c.carry_speed_m_s)

    def go_home(self, side: str) -> Steps:
        """Back to the engagement pose with a flat hand."""
        hand = self.hands[side]
        p_e0, R_e0 = self._flange0[side]
        a = hand.shape.shape_for_aperture(hand.aperture_m)
        centre = p_e0 + R_e0 @ hand.shape.centre_flange_m(a) - hand.offset_m
        yield from self.move(side, centre=centre, R=R_e0, preshape=0.0)
