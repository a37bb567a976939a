"""Object anchors: a flange policy's positions relative to the object the hand is going to.

A flange policy that predicts where the flange must be in the base frame can fit its
demonstrations by continuing the hand's own motion, and then it reaches for where the cube
usually is rather than where it is (on CubeStack a 10 mm move of the cube moved the predicted
reach by 0.03-0.05 of that). Expressed relative to the object it approaches, the same targets
make following the object the default: the network predicts the hand's offset from it, and the
observed object adds its position back.

The objects are the point cloud's colour groups (`object_centroids`): points within `tolerance` of
colour k (RGB in [0, 1], Euclidean) belong to object k, whose centroid c_k is the mean of their
positions (m, the cloud's frame, which is the arm's base frame). At each observation the anchor is
the resting object nearest the pinch point in the table plane (`choose_anchors`):

    r = p + R o                                    (the pinch point: flange p, R; o in the flange frame)
    resting(k) = n_k >= min_points  and  c_k,z <= c0_k,z + lift_m     (c0: centroid at the episode's start)
    anchor = argmin_{k resting} |(c_k - r)_xy|

so that it is the cube to take hold of while the hand approaches it, and the cube to set the held
one on (a held cube has left its resting height, as has one already stacked, whose support then
takes its place, within the stacking tolerance). With no resting object visible it is the nearest
visible one; with none visible, the origin. The nearest resting object is the place to go only
while it is the destination; carrying a cube past another, it is not. With `place_on` (for each
object the index of the one it is set on, -1 for none) an object held by the hand is its
destination's:

    held(k) = visible(k)  and  not resting(k)  and  |(c_k - r)_xy| < held_m
    anchor  = c_{place_on(h)}   for the held h nearest r whose destination is visible

(its destination anchors even when it is not resting: the cube already stacked, the next one's
support). Measured in the table plane, a cube just set on its destination stays held while the
hand rises from it, and the anchor stays the destination until the hand has moved `held_m` away
sideways, which, anchored there, nothing tells it to do (on CubeStack a policy trained so held
the hand over red to the end in 6 of 12 episodes that failed after it set blue down), and as the
next cube comes over the tower, the one under it, nearer the pinch point's axis, is taken for the
held one (in CubeStack's demonstrations half of yellow's carry is anchored on red). With
`held_3d` the distance, for both the test and the nearest, is the full |c_k - r|, so that rising
from the released cube ends the carry, and the cube in the hand, not the one under it, is the
held one. The place is then the destination's centroid, and the flange that sets the held
object on it must make up for where the object sits in the hand: the operators place the object,
not the hand, so the demonstrated flange targets relative to the destination move with the grasp's
offset (on CubeStack's twenty diagnostic episodes a vision policy carried blue a median 6.7 mm off
the pinch point where it set it down off red, 3.7 where on it, while the operators carry it a
median 1.4 mm off, 2.7 at the 90th percentile: the demonstrations barely show the making up that
a policy's own grasps need). With `held_offset` the anchor while carrying is instead where the
pinch point must be for the held object to be over its destination in the table plane,

    anchor = c_d - (c_h - r)_xy          (d = place_on(h); z stays c_d's)

so that the anchored positions are the held object's offset from its destination (plus the
rotated pinch offset) and the action that sets it down is the same whichever way it was taken
hold of. The nearest resting object is the one to take hold of only if the hand starts nearest
it; with `in_order` the anchor while nothing is held is instead the next object to move, the first
in stacking order (an object before the ones set on it) still on the table or in the hand:

    pending(k) = visible(k)  and  (resting(k)  or  |c_k - r| < held_m)
    anchor     = c_next,   next = the first k in order with pending(k)

(an object that has left the table and the hand has been set on something; one out of view is
taken for set, since the arm hides a finished tower while it takes the next cube; with none
pending, the nearest rule). The window's flange positions become

    p_t -> p_t - c,   a_{t+k} -> a_{t+k} - c   (every action of the chunk, one anchor: the last observation's)

and the state gains the anchor's one-hot colour (K,) (zeros for the origin), so the network knows
which object the offsets are from, and with `offsets` every object's centroid relative to it,
c_k - c (K x 3, zeros for objects not visible): where the other objects are (the cube to set the
held one on, while another is nearer) and where the held one is (its offset from the hand, which
the place must make up for), as numbers instead of points to find. At rollout the runner chooses
the anchor at every new chunk the same way and adds it back to the chunk's positions
(`PolicyRunner`); the last chunk's unexecuted predictions, which the new chunk is cross-faded from,
are moved into the new anchor's terms first. Requires n_obs_steps 1 (one anchor per window).

The positions are min-max normalised for the network like every other input, so its errors scale
with their range (on CubeStack 0.38 / 0.76 / 0.47 m in x / y / z; the open-loop error of a trained
policy on its own demonstrations as it sets blue down is 2.2 / 4.0 mm in x / y, where holding
still is 0.5 / 0.7). With `compand_m` s the anchored positions are companded per axis,

    x -> s asinh(x / s)      (inverse: s sinh(x / s))

linear within about s of the anchor and logarithmic beyond, so that the range shrinks (0.76 m to
0.27 for s = 5 cm) and the millimetres near the anchor, where the hand takes hold and sets down,
get that many more normalised units.

A resting object's visible centroid moves as it is occluded: where CubeStack's demonstrations let
blue go over red, red shows a median 25 of the 175 points it shows at the start, and the error of
its centroid from red's centre spreads 3.5 mm about its mean (median; 7.4 p90; 2.3 and 4.0 at the
start), which the place inherits (`scripts/cube_failures.py --demos`). With `latch_fraction` f a
resting anchor's position is instead its latched centroid (`LatchedCentroids`): the centroid at
the latest observation where it was resting and seen well,

    well_seen(k) = resting(k)  and  n_k >= max(min_points, f n0_k)      (n0: its points at the start)

unless the current centroid has moved more than `latch_max_m` from it in the table plane (the
object was pushed). Objects not resting (held, stacked) anchor at their current centroid (but
see `latch_set` below). With f = 0.35 the spread at the release is 2.2 mm (4.3 p90), the
unoccluded start's.

A cube set on another is not resting, and the next one's place inherits its centroid as seen:
where the demonstrations let yellow go over blue, blue shows a median 30 points and its centroid's
error spreads 3.5 mm about its mean (7.4 p90). With `latch_set` (and `latch_fraction` > 0) an
object set (visible, not resting, and farther than `held_m` from the pinch point in 3D) is latched
too, at its centroid in the observation since it was set where it showed the most points:

    set(k) = visible(k)  and  not resting(k)  and  |c_k - r| >= held_m
    latch at t  if  set(k)  and  n_k(t) >= max {n_k(t') : t' < t, set(k) throughout [t', t]}

which brings that spread to 2.1 mm (4.3 p90; `scripts/cube_failures.py --demos`), and the
destination's anchor is its latched centroid whether it rests or is set (while it has not moved
`latch_max_m` from it).

On CubeStack the anchored policies take hold of the cube 1.4-3.3 mm off its faces' centre where
the unanchored ones were 8 mm off, and complete towers (results/benchmark/README.md, "Object
anchors").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vihateleop_policy.action_space import rotation_from_6d


@dataclass(frozen=True)
class AnchorRule:
    """How the anchor is chosen (module docstring): the objects' colours, the pinch point's offset
    o in the flange frame (m), the colour tolerance, the fewest points that make an object visible,
    the rise above its starting height (m) that makes it no longer resting, whether the state
    gains every object's offset from the anchor, and optionally each object's destination
    (`place_on`, indices, -1 for none) with the horizontal distance from the pinch point (m)
    within which a lifted object counts as held, and optionally the fraction of its starting
    points that makes a resting object seen well enough to latch its centroid (0: no latching)
    with the horizontal move (m) past which the latched centroid is dropped, and whether the
    anchor while nothing is held is the next object to move (`in_order`, needs `place_on`), and
    the scale (m) of the anchored positions' compander (0: none), and whether a held object's
    distance from the pinch point is measured in 3D instead of the table plane (`held_3d`), and
    whether objects set on another are latched too (`latch_set`, needs `latch_fraction`), and
    whether a carry's anchor is shifted by the held object's offset from the pinch point
    (`held_offset`, needs `place_on`)."""

    colours: tuple[tuple[float, float, float], ...]
    reference_m: tuple[float, float, float] = (0.023, -0.032, 0.155)
    tolerance: float = 0.05
    min_points: int = 3
    lift_m: float = 0.015
    offsets: bool = False
    place_on: tuple[int, ...] | None = None
    held_m: float = 0.04
    latch_fraction: float = 0.0
    latch_max_m: float = 0.025
    in_order: bool = False
    compand_m: float = 0.0
    held_3d: bool = False
    latch_set: bool = False
    held_offset: bool = False

    def __post_init__(self) -> None:
        if not self.colours or any(len(c) != 3 for c in self.colours):
            raise ValueError(f"anchor colours must be a non-empty list of RGB triples, got {self.colours}")
        if len(self.reference_m) != 3:
            raise ValueError(f"anchor reference_m must be an offset (x, y, z) in the flange frame, got {self.reference_m}")
        if not (self.tolerance > 0 and self.min_points >= 1 and self.lift_m > 0):
            raise ValueError(f"anchor tolerance, min_points and lift_m must be positive, got {self.tolerance}, "
                             f"{self.min_points}, {self.lift_m}")  # fmt: skip
        if self.place_on is not None:
            n = len(self.colours)
            if len(self.place_on) != n or any(not -1 <= t < n or t == k for k, t in enumerate(self.place_on)):
                raise ValueError(f"anchor place_on must give each of the {n} objects another object's index or -1, got {self.place_on}")
            if not self.held_m > 0:
                raise ValueError(f"anchor held_m must be positive, got {self.held_m}")
        if not self.compand_m >= 0:
            raise ValueError(f"anchor compand_m must be >= 0, got {self.compand_m}")
        if self.in_order and self.place_on is None:
            raise ValueError("anchor in_order needs place_on (the stacking order)")
        if self.latch_set and self.latch_fraction <= 0:
            raise ValueError("anchor latch_set needs latch_fraction > 0 (it latches set objects beside resting ones)")
        if self.held_3d and self.place_on is None:
            raise ValueError("anchor held_3d needs place_on (it says when a held object's destination anchors)")
        if self.held_offset and self.place_on is None:
            raise ValueError("anchor held_offset needs place_on (it shifts the destination's anchor by the held object's offset)")
        if not (0.0 <= self.latch_fraction <= 1.0 and self.latch_max_m > 0):
            raise ValueError(f"anchor latch_fraction must lie in [0, 1] and latch_max_m be positive, got {self.latch_fraction}, {self.latch_max_m}")

    @property
    def n_objects(self) -> int:
        return len(self.colours)

    @property
    def stacking_order(self) -> tuple[int, ...]:
        """The objects that have a destination, each after the one it is set on (by how many
        objects it stands on)."""
        place_on = self.place_on or ()

        def height(k: int) -> int:
            return 0 if place_on[k] < 0 else 1 + height(place_on[k])

        return tuple(sorted((k for k, d in enumerate(place_on) if d >= 0), key=height))

    @property
    def n_features(self) -> int:
        """The state columns the anchor adds: its one-hot colour and, with `offsets`, the objects' offsets."""
        return self.n_objects * (4 if self.offsets else 1)


def object_centroids(points: np.ndarray, rgb: np.ndarray, rule: AnchorRule) -> tuple[np.ndarray, np.ndarray]:
    """Clouds (B, N, 3) and their colours (B, N, 3) -> each object's centroid (B, K, 3) (NaN where
    it has no point) and point count (B, K)."""
    colours = np.asarray(rule.colours, dtype=float)
    member = np.linalg.norm(rgb[:, :, None, :] - colours[None, None], axis=-1) < rule.tolerance  # (B, N, K)
    counts = member.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        centroids = np.einsum("bnk,bnd->bkd", member, points.astype(float)) / counts[..., None]
    return centroids, counts


def pinch_reference(flange_pose: np.ndarray, rule: AnchorRule) -> np.ndarray:
    """Flange poses [p, R e_x, R e_y] (B, >=9) -> the pinch point's estimate p + R o (B, 3)."""
    R = rotation_from_6d(flange_pose[:, 3:9])
    return flange_pose[:, :3] + R @ np.asarray(rule.reference_m, dtype=float)


def resting_objects(centroids: np.ndarray, counts: np.ndarray, start: np.ndarray, start_counts: np.ndarray,
                    rule: AnchorRule) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Centroids and counts now and at the episode's start ((B, K, 3), (B, K)) -> which objects are
    visible and which of those are resting (module docstring), both (B, K)."""
    visible = counts >= rule.min_points
    start_z = np.where(start_counts >= rule.min_points, start[..., 2], np.inf)
    return visible, visible & (centroids[..., 2] <= start_z + rule.lift_m)


def set_objects(centroids: np.ndarray, visible: np.ndarray, resting: np.ndarray, reference: np.ndarray, rule: AnchorRule) -> np.ndarray:
    """Centroids (B, K, 3), visibility and rest (B, K) and pinch points (B, 3) -> the objects set on
    another (visible, not resting, out of the hand: at least `held_m` from the pinch point in 3D) (B, K)."""
    return visible & ~resting & (np.linalg.norm(np.nan_to_num(centroids) - reference[:, None], axis=-1) >= rule.held_m)


class LatchedCentroids:
    """Each object's centroid at the latest observation where it was resting and seen well, and
    with `latch_set` where it was set and seen best since (module docstring), for a batch of
    episodes observed step by step: `update` with every observation, in order, from the
    episode's first. NaN for an object not yet seen well."""

    def __init__(self, rule: AnchorRule) -> None:
        self.rule = rule
        self.centroids: np.ndarray | None = None
        self._start: tuple[np.ndarray, np.ndarray] | None = None
        self._set_best: np.ndarray | None = None

    def reset(self) -> None:
        self.centroids, self._start, self._set_best = None, None, None

    def update(self, points: np.ndarray, rgb: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
        """One observation's clouds and colours (B, N, 3), with `latch_set` its pinch points (B, 3)
        -> the latched centroids (B, K, 3)."""
        return self.observe(*object_centroids(points, rgb, self.rule), reference)

    def observe(self, centroids: np.ndarray, counts: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
        """`update` from the observation's object centroids and counts ((B, K, 3), (B, K))."""
        if self._start is None:
            self._start = (centroids, counts)
            self.centroids = np.full_like(centroids, np.nan)
            self._set_best = np.zeros(counts.shape, dtype=counts.dtype)
        visible, resting = resting_objects(centroids, counts, *self._start, self.rule)
        latch = resting & (counts >= self.rule.latch_fraction * self._start[1])
        if self.rule.latch_set:
            if reference is None:
                raise ValueError("this anchor rule latches set objects: LatchedCentroids needs the pinch points")
            placed = set_objects(centroids, visible, resting, reference, self.rule)
            best = np.where(placed, self._set_best, 0)
            seen_best = placed & (counts >= best)
            self._set_best = np.where(seen_best, counts, best)
            latch |= seen_best
        self.centroids = np.where(latch[..., None], centroids, self.centroids)
        return self.centroids


def latched_column(points: np.ndarray, rgb: np.ndarray, episode_index: np.ndarray, rule: AnchorRule,
                   chunk: int = 4096, flange_pose: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """Every frame's latched centroids (F, K, 3) for a table of clouds and colours (F, N, 3) whose
    frames are in order within each episode (`episode_index` (F,)), with `latch_set` their flange
    poses (F, >=9), as `LatchedCentroids` gives them at rollout."""
    if rule.latch_set and flange_pose is None:
        raise ValueError("this anchor rule latches set objects: latched_column needs the flange poses")
    reference = pinch_reference(flange_pose, rule) if rule.latch_set else None
    centroids = np.empty((len(points), rule.n_objects, 3))
    counts = np.empty((len(points), rule.n_objects), dtype=np.int64)
    for s in range(0, len(points), chunk):
        centroids[s : s + chunk], counts[s : s + chunk] = object_centroids(points[s : s + chunk], rgb[s : s + chunk], rule)
    out, latch = np.empty_like(centroids), LatchedCentroids(rule)
    for i in range(len(points)):
        if i == 0 or episode_index[i] != episode_index[i - 1]:
            latch.reset()
        out[i] = latch.observe(centroids[i : i + 1], counts[i : i + 1], None if reference is None else reference[i : i + 1])[0]
    return out


def next_to_move(centroids: np.ndarray, visible: np.ndarray, resting: np.ndarray, reference: np.ndarray,
                 rule: AnchorRule) -> np.ndarray:  # fmt: skip
    """Centroids (B, K, 3), visibility and rest (B, K) and pinch points (B, 3) -> the next object
    to move (module docstring, `in_order`) (B,), -1 where none is pending."""
    in_hand = np.linalg.norm(np.nan_to_num(centroids) - reference[:, None], axis=-1) < rule.held_m
    pending = visible & (resting | in_hand)
    nxt = np.full(len(centroids), -1)
    for k in reversed(rule.stacking_order):  # the first pending one in order wins
        nxt[pending[:, k]] = k
    return nxt


def choose_anchors(points: np.ndarray, rgb: np.ndarray, start_points: np.ndarray, start_rgb: np.ndarray,
                   flange_pose: np.ndarray, rule: AnchorRule, latched: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The anchor of each observation (module docstring): clouds and colours now (B, N, 3) and at
    the episode's start (B, N, 3), flange poses (B, >=9), with `rule.latch_fraction` the latched
    centroids (B, K, 3) -> anchor positions (B, 3) and the state columns it adds
    (B, `rule.n_features`): one-hot colour, then with `rule.offsets` the objects' offsets from the
    anchor."""
    if rule.latch_fraction > 0 and latched is None:
        raise ValueError("this anchor rule latches resting objects' centroids: choose_anchors needs their latched centroids")
    centroids, counts = object_centroids(points, rgb, rule)
    visible, resting = resting_objects(centroids, counts, *object_centroids(start_points, start_rgb, rule), rule)
    reference = pinch_reference(flange_pose, rule)
    distance = np.linalg.norm(np.nan_to_num(centroids[..., :2]) - reference[:, None, :2], axis=-1)
    candidates = np.where(resting.any(axis=1, keepdims=True), resting, visible)
    chosen = np.argmin(np.where(candidates, distance, np.inf), axis=1)
    found = candidates.any(axis=1)
    rows = np.arange(len(points))
    if rule.in_order:
        nxt = next_to_move(centroids, visible, resting, reference, rule)
        chosen, found = np.where(nxt >= 0, nxt, chosen), found | (nxt >= 0)
    if rule.place_on is not None:
        destination = np.asarray(rule.place_on)
        reach = np.linalg.norm(np.nan_to_num(centroids) - reference[:, None], axis=-1) if rule.held_3d else distance
        carrying = visible & ~resting & (reach < rule.held_m) & (destination >= 0)
        carrying &= visible[:, np.maximum(destination, 0)]  # its destination in view
        held = np.argmin(np.where(carrying, reach, np.inf), axis=1)
        placing = carrying.any(axis=1)
        chosen = np.where(placing, destination[held], chosen)
        found |= placing
    anchor = np.where(found[:, None], np.nan_to_num(centroids[rows, chosen]), 0.0)
    if rule.latch_fraction > 0:
        held_still = np.linalg.norm(latched[rows, chosen, :2] - anchor[:, :2], axis=-1) <= rule.latch_max_m  # False where NaN
        latchable = resting | set_objects(centroids, visible, resting, reference, rule) if rule.latch_set else resting
        anchor = np.where((found & latchable[rows, chosen] & held_still)[:, None], latched[rows, chosen], anchor)
    if rule.held_offset and rule.place_on is not None:
        in_hand = np.nan_to_num(centroids[rows, held, :2]) - reference[:, :2]
        anchor[:, :2] -= np.where(placing[:, None], in_hand, 0.0)
    onehot = np.zeros((len(points), rule.n_objects))
    onehot[rows[found], chosen[found]] = 1.0
    if not rule.offsets:
        return anchor, onehot
    offsets = np.where(visible[..., None], np.nan_to_num(centroids) - anchor[:, None, :], 0.0)
    return anchor, np.concatenate([onehot, offsets.reshape(len(points), -1)], axis=1)


def compand(x: np.ndarray, scale_m: float) -> np.ndarray:
    """Anchored positions (m) -> companded, s asinh(x / s) (module docstring); the identity at s = 0."""
    return scale_m * np.arcsinh(x / scale_m) if scale_m > 0 else x


def expand(y: np.ndarray, scale_m: float) -> np.ndarray:
    """The inverse of `compand`: s sinh(y / s)."""
    return scale_m * np.sinh(y / scale_m) if scale_m > 0 else y


def anchor_state(state: np.ndarray, anchor: np.ndarray, features: np.ndarray, compand_m: float = 0.0) -> np.ndarray:
    """Flange states (B, T, S) in the anchor's terms: positions (columns 0-2) minus the anchor (B, 3),
    companded with `compand_m`, its state columns (B, F) appended to every step."""
    state = state.copy()
    state[..., :3] = compand(state[..., :3] - anchor[:, None, :], compand_m)
    features = np.broadcast_to(features[:, None, :], (*state.shape[:2], features.shape[1]))
    return np.concatenate([state, features.astype(state.dtype)], axis=-1)


def anchor_window(state: np.ndarray, action: np.ndarray, anchor: np.ndarray, features: np.ndarray,
                  compand_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Flange-space windows, states (B, T, S) and actions (B, H, A), in the anchor's terms
    (`anchor_state`; the actions' positions minus the anchor, companded, too)."""
    action = action.copy()
    action[..., :3] = compand(action[..., :3] - anchor[:, None, :], compand_m)
    return anchor_state(state, anchor, features, compand_m), action


def reanchor_normalised(y: np.ndarray, old: np.ndarray, new: np.ndarray, low: np.ndarray, high: np.ndarray,
                        compand_m: float = 0.0) -> np.ndarray:  # fmt: skip
    """Anchored positions (B, T, 3), min-max normalised to [-1, 1] over [low, high] (3,), relative
    to anchors `old` (B, 3) -> the same positions relative to `new`, normalised alike."""
    span = high - low
    x = expand((y + 1) / 2 * span + low, compand_m) + old[:, None]
    return (compand(x - new[:, None], compand_m) - low) / span * 2 - 1


def anchor_batch(batch: dict, rule: AnchorRule) -> tuple[dict, np.ndarray]:
    """A copy of a raw (unnormalised) flange-space batch of windows (torch tensors) in its anchors'
    terms, and the anchors (B, 3): each window's anchor chosen from its last observation's cloud
    and the episode's first (`.episode_start`) (and its latched centroids, `LATCHED_CENTROIDS`,
    with a latching rule), its state and action positions taken relative to it (companded with
    the rule's `compand_m`), its state given the anchor's columns (`anchor_window`)."""
    import torch

    from vihateleop_policy.configuration_vitac import ACTION, LATCHED_CENTROIDS, POINT_CLOUD, POINT_RGB, SCENE_CLOUD, SCENE_RGB, STATE

    state = batch[STATE].numpy()
    latched = batch[LATCHED_CENTROIDS].numpy() if LATCHED_CENTROIDS in batch else None
    anchor, features = choose_anchors(batch[POINT_CLOUD][:, -1].numpy(), batch[POINT_RGB][:, -1].numpy(),
                                    batch[SCENE_CLOUD].numpy(), batch[SCENE_RGB].numpy(), state[:, -1], rule, latched)  # fmt: skip
    state, action = anchor_window(state, batch[ACTION].numpy(), anchor, features, rule.compand_m)
    return {**batch, STATE: torch.from_numpy(state), ACTION: torch.from_numpy(action)}, anchor


def anchored_statistics(dataset, frames: np.ndarray, rule: AnchorRule, chunk: int = 2048) -> dict:
    """Min, max, mean and std of the anchored state (S + F,) and action (A,) over the windows of
    `frames` of a flange-space `WindowDataset`: the statistics the policy normalises by."""
    import torch

    from vihateleop_policy.configuration_vitac import ACTION, STATE

    sums: dict[str, list] = {STATE: [], ACTION: []}
    for start in range(0, len(frames), chunk):
        batch, _ = anchor_batch(dataset.batch(frames[start : start + chunk]), rule)
        for key in sums:
            rows = batch[key].numpy().reshape(-1, batch[key].shape[-1]).astype(np.float64)
            sums[key].append((rows.min(0), rows.max(0), rows.sum(0), (rows**2).sum(0), len(rows)))
    out = {}
    for key, parts in sums.items():
        n = sum(p[4] for p in parts)
        mean = sum(p[2] for p in parts) / n
        std = np.sqrt(np.maximum(sum(p[3] for p in parts) / n - mean**2, 0.0))
        stats = {"min": np.min([p[0] for p in parts], axis=0), "max": np.max([p[1] for p in parts], axis=0), "mean": mean, "std": std}
        out[key] = {s: torch.as_tensor(v, dtype=torch.float32) for s, v in stats.items()}
    return out
