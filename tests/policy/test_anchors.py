"""Object anchors: the cube each observation's positions are taken from on real CubeStack operator
episodes (full teleop stack), the windows in its terms, an anchored policy trained and rolled out."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import vihateleop_envs
from vihateleop_envs.demos.collect import collect
from vihateleop_envs.demos.convert import convert
from vihateleop_envs.demos.format import episode_path, read_episode
from vihateleop_envs.tasks import privileged_layout
from vihateleop_envs.tasks.cube_stack import COLOURS, CUBES
from vihateleop_policy.action_space import FLANGE_ACTION_DIM, FlangeKinematics
from vihateleop_policy.anchors import (
    AnchorRule, LatchedCentroids, anchor_batch, anchor_window, choose_anchors, compand, expand, latched_column, object_centroids,
    pinch_reference, reanchor_normalised,
)
from vihateleop_policy.configuration_vitac import ACTION, LATCHED_CENTROIDS, STATE
from vihateleop_policy.rollout import PolicyRunner, run_episodes
from vihateleop_policy.trace import trace_episode
from vihateleop_policy.training import TrainConfig, Trainer, TrainingError

pytestmark = pytest.mark.slow
RULE = AnchorRule(tuple(COLOURS[name][:3] for name in CUBES))
TINY = dict(point_encoder_dims=(16,), point_feature_dim=16, state_feature_dim=8, down_dims=(16, 32), kernel_size=3, n_groups=4,
            diffusion_step_embed_dim=16, num_visual_points=64, action_space="flange", flange_state_arm_joints=False,
            point_colour=True, scene_context=True, n_obs_steps=1, horizon=8, n_action_steps=4,
            object_anchor_colours=[list(COLOURS[name][:3]) for name in CUBES])  # fmt: skip


@pytest.fixture(scope="module")
def cube_demos(tmp_path_factory):
    """Two real CubeStack operator demonstrations, raw and as a LeRobot dataset."""
    root = tmp_path_factory.mktemp("anchors")
    collect("CubeStack", 2, root / "raw", seed=0, source="operator", progress=False)
    convert(root / "raw", root / "data", progress=False)
    return root


def first_episode(root) -> tuple[dict, np.ndarray, dict[str, np.ndarray]]:
    """The first demonstration's arrays, its true pinch point (T, 3) and each cube's true centre (T, 3)."""
    arrays = read_episode(episode_path(root / "raw", 0)).arrays
    truth = arrays["observation.privileged_state"]
    return arrays, truth[:, 0:3], {name: truth[:, privileged_layout("CubeStack", f"{name}_cube")[0]] for name in CUBES}


def test_the_anchor_is_the_cube_approached_then_the_cube_it_is_set_on(cube_demos):
    arrays, pinch, centre = first_episode(cube_demos)
    cloud, rgb = arrays["observation.point_cloud"], arrays["observation.point_cloud_rgb"]
    T = len(cloud)
    centroids, counts = object_centroids(cloud[:1], rgb[:1], RULE)
    for k, name in enumerate(CUBES):  # each cube's visible faces: their centroid lies on the cube, near its centre
        assert counts[0, k] > 50
        assert np.linalg.norm(centroids[0, k] - centre[name][0]) < 0.02
    flange = FlangeKinematics().state(arrays["observation.agent_pos"].astype(float), arm_joints=False)
    anchor, onehot = choose_anchors(cloud, rgb, np.repeat(cloud[:1], T, 0), np.repeat(rgb[:1], T, 0), flange, RULE)
    assert onehot.shape == (T, len(CUBES)) and np.all(onehot.sum(1) == 1)
    chosen = onehot.argmax(1)
    blue, red = CUBES.index("blue"), CUBES.index("red")
    descending = (np.linalg.norm((pinch - centre["blue"])[:, :2], axis=1) < 0.04) & (centre["blue"][:, 2] < 0.03)
    descending &= (pinch - centre["blue"])[:, 2] < 0.08
    assert descending.sum() > 5 and np.all(chosen[descending] == blue)  # the cube to take hold of
    assert np.linalg.norm((anchor - centre["blue"])[descending, :2], axis=1).max() < 0.02
    carried = (centre["blue"][:, 2] > 0.045) & (np.linalg.norm(pinch - centre["blue"], axis=1) < 0.03)
    over_red = carried & (np.linalg.norm((centre["blue"] - centre["red"])[:, :2], axis=1) < 0.03)
    assert over_red.sum() > 5 and np.all(chosen[over_red] == red)  # the cube to set it on, not the one held
    placing = AnchorRule(RULE.colours, place_on=(-1, red, blue))
    _, onehot = choose_anchors(cloud, rgb, np.repeat(cloud[:1], T, 0), np.repeat(rgb[:1], T, 0), flange, placing)
    assert carried.sum() > 20 and np.all(onehot[carried].argmax(1) == red)  # the whole carry, from the lift on


def test_the_rule_skips_lifted_objects_and_windows_add_back_to_the_positions():
    """Synthetic clouds: a lifted nearer object yields to a resting farther one; none visible gives
    the origin; anchored windows plus the anchor are the windows."""
    rule = AnchorRule(((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)), reference_m=(0.0, 0.0, 0.0))
    red, blue = np.array([0.5, 0.0, 0.03]), np.array([0.6, 0.0, 0.03])
    start = np.concatenate([np.repeat(red[None], 5, 0), np.repeat(blue[None], 5, 0)])[None]
    colours = np.concatenate([np.tile([1.0, 0, 0], (5, 1)), np.tile([0, 0, 1.0], (5, 1))])[None]
    flange = np.zeros((1, 9))
    flange[0, :3], flange[0, 3], flange[0, 7] = [0.51, 0.0, 0.3], 1.0, 1.0  # identity rotation, over red
    anchor, onehot = choose_anchors(start, colours, start, colours, flange, rule)
    np.testing.assert_allclose(anchor[0], red)
    np.testing.assert_array_equal(onehot[0], [1, 0])
    lifted = start.copy()
    lifted[0, :5, 2] += 0.03  # red held 3 cm up
    anchor, onehot = choose_anchors(lifted, colours, start, colours, flange, rule)
    np.testing.assert_allclose(anchor[0], blue)
    grey = np.full_like(colours, 0.5)
    anchor, onehot = choose_anchors(start, grey, start, grey, flange, rule)
    np.testing.assert_array_equal(anchor[0], 0.0)
    np.testing.assert_array_equal(onehot[0], [0, 0])
    state, action = np.random.default_rng(0).normal(size=(1, 2, 25)), np.random.default_rng(1).normal(size=(1, 8, 25))
    a_state, a_action = anchor_window(state, action, blue[None], np.array([[0.0, 1.0]]))
    np.testing.assert_allclose(a_state[..., :3] + blue, state[..., :3])
    np.testing.assert_allclose(a_action[..., :3] + blue, action[..., :3])
    np.testing.assert_array_equal(a_state[..., 3:25], state[..., 3:])
    np.testing.assert_array_equal(a_action[..., 3:], action[..., 3:])
    np.testing.assert_array_equal(a_state[..., 25:], [[[0, 1], [0, 1]]])
    with_offsets = AnchorRule(rule.colours, reference_m=(0.0, 0.0, 0.0), offsets=True)
    anchor, features = choose_anchors(lifted, colours, start, colours, flange, with_offsets)
    assert with_offsets.n_features == features.shape[1] == 8
    np.testing.assert_array_equal(features[0, :2], [0, 1])  # blue's colour, then red's and blue's offsets from blue
    np.testing.assert_allclose(features[0, 2:].reshape(2, 3), [red + [0, 0, 0.03] - blue, [0, 0, 0]], atol=1e-12)
    with pytest.raises(ValueError, match="RGB triples"):
        AnchorRule(((1.0, 0.0),))


def test_companded_positions_are_finest_near_the_anchor_and_move_to_a_new_anchor_exactly():
    """s asinh(x / s): inverted by `expand`, slope 1 at the anchor and 1/10 at 10 s; anchored
    windows expanded plus the anchor are the windows; normalised predictions moved to a new anchor
    decode to the same positions (linear at s = 0: by 2 d / range)."""
    x = np.linspace(-0.5, 0.5, 101)
    np.testing.assert_allclose(expand(compand(x, 0.05), 0.05), x, atol=1e-12)
    h = 1e-7
    slope = (compand(np.array([h, 0.5 + h]), 0.05) - compand(np.array([-h, 0.5 - h]), 0.05)) / (2 * h)
    np.testing.assert_allclose(slope, [1.0, 1 / np.sqrt(1 + 100)], rtol=1e-6)
    np.testing.assert_array_equal(compand(x, 0.0), x)
    rng = np.random.default_rng(0)
    state, action, anchor = rng.normal(size=(2, 1, 25)), rng.normal(size=(2, 8, 25)), rng.normal(size=(2, 3))
    a_state, a_action = anchor_window(state, action, anchor, np.zeros((2, 3)), compand_m=0.05)
    np.testing.assert_allclose(expand(a_action[..., :3], 0.05) + anchor[:, None], action[..., :3])
    np.testing.assert_allclose(expand(a_state[..., :3], 0.05) + anchor[:, None], state[..., :3])
    low, high = np.array([-0.2, -0.4, 0.1]), np.array([0.2, 0.4, 0.6])
    y, old, new = rng.uniform(-1, 1, (2, 8, 3)), rng.normal(0, 0.05, (2, 3)), rng.normal(0, 0.05, (2, 3))

    def decoded(y, a, s):
        return expand((y + 1) / 2 * (high - low) + low, s) + a[:, None]

    for s in (0.0, 0.05):
        np.testing.assert_allclose(decoded(reanchor_normalised(y, old, new, low, high, s), new, s), decoded(y, old, s), atol=1e-12)
    np.testing.assert_allclose(reanchor_normalised(y, old, new, low, high), y + (2 * (old - new) / (high - low))[:, None], atol=1e-12)
    with pytest.raises(ValueError, match="compand_m"):
        AnchorRule(RULE.colours, compand_m=-0.01)


def test_a_held_object_is_anchored_to_its_destination_not_the_nearest_resting_one():
    """Synthetic clouds: blue, held 3 cm up beside yellow, anchors to red (its destination) with
    place_on and to yellow without; a red out of view, or a hand away from blue, falls back."""
    colours3 = ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (1.0, 1.0, 0.0))
    centres = np.array([[0.5, 0.0, 0.03], [0.66, 0.0, 0.03], [0.7, 0.0, 0.03]])
    start = np.repeat(centres, 5, 0)[None]
    colours = np.repeat(np.array(colours3), 5, 0)[None]
    carried = start.copy()
    carried[0, 5:10, 2] += 0.03

    def flange_at(x: float) -> np.ndarray:
        flange = np.zeros((1, 9))
        flange[0, :3], flange[0, 3], flange[0, 7] = [x, 0.0, 0.3], 1.0, 1.0
        return flange

    nearest = AnchorRule(colours3, reference_m=(0.0, 0.0, 0.0))
    placing = AnchorRule(colours3, reference_m=(0.0, 0.0, 0.0), place_on=(-1, 0, 1))
    assert choose_anchors(carried, colours, start, colours, flange_at(0.66), nearest)[1][0].tolist() == [0, 0, 1]
    anchor, onehot = choose_anchors(carried, colours, start, colours, flange_at(0.66), placing)
    np.testing.assert_allclose(anchor[0], centres[0])
    assert onehot[0].tolist() == [1, 0, 0]
    red_hidden = colours.copy()
    red_hidden[0, :5] = 0.5
    assert choose_anchors(carried, red_hidden, start, colours, flange_at(0.66), placing)[1][0].tolist() == [0, 0, 1]
    assert choose_anchors(carried, colours, start, colours, flange_at(0.52), placing)[1][0].tolist() == [1, 0, 0]
    assert choose_anchors(carried, colours, start, colours, flange_at(0.72), placing)[1][0].tolist() == [0, 0, 1]  # 6 cm off blue
    for bad in ((0, 0, 1), (-1, 0), (-1, 3, 1)):
        with pytest.raises(ValueError, match="place_on"):
            AnchorRule(colours3, place_on=bad)


def test_in_order_the_anchor_is_the_next_cube_to_move_wherever_the_hand_starts(cube_demos):
    """Real episode: the hand starts nearest red, yet in stacking order blue is the anchor from the
    first frame until it is taken; red while it is carried and set down; yellow from when the hand
    has left the tower until it is taken."""
    arrays, pinch, centre = first_episode(cube_demos)
    cloud, rgb = arrays["observation.point_cloud"], arrays["observation.point_cloud_rgb"]
    T = len(cloud)
    red, blue, yellow = (CUBES.index(c) for c in ("red", "blue", "yellow"))
    flange = FlangeKinematics().state(arrays["observation.agent_pos"].astype(float), arm_joints=False)
    start = (np.repeat(cloud[:1], T, 0), np.repeat(rgb[:1], T, 0))
    nearest = choose_anchors(cloud, rgb, *start, flange, AnchorRule(RULE.colours, place_on=(-1, red, blue)))[1].argmax(1)
    ordered = choose_anchors(cloud, rgb, *start, flange, AnchorRule(RULE.colours, place_on=(-1, red, blue), in_order=True))[1].argmax(1)
    assert nearest[0] == red  # the hand starts nearest red
    blue_up = np.flatnonzero(centre["blue"][:, 2] > 0.045)[0]
    assert np.all(ordered[:blue_up - 5] == blue)
    blue_set = centre["blue"][:, 2] > 0.07  # on red
    yellow_up = np.flatnonzero(centre["yellow"][:, 2] > 0.045)[0]
    left_tower = blue_set & (np.linalg.norm((pinch - centre["blue"])[:, :2], axis=1) > 0.1) & (np.arange(T) < yellow_up - 5)
    assert left_tower.sum() > 20 and np.all(ordered[left_tower] == yellow)
    carried = (centre["blue"][:, 2] > 0.045) & (np.linalg.norm(pinch - centre["blue"], axis=1) < 0.03)
    assert np.all(ordered[carried] == red)


COLOURS3 = ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (1.0, 1.0, 0.0))
"""Synthetic scenes: red, blue and yellow objects of five points each, all at their centres."""
START3 = np.repeat(np.array([[0.5, 0.0, 0.03], [0.66, 0.0, 0.03], [0.7, 0.2, 0.03]]), 5, 0)[None]
RGB3 = np.repeat(np.array(COLOURS3), 5, 0)[None]


def synthetic_anchor(rule: AnchorRule, cloud: np.ndarray, rgb: np.ndarray, pinch) -> int:
    """The anchor's index for one synthetic scene (after START3) with the pinch point at `pinch`."""
    flange = np.zeros((1, 9))
    flange[0, :3], flange[0, 3], flange[0, 7] = pinch, 1.0, 1.0
    return int(choose_anchors(cloud, rgb, START3, RGB3, flange, rule)[1][0].argmax())


def test_in_order_a_cube_off_the_table_and_out_of_the_hand_is_done():
    """Synthetic: blue (order: blue on red, yellow on blue) is next while it rests on the table or
    sits in the hand; raised and away from the hand, or hidden, it is done and yellow is next (once
    the hand is no longer over it: until then it counts as carried, anchored at its destination)."""
    rule = AnchorRule(COLOURS3, reference_m=(0.0, 0.0, 0.0), place_on=(-1, 0, 1), in_order=True)
    assert rule.stacking_order == (1, 2)
    assert AnchorRule(COLOURS3, place_on=(2, -1, 1)).stacking_order == (2, 0)
    assert synthetic_anchor(rule, START3, RGB3, [0.5, 0.0, 0.2]) == 1  # over red, blue resting: blue
    stacked = START3.copy()
    stacked[0, 5:10] = START3[0, 0] + [0.0, 0.0, 0.05]
    assert synthetic_anchor(rule, stacked, RGB3, stacked[0, 5] + [0.0, 0.0, 0.01]) == 0  # blue in the hand over red: its destination
    assert synthetic_anchor(rule, stacked, RGB3, stacked[0, 5] + [0.0, 0.0, 0.1]) == 0  # let go, straight above: still its destination's
    assert synthetic_anchor(rule, stacked, RGB3, [0.6, 0.1, 0.15]) == 2  # the hand gone from the tower: yellow
    hidden = RGB3.copy()
    hidden[0, 5:10] = 0.5
    assert synthetic_anchor(rule, START3, hidden, [0.5, 0.0, 0.2]) == 2
    with pytest.raises(ValueError, match="in_order needs place_on"):
        AnchorRule(COLOURS3, in_order=True)


def test_held_in_3d_the_carry_ends_as_the_hand_rises_and_the_top_cube_anchors_on_its_support():
    """Synthetic: measured in 3D, blue let go on red stops being carried once the hand rises 4 cm,
    and yellow carried over the tower is anchored on blue even where blue's centroid is nearer the
    pinch point in the table plane (the plane rule then takes blue for the held cube: red), and
    where blue too is within 4 cm of the pinch point (the nearer in 3D is the held one)."""
    plane = AnchorRule(COLOURS3, reference_m=(0.0, 0.0, 0.0), place_on=(-1, 0, 1), in_order=True)
    full = AnchorRule(COLOURS3, reference_m=(0.0, 0.0, 0.0), place_on=(-1, 0, 1), in_order=True, held_3d=True)
    stacked = START3.copy()
    stacked[0, 5:10] = START3[0, 0] + [0.0, 0.0, 0.05]
    above = stacked[0, 5] + [0.0, 0.0, 0.01]
    assert synthetic_anchor(full, stacked, RGB3, above) == synthetic_anchor(plane, stacked, RGB3, above) == 0  # in the hand
    risen = stacked[0, 5] + [0.0, 0.0, 0.06]
    assert synthetic_anchor(plane, stacked, RGB3, risen) == 0 and synthetic_anchor(full, stacked, RGB3, risen) == 2
    tower = stacked.copy()
    tower[0, 10:15] = stacked[0, 5] + [0.004, 0.0, 0.06]  # yellow in the hand, 1 cm over its place, 4 mm off
    pinch = tower[0, 10]
    assert synthetic_anchor(plane, tower, RGB3, pinch + [-0.003, 0.0, 0.0]) == 0  # blue's axis nearer: "blue held"
    assert synthetic_anchor(full, tower, RGB3, pinch + [-0.003, 0.0, 0.0]) == 1
    pressed = tower.copy()
    pressed[0, 10:15] -= [0.0, 0.0, 0.025]  # yellow pushed onto blue: blue too within 4 cm, yellow nearer
    assert synthetic_anchor(full, pressed, RGB3, pressed[0, 10] + [-0.003, 0.0, 0.0]) == 1
    with pytest.raises(ValueError, match="held_3d needs place_on"):
        AnchorRule(COLOURS3, held_3d=True)


def test_with_the_held_offset_the_carry_is_anchored_where_the_cube_not_the_hand_is_over_its_place():
    """Synthetic: blue carried 3 cm over the table, wherever it sits in the hand, is anchored so that
    the pinch point's anchored position is blue's offset from red in the table plane (zero when
    blue is over red); the anchor's height stays red's, and with nothing held it is unchanged."""
    plain = AnchorRule(COLOURS3, reference_m=(0.0, 0.0, 0.0), place_on=(-1, 0, 1), in_order=True, held_3d=True)
    shifted = AnchorRule(COLOURS3, reference_m=(0.0, 0.0, 0.0), place_on=(-1, 0, 1), in_order=True, held_3d=True, held_offset=True)
    red = START3[0, 0]
    for blue_over_red_m in ([0.0, 0.0], [0.012, -0.005]):
        for in_hand_m in ([0.0, 0.0, -0.01], [0.006, -0.004, -0.012], [-0.009, 0.003, -0.008]):
            carried = START3.copy()
            blue = red + [*blue_over_red_m, 0.03]
            carried[0, 5:10] = blue
            flange = np.zeros((1, 9))
            flange[0, :3], flange[0, 3], flange[0, 7] = blue - np.asarray(in_hand_m), 1.0, 1.0
            anchor, features = choose_anchors(carried, RGB3, START3, RGB3, flange, shifted)
            assert features[0].argmax() == 0  # red, blue's destination
            np.testing.assert_allclose((flange[0, :2] - anchor[0, :2]), blue_over_red_m, atol=1e-12)
            assert anchor[0, 2] == pytest.approx(red[2])
            np.testing.assert_allclose(choose_anchors(carried, RGB3, START3, RGB3, flange, plain)[0][0], red)
    flange = np.zeros((1, 9))
    flange[0, :3], flange[0, 3], flange[0, 7] = [0.6, 0.1, 0.2], 1.0, 1.0  # nothing in the hand
    np.testing.assert_array_equal(choose_anchors(START3, RGB3, START3, RGB3, flange, shifted)[0],
                                  choose_anchors(START3, RGB3, START3, RGB3, flange, plain)[0])  # fmt: skip
    with pytest.raises(ValueError, match="held_offset needs place_on"):
        AnchorRule(COLOURS3, held_offset=True)


def test_a_latched_anchor_keeps_the_occluded_cubes_centroid_as_last_seen_well(cube_demos):
    """Real episode: while blue is held over red, red's visible centroid moves (blue hides its top);
    its latched centroid stays put, within 5 mm of where red was first seen; the column the data loader
    builds is the rollout's step-by-step latch; objects not resting anchor as seen."""
    arrays = read_episode(episode_path(cube_demos / "raw", 0)).arrays
    truth = arrays["observation.privileged_state"]
    pinch, blue_c, red_c = truth[:, 0:3], *(truth[:, privileged_layout("CubeStack", f"{c}_cube")[0]] for c in ("blue", "red"))
    cloud, rgb = arrays["observation.point_cloud"], arrays["observation.point_cloud_rgb"]
    T, red, blue = len(cloud), CUBES.index("red"), CUBES.index("blue")
    placing = AnchorRule(RULE.colours, place_on=(-1, red, blue))
    latching = AnchorRule(RULE.colours, place_on=(-1, red, blue), latch_fraction=0.35)
    latch = LatchedCentroids(latching)
    stepwise = np.stack([latch.update(cloud[t : t + 1], rgb[t : t + 1])[0] for t in range(T)])
    column = latched_column(cloud, rgb, np.zeros(T, dtype=int), latching)
    np.testing.assert_array_equal(column, stepwise)
    flange = FlangeKinematics().state(arrays["observation.agent_pos"].astype(float), arm_joints=False)
    start = (np.repeat(cloud[:1], T, 0), np.repeat(rgb[:1], T, 0))
    seen, onehot = choose_anchors(cloud, rgb, *start, flange, placing)
    latched, onehot_latched = choose_anchors(cloud, rgb, *start, flange, latching, column)
    np.testing.assert_array_equal(onehot_latched, onehot)  # the same object, maybe another position
    over_red = (blue_c[:, 2] > 0.045) & (np.linalg.norm(pinch - blue_c, axis=1) < 0.03)
    over_red &= np.linalg.norm((blue_c - red_c)[:, :2], axis=1) < 0.03
    assert over_red.sum() > 5 and np.all(onehot[over_red].argmax(1) == red)
    first = object_centroids(cloud[:1], rgb[:1], RULE)[0][0, red]
    moved = np.linalg.norm((seen - first)[over_red, :2], axis=1)
    held = np.linalg.norm((latched - first)[over_red, :2], axis=1)
    assert held.max() < 0.005 and np.ptp(held) < 0.001  # seen well before blue came over it
    assert moved.max() > 2 * held.max() + 0.002 and np.ptp(moved) > 0.005
    not_resting = onehot.argmax(1) == blue
    not_resting &= blue_c[:, 2] > 0.045  # blue stacked or held: yellow's destination, anchored as seen
    np.testing.assert_array_equal(latched[not_resting], seen[not_resting])
    with pytest.raises(ValueError, match="latched centroids"):
        choose_anchors(cloud[:1], rgb[:1], *start, flange[:1], latching)


def test_a_latched_centroid_is_dropped_when_the_object_has_moved():
    """Synthetic: a cube seen well, then by 3 points (occluded): the anchor stays where it was seen
    well when the few points lie 1 cm off, follows them 3 cm off (pushed)."""
    rule = AnchorRule(((1.0, 0.0, 0.0),), reference_m=(0.0, 0.0, 0.0), latch_fraction=0.5)
    cube = np.array([0.5, 0.0, 0.03])
    well = np.repeat(cube[None], 10, 0)[None]
    colours = np.tile([1.0, 0, 0], (10, 1))[None]
    flange = np.zeros((1, 9))
    flange[0, :3], flange[0, 3], flange[0, 7] = [0.5, 0.0, 0.3], 1.0, 1.0
    for shift, expected in ((0.01, cube), (0.03, cube + [0.03, 0, 0])):
        latch = LatchedCentroids(rule)
        latch.update(well, colours)
        few = well.copy()
        few[0, :3, 0] += shift
        hidden = colours.copy()
        hidden[0, 3:] = 0.5
        latched = latch.update(few, hidden)
        np.testing.assert_allclose(latched[0, 0], cube)  # 3 of 10 points: not seen well
        np.testing.assert_allclose(choose_anchors(few, hidden, well, colours, flange, rule, latched)[0][0], expected)
    for bad in (dict(latch_fraction=1.5), dict(latch_fraction=0.5, latch_max_m=0.0)):
        with pytest.raises(ValueError, match="latch_fraction"):
            AnchorRule(rule.colours, **bad)


def test_a_set_cube_is_latched_where_it_showed_the_most_points_since_it_was_set():
    """Synthetic: blue set on red, seen by 5 points, then by 3 of them lying 5 mm off (yellow coming
    over it): with `latch_set` its latched centroid stays at the 5 points' and anchors yellow's
    carry; 5 points again, 4 mm away, replace it; taken back into the hand and set again, it is
    latched anew. Without `latch_set`, a set cube is never latched."""
    rule = AnchorRule(COLOURS3, reference_m=(0.0, 0.0, 0.0), place_on=(-1, 0, 1), in_order=True, held_3d=True,
                      latch_fraction=0.35, latch_set=True)  # fmt: skip
    blue_on_red = START3[0, 0] + [0.0, 0.0, 0.05]
    stacked = START3.copy()
    stacked[0, 5:10] = blue_on_red
    away = np.array([[0.6, 0.2, 0.2]])
    latch = LatchedCentroids(rule)
    latch.update(START3, RGB3, away)
    np.testing.assert_allclose(latch.update(stacked, RGB3, away)[0, 1], blue_on_red)
    occluded, hidden = stacked.copy(), RGB3.copy()
    occluded[0, 5:8] += [0.005, 0.0, 0.0]
    hidden[0, 8:10] = 0.5
    tower = occluded.copy()
    tower[0, 10:15] = blue_on_red + [0.0, 0.0, 0.06]  # yellow carried 1 cm over its place
    pinch = tower[0, 10]
    latched = latch.update(tower, hidden, pinch[None])
    np.testing.assert_allclose(latched[0, 1], blue_on_red)  # 3 points: not its best since it was set
    flange = np.zeros((1, 9))
    flange[0, :3], flange[0, 3], flange[0, 7] = pinch, 1.0, 1.0
    np.testing.assert_allclose(choose_anchors(tower, hidden, START3, RGB3, flange, rule, latched)[0][0], blue_on_red)
    seen = AnchorRule(COLOURS3, reference_m=(0.0, 0.0, 0.0), place_on=(-1, 0, 1), in_order=True, held_3d=True, latch_fraction=0.35)
    plain = LatchedCentroids(seen)
    for cloud, colours in ((START3, RGB3), (stacked, RGB3), (tower, hidden)):
        plain.update(cloud, colours)
    np.testing.assert_allclose(choose_anchors(tower, hidden, START3, RGB3, flange, seen, plain.centroids)[0][0],
                               blue_on_red + [0.005, 0.0, 0.0])  # as seen: the 3 points' mean  # fmt: skip
    moved = stacked.copy()
    moved[0, 5:10] += [0.004, 0.0, 0.0]
    np.testing.assert_allclose(latch.update(moved, RGB3, away)[0, 1], blue_on_red + [0.004, 0.0, 0.0])  # 5 points again
    latch.update(moved, RGB3, moved[0, 5:6])  # in the hand: not set
    np.testing.assert_allclose(latch.update(occluded, hidden, away)[0, 1], blue_on_red + [0.005, 0.0, 0.0])  # set again: anew
    with pytest.raises(ValueError, match="needs the pinch points"):
        LatchedCentroids(rule).update(START3, RGB3)
    with pytest.raises(ValueError, match="latch_set needs latch_fraction"):
        AnchorRule(COLOURS3, place_on=(-1, 0, 1), latch_set=True)


def position_range(trainer: Trainer) -> torch.Tensor:
    """The range (max - min) the trainer's policy normalises its action positions over."""
    from lerobot.processor import UnnormalizerProcessorStep

    stats = next(step for step in trainer.postprocessor.steps if isinstance(step, UnnormalizerProcessorStep)).stats[ACTION]
    return torch.as_tensor(stats["max"][:3] - stats["min"][:3])


def test_an_anchored_policy_trains_on_anchored_windows_and_acts_in_the_env(cube_demos, tmp_path):
    train = TrainConfig(steps=4, batch_size=8, checkpoint_every=4, log_every=2, holdout_episodes=1)
    trainer = Trainer(cube_demos / "data", tmp_path / "run", "vision", TINY, train, "cpu")
    assert trainer.policy_cfg.input_features[STATE].shape == (FLANGE_ACTION_DIM + len(CUBES),)
    batch, anchor = anchor_batch(trainer.dataset.batch(trainer.train_frames[::7]), trainer.policy_cfg.anchor_rule)
    raw = trainer.dataset.batch(trainer.train_frames[::7])
    torch.testing.assert_close(batch[ACTION][..., :3] + torch.from_numpy(anchor).float()[:, None], raw[ACTION][..., :3])
    normalised = trainer.preprocessor(batch)
    for key in (STATE, ACTION):  # the statistics are the anchored windows'
        assert normalised[key].abs().max() <= 1 + 1e-5
    trainer.run(progress=False)
    assert np.isfinite(trainer.validation[-1]["flange_mm"])
    [result] = run_episodes(tmp_path / "run" / "final", "CubeStack", 1, seed=1000, workers=1, progress=False, max_steps=24)
    assert result.n_steps == 24  # six chunks, each anchored anew
    runner = PolicyRunner(tmp_path / "run" / "final", 1)
    env = gym.make(vihateleop_envs.env_id("CubeStack"), include_privileged_state=True)
    obs, _ = env.reset(seed=1000)
    runner.reset([1000])
    assert runner.anchor_objects is None  # no chunk yet
    runner.act({k: v[None] for k, v in obs.items()})
    reference = pinch_reference(FlangeKinematics().state(obs["agent_pos"][None]), RULE)[0]
    cubes = [obs["privileged_state"][privileged_layout("CubeStack", f"{c}_cube")[0]] for c in CUBES]
    nearest = int(np.argmin([np.linalg.norm((c - reference)[:2]) for c in cubes]))  # all resting at the start
    assert runner.anchor_objects.tolist() == [nearest]
    env.close()
    offsets = Trainer(cube_demos / "data", tmp_path / "offsets", "vision", TINY | dict(object_anchor_offsets=True),
                      TrainConfig(steps=1, batch_size=8, holdout_episodes=1), "cpu")  # fmt: skip
    assert offsets.policy_cfg.input_features[STATE].shape == (FLANGE_ACTION_DIM + 4 * len(CUBES),)
    latching = Trainer(cube_demos / "data", tmp_path / "latched", "vision", TINY | dict(object_anchor_latch_fraction=0.35),
                       TrainConfig(steps=2, batch_size=8, checkpoint_every=2, holdout_episodes=1), "cpu")  # fmt: skip
    frames = latching.train_frames[::7]
    column = latching.dataset.batch(frames)[LATCHED_CENTROIDS].numpy()
    episode = latching.dataset.arrays["episode_index"]
    a = latching.dataset.arrays
    expected = latched_column(a["observation.point_cloud"], a["observation.point_cloud_rgb"], episode, latching.policy_cfg.anchor_rule)
    np.testing.assert_array_equal(column, expected[frames])
    latching.run(progress=False)
    [result] = run_episodes(tmp_path / "latched" / "final", "CubeStack", 1, seed=1000, workers=1, progress=False, max_steps=8)
    assert result.n_steps == 8
    set_latching = TINY | dict(object_anchor_latch_fraction=0.35, object_anchor_place_on=[-1, 0, 1], object_anchor_held_3d=True,
                               object_anchor_latch_set=True, object_anchor_held_offset=True)  # fmt: skip
    latching_set = Trainer(cube_demos / "data", tmp_path / "latched_set", "vision", set_latching,
                           TrainConfig(steps=2, batch_size=8, checkpoint_every=2, holdout_episodes=1), "cpu")  # fmt: skip
    a, rule = latching_set.dataset.arrays, latching_set.policy_cfg.anchor_rule
    column = latched_column(a["observation.point_cloud"], a["observation.point_cloud_rgb"], episode, rule, flange_pose=a[STATE])
    blue = CUBES.index("blue")
    assert not np.allclose(column[:, blue], expected[:, blue], equal_nan=True)  # blue on red is latched too
    latching_set.run(progress=False)
    [result] = run_episodes(tmp_path / "latched_set" / "final", "CubeStack", 1, seed=1000, workers=1, progress=False, max_steps=8)
    assert result.n_steps == 8
    arrays, _ = trace_episode(tmp_path / "latched_set" / "final", "CubeStack", 1000, max_steps=8)  # the anchor, step by step
    assert arrays["anchor_m"].shape == (8, 3) and set(arrays["anchor_object"].tolist()) <= {-1, 0, 1, 2}
    within_chunk = ~arrays["chunk_start"][1:]
    np.testing.assert_array_equal(arrays["anchor_m"][1:][within_chunk], arrays["anchor_m"][:-1][within_chunk])
    companded = Trainer(cube_demos / "data", tmp_path / "companded", "vision", TINY | dict(object_anchor_compand_m=0.05),
                        TrainConfig(steps=2, batch_size=8, checkpoint_every=2, holdout_episodes=1), "cpu")  # fmt: skip
    assert torch.all(position_range(companded) < 0.8 * position_range(trainer))
    companded.run(progress=False)
    linear, expanded = trainer.validation[-1], companded.validation[-1]  # the same held-out frames, in mm either way
    assert expanded["flange_hold_still_mm"] == pytest.approx(linear["flange_hold_still_mm"], rel=1e-4)
    [result] = run_episodes(tmp_path / "companded" / "final", "CubeStack", 1, seed=1000, workers=1, progress=False, max_steps=24)
    assert result.n_steps == 24
    for bad, message in ((dict(object_anchor_in_order=True), "in_order needs place_on"), (dict(object_anchor_held_3d=True), "held_3d needs place_on")):
        with pytest.raises(TrainingError, match=message):
            Trainer(cube_demos / "data", tmp_path / "bad", "vision", TINY | bad, TrainConfig(steps=1, batch_size=8, holdout_episodes=1), "cpu")
    for bad in (dict(action_space="joints"), dict(n_obs_steps=2, horizon=8), dict(scene_context=False)):
        with pytest.raises(TrainingError, match="object_anchor_colours"):
            Trainer(cube_demos / "data", tmp_path / "bad", "vision", TINY | bad, TrainConfig(steps=1, batch_size=8, holdout_episodes=1), "cpu")
