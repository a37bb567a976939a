"""How a CubeStack policy's placings fail: which cube it lifts, where it sets the blue cube down.

    python scripts/cube_failures.py POLICY [--episodes 20] [--seed 5000 | --seeds S,S,..] [--blend-steps 4]
        [--inference-steps N] [--action-steps N] [--episode-noise] [--json out.json]
    python scripts/cube_failures.py --demos datasets/lerobot/CubeStack_operator_150 [--json out.json]
    python scripts/cube_failures.py --operator [--episodes 20] [--seed 5000] [--json out.json]
    python scripts/cube_failures.py RUN --open-loop CONFIG --demos DATASET [--frames 400] [--json out.json]

Rolls the policy out (batch of one, as `evaluate.py --workers 1` does) on seeds `seed ..` with the
ground-truth poses recorded (the env's privileged state; the policy does not see it) and
classifies each episode by what happened to the blue cube, the first to place:

- `wrong_cube`: the first cube lifted 2 cm was not blue;
- `never_lifted`: blue never rose 2 cm;
- `set_on_red`: blue ended on red within the task's 8 mm (its `stacked` term);
- `knocked_off`: blue left the hand set on red (within 8 mm of its axis, 5 mm of its stacked
  height) but did not stay there;
- `off_target`: blue came to rest lifted off the table (on red's edge, tilted) or on the table,
  more than 8 mm from red's axis: `blue_final_offset_mm` says how far;
- `still_held`: blue still in the hand at the end.

Also per episode: the closest blue came to red's axis while within 1 cm of its stacked height
(`closest_low_mm`: a descent that missed), and the seconds blue spent over red (within 3 cm of
its axis) more than 1 cm above its stacked height (`hover_s`: hovering without setting down),
and the median horizontal offset of blue's centre from the pinch point while it is carried
(`in_hand_offset_mm`: how far off centre the policy took hold), and how many times the pinch
point came down to blue before it rose (`blue_approaches`: more than 1, a grasp tried again).
Where blue left the hand (the last step it was within 4 cm of the pinch point, after a carry):
its horizontal offset from red's axis (`release_offset_mm`), its height above its stacked
height (`release_height_mm`: dropped high, or set down) and how far it had been carried from
where it started (`carry_mm`: a short carry is a cube let go near its start). For an anchored
policy, which cube anchored each step of the carry (`carry_anchor`: steps per colour): the cube
to set blue on is red. `--demos DATASET`
prints the same offset for the demonstrations of a LeRobot dataset recorded with the ground truth
(`observation.environment_state`): the per-episode medians' quartiles, with how high they carry
blue over red (`over_red_height_mm`); and the anchors of blue's and yellow's carries and
between them in the demonstrations under the nearest-resting rule, with destinations
(`place_on`), in stacking order and in order with held objects found in 3D, found from their
point clouds as at training (`vihateleop_policy/anchors.py`), and where blue is let go
over red, how far red's anchor is from its true centre as red is hidden, as seen and latched
(`release_anchor_error`).

After blue is first set on red (on it within the task's tolerances and out of the hand), the
tower's stage (`yellow`, None if blue never was): `yellow_outcome` is `blue_taken_back` (blue
carried again before yellow rose), `tower_knocked` (blue off red before yellow rose),
`yellow_never_lifted`, `yellow_still_held` (in the hand at the end), `yellow_on_blue` (on blue,
blue on red, at the end), `tower_knocked_by_yellow` (blue off red at the end) or
`yellow_off_target`; with the closest the pinch point came to yellow before it rose
(`yellow_reach_mm`) and how many times it came down to it (`yellow_approaches`), yellow's
release, hover and final offset from blue as blue's above, and for an anchored policy the
anchors before yellow rose and while it was carried (`yellow_anchor`: the cube to set yellow on
is blue). `--seeds 1000,1002` rolls out those seeds instead (a benchmark's
failures). The summary counts the episodes in which blue, and yellow, were tried again
(`tried_again`: more than one approach before the cube rose).

How the hand took hold of blue (`grasp`): at the first step any part of the hand touches it, the
horizontal offset of blue's centre from the pinch point along the pinch axis (thumb pad to the
index/middle pads, horizontal; the squeeze centres the cube along it) and across it (what the
squeeze cannot correct), the pinch point's horizontal speed then (closing while still moving),
the pads' aperture; the same offsets at the step blue first rises 2 cm; and on the way down, the
horizontal distance of the pinch point from blue's axis when it first comes within 80, 50 and
25 mm above blue's centre (`descent_mm`: whether the descent corrects or drifts). `--operator` rolls
the synthetic operators out (haptics on, as collected) on the same seeds and reports the same.

`RUN --open-loop CONFIG --demos DATASET` measures a training run's final (EMA) policy open loop on
demonstrations (the ones it trained on, or others), the windows built as training builds them
with CONFIG (the run's training config): per phase of blue's place, the mean and 90th
percentile absolute error (mm, per axis x, y, z) of the flange positions of the executed part of
each predicted chunk against the demonstration's, beside holding still (`open_loop_mm`). Phases:
`grasp` (the pinch point within 3 cm above resting blue, within 2 cm of its axis), `carry` (blue
held, not over red), `hover` (held over red, 3-8 cm above its stacked height), `set_down` (held
over red, within 3 cm of it); up to `--frames` frames of each, drawn with seed 0.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

CUBE_M = 0.05
LIFT_M = 0.02
HELD_M = 0.04
"""A cube whose centre is this close to the pinch point is in the hand."""
DESCENT_HEIGHTS_MM = (80, 50, 25)
APPROACH_IN_M, APPROACH_OUT_M = (0.02, 0.05), (0.05, 0.09)
"""An approach to a resting cube begins where the pinch point comes within 2 cm of its axis and 5 cm
above its centre and ends where it leaves 5 cm from the axis or 9 cm above."""


def positions(states: np.ndarray) -> dict[str, np.ndarray]:
    """The pinch point and the three cubes' centres (T, 3) from CubeStack privileged states."""
    from vihateleop_envs.tasks import privileged_layout

    out = {"pinch": states[:, 0:3]}
    for name in ("red", "blue", "yellow"):
        out[name] = states[:, privileged_layout("CubeStack", f"{name}_cube")[0]]
    return out


def carried(pinch: np.ndarray, cube: np.ndarray) -> np.ndarray:
    """Frames in which the cube is in the hand and lifted 2 cm off the table."""
    return (np.linalg.norm(pinch - cube, axis=1) < HELD_M) & (cube[:, 2] > CUBE_M / 2 + LIFT_M)


def approaches(pinch: np.ndarray, cube: np.ndarray) -> int:
    """How many times the pinch point came down to the cube while it rested (`APPROACH_IN_M`, left
    again by `APPROACH_OUT_M`): 1 for a grasp taken at once, more for grasps tried again."""
    horizontal = np.linalg.norm((pinch - cube)[:, :2], axis=1)
    above = pinch[:, 2] - cube[:, 2]
    resting = cube[:, 2] < CUBE_M / 2 + LIFT_M
    near = resting & (horizontal < APPROACH_IN_M[0]) & (above < APPROACH_IN_M[1])
    away = (horizontal > APPROACH_OUT_M[0]) | (above > APPROACH_OUT_M[1])
    count, inside = 0, False
    for n, a in zip(near, away):
        if not inside and n:
            count, inside = count + 1, True
        elif inside and a:
            inside = False
    return count


def in_hand_offset_mm(pinch: np.ndarray, cube: np.ndarray, frames: np.ndarray) -> float:
    """Median horizontal offset (mm) of the cube's centre from the pinch point over `frames`."""
    return float(np.median(np.linalg.norm((cube - pinch)[frames, :2], axis=1))) * 1e3


def classify(states: np.ndarray, dt_s: float, anchors: list[str] | None = None) -> dict:
    """One episode's privileged states (T, K): its blue cube's fate (module docstring); with the
    anchor's colour at each state (T,) ("none" for the origin), the carry's anchors."""
    p = positions(states)
    pinch, red, blue = p["pinch"], p["red"], p["blue"]
    lifted = {name: np.flatnonzero(p[name][:, 2] > CUBE_M / 2 + LIFT_M) for name in ("red", "blue", "yellow")}
    first = min((idx[0], name) for name, idx in lifted.items() if len(idx)) if any(len(i) for i in lifted.values()) else None
    offset = np.linalg.norm(blue[:, :2] - red[:, :2], axis=1)
    height = blue[:, 2] - (red[:, 2] + CUBE_M)  # blue's centre above its stacked height
    low = np.abs(height) < 0.01
    in_hand = np.linalg.norm(pinch - blue, axis=1) < HELD_M
    held = carried(pinch, blue)
    final_offset = float(offset[-1])
    released = release(blue, red, height, in_hand, held)
    until_lift = lifted["blue"][0] + 1 if len(lifted["blue"]) else len(blue)
    if first is not None and first[1] != "blue":
        outcome = "wrong_cube"
    elif not len(lifted["blue"]):
        outcome = "never_lifted"
    elif in_hand[-1]:
        outcome = "still_held"
    elif final_offset < 0.008 and abs(height[-1]) < 0.005:
        outcome = "set_on_red"
    elif released["release_offset_mm"] is not None and released["release_offset_mm"] < 8 and abs(released["release_height_mm"]) < 5:
        outcome = "knocked_off"
    else:
        outcome = "off_target"
    out = {
        "outcome": outcome,
        "first_lifted": first[1] if first else None,
        "blue_final_offset_mm": round(final_offset * 1e3, 1),
        "blue_final_height_mm": round(float(height[-1]) * 1e3, 1),
        "closest_low_mm": round(float(offset[low].min()) * 1e3, 1) if low.any() else None,
        "hover_s": round(float(np.sum((offset < 0.03) & (height > 0.01) & in_hand)) * dt_s, 2),
        "in_hand_offset_mm": round(in_hand_offset_mm(pinch, blue, held), 1) if held.any() else None,
        "blue_approaches": approaches(pinch[:until_lift], blue[:until_lift]),
        **released,
    }
    if anchors is not None:
        out["carry_anchor"] = dict(Counter(a for a, h in zip(anchors, held) if h))
    return out


def on_top(above: np.ndarray, below: np.ndarray) -> np.ndarray:
    """Frames (T,) in which cube `above` sits on `below` within the task's tolerances (8 mm
    horizontally, 5 mm of the stacked height); centres (T, 3)."""
    from vihateleop_envs.tasks.cube_stack import STACK_TOLERANCE_M

    horizontal = np.linalg.norm(above[:, :2] - below[:, :2], axis=1)
    return (horizontal < STACK_TOLERANCE_M) & (np.abs(above[:, 2] - below[:, 2] - CUBE_M) < 0.005)


def set_on(pinch: np.ndarray, above: np.ndarray, below: np.ndarray) -> np.ndarray:
    """Frames (T,) in which cube `above` sits on `below` (`on_top`) and is out of the hand."""
    return on_top(above, below) & (np.linalg.norm(pinch - above, axis=1) >= HELD_M)


def classify_yellow(states: np.ndarray, dt_s: float, anchors: list[str] | None = None) -> dict | None:
    """After blue is first set on red (on it and out of the hand), what happened to yellow
    (module docstring); None if blue never was."""
    p = positions(states)
    pinch, red, blue, yellow = p["pinch"], p["red"], p["blue"], p["yellow"]
    blue_set = set_on(pinch, blue, red)
    if not blue_set.any():
        return None
    t0 = int(blue_set.argmax())
    pinch, red, blue, yellow = pinch[t0:], red[t0:], blue[t0:], yellow[t0:]
    tower = on_top(blue, red)
    yellow_lifted = np.flatnonzero(yellow[:, 2] > CUBE_M / 2 + LIFT_M)
    t_lift = int(yellow_lifted[0]) if len(yellow_lifted) else len(yellow)
    yellow_in_hand = np.linalg.norm(pinch - yellow, axis=1) < HELD_M
    held = yellow_in_hand & (yellow[:, 2] > CUBE_M / 2 + LIFT_M)
    height = yellow[:, 2] - (blue[:, 2] + CUBE_M)  # yellow's centre above its stacked height
    offset = np.linalg.norm(yellow[:, :2] - blue[:, :2], axis=1)
    if carried(pinch[:t_lift], blue[:t_lift]).any():
        outcome = "blue_taken_back"
    elif not tower[:t_lift].all():
        outcome = "tower_knocked"
    elif t_lift == len(yellow):
        outcome = "yellow_never_lifted"
    elif on_top(yellow[-1:], blue[-1:])[0] and tower[-1]:
        outcome = "yellow_on_blue"  # the hand may not have left it yet: a success ends the episode
    elif yellow_in_hand[-1]:
        outcome = "yellow_still_held"
    elif not tower[-1]:
        outcome = "tower_knocked_by_yellow"
    else:
        outcome = "yellow_off_target"
    released = release(yellow, blue, height, yellow_in_hand, held)
    out = {
        "yellow_outcome": outcome,
        "blue_set_s": round(t0 * dt_s, 2),
        "yellow_lift_s": round((t0 + t_lift) * dt_s, 2) if t_lift < len(yellow) else None,
        "yellow_reach_mm": round(float(np.linalg.norm(pinch - yellow, axis=1)[: t_lift + 1].min()) * 1e3, 1),
        "yellow_approaches": approaches(pinch[: t_lift + 1], yellow[: t_lift + 1]),
        "yellow_final_offset_mm": round(float(offset[-1]) * 1e3, 1),
        "yellow_final_height_mm": round(float(height[-1]) * 1e3, 1),
        "yellow_hover_s": round(float(np.sum((offset < 0.03) & (height > 0.01) & yellow_in_hand)) * dt_s, 2),
        **{f"yellow_{key}": value for key, value in released.items()},
    }
    if anchors is not None:
        tail = anchors[t0:]
        out["yellow_anchor"] = {"before_lift": dict(Counter(tail[:t_lift])), "carry": dict(Counter(a for a, h in zip(tail, held) if h))}
    return out


def release(blue: np.ndarray, red: np.ndarray, height: np.ndarray, in_hand: np.ndarray, held: np.ndarray) -> dict:
    """Where blue left the hand after its first carry (module docstring); Nones if it was never carried."""
    if not held.any():
        return {"release_offset_mm": None, "release_height_mm": None, "carry_mm": None}
    first = int(held.argmax())
    gone = np.flatnonzero(~in_hand[first:])
    t = first + int(gone[0]) - 1 if len(gone) else len(in_hand) - 1
    return {"release_offset_mm": round(float(np.linalg.norm((blue - red)[t, :2])) * 1e3, 1),
            "release_height_mm": round(float(height[t]) * 1e3, 1),
            "carry_mm": round(float(np.linalg.norm((blue[t] - blue[0])[:2])) * 1e3, 1)}  # fmt: skip


def grasp_recorder(env):
    """A function of no arguments giving the env's current grasp geometry (10,): thumb pad, mean of
    the index and middle pads, blue's centre (world, m), and 1.0 if any part of the hand touches blue."""
    from vihateleop_envs.contacts import FingerForces

    u = env.unwrapped
    fingers, blue = FingerForces(u.model, u.robots), u.body_id("blue_cube")
    mask = fingers.body_mask([blue])

    def frame() -> np.ndarray:
        thumb, index, middle = u.data.site_xpos[u.robots[0].pad_site_ids]
        touching = float(fingers.touching_hands(u.data, mask)[0])
        return np.concatenate([thumb, (index + middle) / 2, u.data.xpos[blue], [touching]])

    return frame


def grasp(frames: np.ndarray, dt_s: float) -> dict:
    """How the hand took hold of blue, from `grasp_recorder` rows (T, 10) (module docstring)."""
    thumb, fingers, blue, touching = frames[:, 0:3], frames[:, 3:6], frames[:, 6:9], frames[:, 9] > 0.5
    pinch = (thumb + fingers) / 2
    touched = np.flatnonzero(touching)
    if not len(touched):
        return {"touched": False}

    def offsets(t: int) -> tuple[float, float]:
        axis = (fingers - thumb)[t, :2] / max(np.linalg.norm((fingers - thumb)[t, :2]), 1e-9)
        d = (blue - pinch)[t, :2]
        return round(float(d @ axis) * 1e3, 1), round(float(d @ np.array([-axis[1], axis[0]])) * 1e3, 1)

    t0 = int(touched[0])
    before = max(t0 - 1, 0)
    speed = np.linalg.norm(np.diff(pinch[max(t0 - 3, 0): t0 + 1, :2], axis=0), axis=1).mean() / dt_s if t0 > 0 else 0.0
    out = {"touched": True, "touch_s": round(t0 * dt_s, 2)}
    out["touch_along_mm"], out["touch_across_mm"] = offsets(before)
    out["touch_speed_mm_s"] = round(float(speed) * 1e3, 1)
    out["touch_aperture_mm"] = round(float(np.linalg.norm(fingers[before] - thumb[before])) * 1e3, 1)
    height, lateral = (pinch - blue)[: t0 + 1, 2], np.linalg.norm((pinch - blue)[: t0 + 1, :2], axis=1)
    out["descent_mm"] = {f"{h}": round(float(lateral[np.flatnonzero(height < h * 1e-3)[0]]) * 1e3, 1)
                         for h in DESCENT_HEIGHTS_MM if (height < h * 1e-3).any()}  # fmt: skip
    lifted = np.flatnonzero(blue[:, 2] > blue[0, 2] + LIFT_M)
    if len(lifted):
        out["lift_along_mm"], out["lift_across_mm"] = offsets(int(lifted[0]))
    return out


def grasp_summary(rows: list[dict]) -> dict:
    """Medians over episodes of the absolute `grasp` offsets and the touch speed."""
    keys = ("touch_along_mm", "touch_across_mm", "touch_speed_mm_s", "touch_aperture_mm", "lift_along_mm", "lift_across_mm")
    out = {key: round(float(np.median([abs(r["grasp"][key]) for r in rows if key in r["grasp"]] or [np.nan])), 1) for key in keys}
    descents = [r["grasp"].get("descent_mm", {}) for r in rows]
    out["descent_mm"] = {f"{h}": round(float(np.median([d[f"{h}"] for d in descents if f"{h}" in d] or [np.nan])), 1) for h in DESCENT_HEIGHTS_MM}
    return out


def anchor_colour_names(runner) -> dict[int, str] | None:
    """An anchored policy's anchor indices -> CubeStack colour names (-1: "none"); None if unanchored."""
    from vihateleop_envs.tasks.cube_stack import COLOURS

    if runner.anchors is None:
        return None
    names = {-1: "none"}
    for i, colour in enumerate(runner.anchors.colours):
        names[i] = min(COLOURS, key=lambda n: np.linalg.norm(np.subtract(COLOURS[n][:3], colour)))
    return names


def operator_episode(env, seed: int) -> tuple[np.ndarray, bool]:
    """One synthetic-operator episode (haptics on, as `vihateleop-collect` drives it): its
    `grasp_recorder` rows (T, 10) and whether it succeeded."""
    from vihateleop_envs.demos.operators import OPERATOR_SESSION, HapticFeedback, make_operator
    from vihateleop_envs.teleop.session import TeleopSession

    feedback = HapticFeedback(("right",))
    operator = make_operator("CubeStack", env, seed=seed, feedback=feedback)
    session = TeleopSession(env, operator, OPERATOR_SESSION, sinks=feedback.sinks())
    session.reset(seed=seed)
    grasp_frame = grasp_recorder(env)
    frames, success = [grasp_frame()], False
    while not operator.finished:
        _, _, terminated, truncated, info = session.step()
        frames.append(grasp_frame())
        success = success or bool(info.get("is_success", False))
        if terminated or truncated:
            break
    return np.asarray(frames), success


def operator_rows(seed: int, episodes: int) -> list[dict]:
    """The synthetic operators' grasps on seeds `seed ..`."""
    import gymnasium as gym

    import vihateleop_envs

    env = gym.make(vihateleop_envs.env_id("CubeStack"))
    dt_s = float(env.unwrapped.control_dt_s)
    rows = []
    for s in range(seed, seed + episodes):
        frames, success = operator_episode(env, s)
        rows.append({"seed": s, "success": success, "grasp": grasp(frames, dt_s)})
        print(json.dumps(rows[-1]), flush=True)
    env.close()
    return rows


def quartiles(values) -> dict:
    """The 25th, 50th, 75th and 90th percentiles of `values`, to 0.1."""
    return dict(zip(("p25", "median", "p75", "p90"), np.round(np.percentile(values, [25, 50, 75, 90]), 1).tolist()))


def demo_in_hand_offsets(dataset: Path) -> dict:
    """Per-episode median horizontal offset (mm) of the carried blue cube from the pinch point,
    and the highest blue is carried over red (within 3 cm of its axis) above its stacked height
    (`over_red_height_mm`, the hover height a policy's rows give as `release_height_mm`)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    table = LeRobotDataset(f"local/{dataset.name}", root=dataset).hf_dataset.with_format(
        "numpy", columns=["observation.environment_state", "episode_index"])[:]  # fmt: skip
    p, episode = positions(np.asarray(table["observation.environment_state"])), np.asarray(table["episode_index"])
    held = carried(p["pinch"], p["blue"])
    medians = np.array([in_hand_offset_mm(p["pinch"], p["blue"], held & (episode == e)) for e in np.unique(episode) if (held & (episode == e)).any()])
    over_red = held & (np.linalg.norm((p["blue"] - p["red"])[:, :2], axis=1) < 0.03)
    height_mm = 1e3 * (p["blue"][:, 2] - p["red"][:, 2] - CUBE_M)
    highest = np.array([height_mm[over_red & (episode == e)].max() for e in np.unique(episode) if (over_red & (episode == e)).any()])
    return {"dataset": str(dataset), "episodes": len(medians), "in_hand_offset_mm": {**quartiles(medians), "max": round(float(medians.max()), 1)},
            "over_red_height_mm": {**quartiles(highest), "max": round(float(highest.max()), 1)}}  # fmt: skip


def demo_carry_anchors(dataset: Path, latch_fraction: float = 0.35) -> dict:
    """The anchor's colour over the demonstrations' carry steps (`carried`) of blue and of yellow,
    and from blue's set-down on red to yellow's lift, under CubeStack's nearest-resting rule, with
    its destinations (blue on red, yellow on blue), in stacking order, and in order with held
    objects found in 3D (`AnchorRule.held_3d`): steps per colour.
    And at the last carry step over red (blue within 3 cm of its axis), where blue is let go: red's
    visible points then and at the start, and its anchor's horizontal error from red's true centre
    (mm) at the start, as seen then and latched (`latch_fraction`): each error's spread about its
    mean over the episodes (|e - mean e|; the mean is a bias the policy learns, the spread is not):
    quartiles. The same for blue where yellow is let go over it, as seen and latched since it was
    set (`AnchorRule.latch_set`), with the mean errors."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from vihateleop_envs.tasks.cube_stack import COLOURS, CUBES
    from vihateleop_policy.action_space import FlangeKinematics
    from vihateleop_policy.anchors import AnchorRule, choose_anchors, latched_column, object_centroids

    colours = tuple(COLOURS[name][:3] for name in CUBES)
    rules = {"nearest": AnchorRule(colours), "place_on": AnchorRule(colours, place_on=(-1, 0, 1)),
             "in_order": AnchorRule(colours, place_on=(-1, 0, 1), in_order=True),
             "in_order_held_3d": AnchorRule(colours, place_on=(-1, 0, 1), in_order=True, held_3d=True)}  # fmt: skip
    latching = AnchorRule(colours, place_on=(-1, 0, 1), latch_fraction=latch_fraction, held_3d=True, latch_set=True)
    columns = ["observation.environment_state", "observation.state", "observation.point_cloud", "observation.point_cloud_rgb", "episode_index"]
    table = LeRobotDataset(f"local/{dataset.name}", root=dataset).hf_dataset.with_format("numpy", columns=columns)
    episode = np.asarray(table["episode_index"])
    kinematics, counts = FlangeKinematics(), {name: Counter() for name in rules}
    yellow_counts, between_counts = {name: Counter() for name in rules}, {name: Counter() for name in rules}
    at_release: dict[str, list] = {"red_points_start": [], "red_points_release": []}
    errors: dict[str, list] = {"start": [], "seen": [], "latched": []}
    blue_errors: dict[str, list] = {"seen": [], "latched": []}
    blue_points: list[int] = []
    for e in np.unique(episode):
        rows = table[np.flatnonzero(episode == e)]
        p = positions(np.asarray(rows["observation.environment_state"]))
        held, yellow_held = carried(p["pinch"], p["blue"]), carried(p["pinch"], p["yellow"])
        cloud, rgb = np.asarray(rows["observation.point_cloud"]), np.asarray(rows["observation.point_cloud_rgb"])
        start = (np.repeat(cloud[:1], len(cloud), 0), np.repeat(rgb[:1], len(cloud), 0))  # the episode's first cloud
        flange = kinematics.state(np.asarray(rows["observation.state"], dtype=float), arm_joints=False)
        blue_set = set_on(p["pinch"], p["blue"], p["red"])
        yellow_up = np.flatnonzero(p["yellow"][:, 2] > CUBE_M / 2 + LIFT_M)
        between = np.zeros(len(cloud), bool)  # blue set on red, yellow not yet lifted
        if blue_set.any():
            between[int(blue_set.argmax()) : int(yellow_up[0]) if len(yellow_up) else len(cloud)] = True
        for name, rule in rules.items():
            _, onehot = choose_anchors(cloud, rgb, *start, flange, rule)
            colour = np.array([CUBES[k] if onehot[i].any() else "none" for i, k in enumerate(onehot.argmax(1))])
            counts[name].update(colour[held])
            yellow_counts[name].update(colour[yellow_held])
            between_counts[name].update(colour[between])
        latched = latched_column(cloud, rgb, np.zeros(len(cloud), dtype=int), latching, flange_pose=flange)  # causal: row t is as at t
        over_red = np.flatnonzero(held & (np.linalg.norm((p["blue"] - p["red"])[:, :2], axis=1) < 0.03))
        if len(over_red):
            t, red = over_red[-1], CUBES.index("red")
            centroids, n = object_centroids(cloud[[0, t]], rgb[[0, t]], latching)
            at_release["red_points_start"].append(n[0, red])
            at_release["red_points_release"].append(n[1, red])
            for name, anchor in (("start", centroids[0, red]), ("seen", centroids[1, red]), ("latched", latched[t, red])):
                errors[name].append(1000 * (anchor - p["red"][t])[:2])
        over_blue = np.flatnonzero(yellow_held & (np.linalg.norm((p["yellow"] - p["blue"])[:, :2], axis=1) < 0.03))
        if len(over_blue) and blue_set.any():  # where yellow is let go: blue's anchor as seen and latched since it was set
            t, blue = over_blue[-1], CUBES.index("blue")
            centroids, n = object_centroids(cloud[[t]], rgb[[t]], latching)
            blue_points.append(n[0, blue])
            for name, anchor in (("seen", centroids[0, blue]), ("latched", latched[t, blue])):
                blue_errors[name].append(1000 * (anchor - p["blue"][t])[:2])
    for name, e in errors.items():
        at_release[f"{name}_spread_mm"] = np.linalg.norm(np.asarray(e) - np.mean(e, axis=0), axis=1)
    at_yellow_release: dict[str, object] = {"episodes": len(blue_points), "blue_points_release": quartiles(blue_points)}
    for name, e in blue_errors.items():
        at_yellow_release[f"{name}_mean_mm"] = np.round(np.mean(e, axis=0), 1).tolist()
        at_yellow_release[f"{name}_spread_mm"] = quartiles(np.linalg.norm(np.asarray(e) - np.mean(e, axis=0), axis=1))
    return {"carry_anchor": {k: dict(v) for k, v in counts.items()},
            "yellow_carry_anchor": {k: dict(v) for k, v in yellow_counts.items()},
            "blue_set_to_yellow_lift_anchor": {k: dict(v) for k, v in between_counts.items()},
            "yellow_release_anchor_error": at_yellow_release,
            "release_anchor_error": {"episodes": len(errors["seen"]), "latch_fraction": latch_fraction,
                                     **{k: quartiles(v) for k, v in at_release.items()}}}  # fmt: skip


OPEN_LOOP_PHASES = ("grasp", "carry", "hover", "set_down")


def demo_phases(states: np.ndarray) -> dict[str, np.ndarray]:
    """Ground-truth states (T, S) of demonstration frames -> a mask (T,) per `OPEN_LOOP_PHASES` phase."""
    p = positions(states)
    held = carried(p["pinch"], p["blue"])
    over = np.linalg.norm((p["blue"] - p["red"])[:, :2], axis=1) < 0.03
    height = p["blue"][:, 2] - p["red"][:, 2] - CUBE_M
    above_blue = p["pinch"] - p["blue"]
    grasp = (p["blue"][:, 2] < CUBE_M / 2 + 0.005) & (np.linalg.norm(above_blue[:, :2], axis=1) < 0.02) & (above_blue[:, 2] < 0.03)
    return {"grasp": grasp, "carry": held & ~over, "hover": held & over & (height >= 0.03) & (height < 0.08),
            "set_down": held & over & (height < 0.03)}  # fmt: skip


def open_loop_by_phase(run: Path, dataset: Path, config: Path, frames: int = 400, chunk: int = 100) -> dict:
    """A run's final policy open loop on a dataset's frames per phase (module docstring)."""
    import tempfile

    import torch
    import yaml
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from safetensors.torch import load_file

    from vihateleop_policy.anchors import anchor_batch, expand
    from vihateleop_policy.configuration_vitac import ACTION, STATE
    from vihateleop_policy.training import TrainConfig, Trainer

    torch.set_num_threads(1)
    modality = json.loads((run / "config.json").read_text())["modality"]
    policy_settings = yaml.safe_load(config.read_text())["policy"]
    with tempfile.TemporaryDirectory() as scratch:  # the trainer builds the windows and processors; it trains nothing here
        trainer = Trainer(dataset, Path(scratch) / "run", modality, policy_settings, TrainConfig(steps=1, batch_size=8), "cpu")
    policy = trainer.ema
    policy.load_state_dict(load_file(str(run / "final" / "model.safetensors")))
    states = LeRobotDataset(f"local/{dataset.name}", root=dataset).hf_dataset.with_format("numpy", columns=["observation.environment_state"])[:]
    phases = demo_phases(np.asarray(states["observation.environment_state"]))
    c, rng, out = policy.config, np.random.default_rng(0), {}
    compand_m = trainer.anchors.compand_m if trainer.anchors is not None else 0.0
    for name in OPEN_LOOP_PHASES:
        chosen = np.flatnonzero(phases[name])
        chosen = np.sort(rng.choice(chosen, min(frames, len(chosen)), replace=False))
        errors, still = [], []
        for start in range(0, len(chosen), chunk):
            batch = trainer.dataset.batch(chosen[start : start + chunk])
            if trainer.anchors is not None:
                batch, _ = anchor_batch(batch, trainer.anchors)
            inputs = {k: v for k, v in batch.items() if k in c.batch_keys}
            noise = torch.randn((len(batch[ACTION]), c.horizon, c.output_features[ACTION].shape[0]), generator=torch.Generator().manual_seed(start))
            with torch.no_grad():
                predicted = trainer.postprocessor(policy.model.generate_actions(trainer.preprocessor(inputs), noise)).numpy()
            wanted = batch[ACTION][:, : c.n_action_steps].numpy()
            valid = ~batch[f"{ACTION}_is_pad"][:, : c.n_action_steps].numpy()
            # errors in metres, not companded units (`expand` is the identity at 0)
            predicted, wanted = expand(predicted[:, : c.n_action_steps, :3], compand_m), expand(wanted[..., :3], compand_m)
            current = expand(batch[STATE][:, -1:, :3].numpy(), compand_m)
            errors.append(np.abs(predicted - wanted)[valid])
            still.append(np.abs(np.broadcast_to(current, wanted.shape) - wanted)[valid])
        e, h = 1e3 * np.concatenate(errors).astype(float), 1e3 * np.concatenate(still).astype(float)
        out[name] = {"frames": len(chosen), "mean_xyz": np.round(e.mean(0), 1).tolist(), "p90_xyz": np.round(np.percentile(e, 90, axis=0), 1).tolist(),
                     "hold_still_mean_xyz": np.round(h.mean(0), 1).tolist()}  # fmt: skip
    return {"run": str(run), "dataset": str(dataset), "config": str(config), "open_loop_mm": out}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", type=Path, nargs="?")
    parser.add_argument("--demos", type=Path, help="a LeRobot dataset: the demonstrations' in-hand offsets instead")
    parser.add_argument("--operator", action="store_true", help="the synthetic operators' grasps on the same seeds instead")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=5000)
    parser.add_argument("--seeds", type=lambda text: [int(v) for v in text.split(",")], help="comma-separated episode seeds instead of --seed/--episodes")
    parser.add_argument("--blend-steps", type=int)
    parser.add_argument("--inference-steps", type=int, help="DDIM steps per chunk (RolloutSettings; default: the checkpoint's)")
    parser.add_argument("--action-steps", type=int, help="actions executed per chunk (RolloutSettings; default: the checkpoint's)")
    parser.add_argument("--episode-noise", action="store_true", help="every chunk of an episode sampled from the same noise (RolloutSettings)")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--open-loop", type=Path, metavar="CONFIG", help="with a training run and --demos: its open-loop error per phase")
    parser.add_argument("--frames", type=int, default=400, help="--open-loop: frames per phase")
    args = parser.parse_args()
    if args.open_loop is not None:
        if args.policy is None or args.demos is None:
            parser.error("--open-loop CONFIG needs a training run (RUN) and --demos DATASET")
        summary = open_loop_by_phase(args.policy, args.demos, args.open_loop, args.frames)
        print(json.dumps(summary))
        if args.json:
            from vihateleop_envs.files import write_text_atomic

            command = f"python scripts/cube_failures.py {args.policy} --open-loop {args.open_loop} --demos {args.demos} --frames {args.frames}"
            write_text_atomic(args.json, json.dumps({"command": command, **summary}, indent=2) + "\n")
        return
    if args.demos is not None:
        summary = {**demo_in_hand_offsets(args.demos), **demo_carry_anchors(args.demos)}
        print(json.dumps(summary))
        if args.json:
            from vihateleop_envs.files import write_text_atomic

            write_text_atomic(args.json, json.dumps({"command": f"python scripts/cube_failures.py --demos {args.demos}", **summary}, indent=2) + "\n")
        return
    if args.operator:
        rows = operator_rows(args.seed, args.episodes)
        summary = {"source": "operator", "episodes": len(rows), "successes": sum(r["success"] for r in rows), "grasp": grasp_summary(rows)}
        print(json.dumps(summary))
        if args.json:
            from vihateleop_envs.files import write_text_atomic

            command = f"python scripts/cube_failures.py --operator --episodes {args.episodes} --seed {args.seed}"
            write_text_atomic(args.json, json.dumps({"command": command, **summary, "rows": rows}, indent=2) + "\n")
        return
    if args.policy is None:
        parser.error("give a POLICY, --demos DATASET or --operator")

    import gymnasium as gym
    import torch
    from tqdm import tqdm

    import vihateleop_envs
    from vihateleop_envs.files import write_text_atomic
    from vihateleop_policy.rollout import PolicyRunner, RolloutSettings

    torch.set_num_threads(1)
    runner = PolicyRunner(args.policy, 1, settings=RolloutSettings(inference_steps=args.inference_steps, action_steps=args.action_steps,
                                                                   blend_steps=args.blend_steps, episode_noise=args.episode_noise))
    env = gym.make(vihateleop_envs.env_id("CubeStack"), include_privileged_state=True)
    dt_s = float(env.unwrapped.control_dt_s)
    grasp_frame = grasp_recorder(env)
    colour_names = anchor_colour_names(runner)
    rows = []
    seeds = args.seeds or list(range(args.seed, args.seed + args.episodes))
    for seed in tqdm(seeds, desc="episodes"):
        obs, _ = env.reset(seed=seed)
        runner.reset([seed])
        states, frames, anchors, success = [obs["privileged_state"]], [grasp_frame()], [], False
        while True:
            action = runner.act({k: v[None] for k, v in obs.items()})[0]
            anchors.append(colour_names[runner.anchor_objects[0]] if colour_names else None)
            obs, _, terminated, truncated, info = env.step(action)
            states.append(obs["privileged_state"])
            frames.append(grasp_frame())
            success = success or bool(info.get("is_success", False))
            if terminated or truncated:
                break
        anchors.append(anchors[-1])  # the last state has no action: its anchor is the last step's
        classified = classify(np.asarray(states), dt_s, anchors if colour_names else None)
        yellow = classify_yellow(np.asarray(states), dt_s, anchors if colour_names else None)
        rows.append({"seed": seed, "success": success, **classified, "grasp": grasp(np.asarray(frames), dt_s), "yellow": yellow})
        print(json.dumps(rows[-1]), flush=True)
    env.close()
    summary = {"policy": str(args.policy), "episodes": len(rows), "outcomes": dict(Counter(r["outcome"] for r in rows)),
               "median_off_target_offset_mm": float(np.median([r["blue_final_offset_mm"] for r in rows if r["outcome"] == "off_target"] or [np.nan])),
               "median_hover_s": float(np.median([r["hover_s"] for r in rows])),
               "median_carry_mm": float(np.median([r["carry_mm"] for r in rows if r["carry_mm"] is not None] or [np.nan])),
               "median_in_hand_offset_mm": float(np.median([r["in_hand_offset_mm"] for r in rows if r["in_hand_offset_mm"] is not None] or [np.nan])),
               "grasp": grasp_summary(rows),
               "yellow_outcomes": dict(Counter(r["yellow"]["yellow_outcome"] for r in rows if r["yellow"])),
               "tried_again": {"blue": sum(r["blue_approaches"] > 1 for r in rows),
                               "yellow": sum(r["yellow"]["yellow_approaches"] > 1 for r in rows if r["yellow"])}}  # fmt: skip
    if colour_names:
        summary["carry_anchor"] = dict(sum((Counter(r["carry_anchor"]) for r in rows), Counter()))
    print(json.dumps(summary))
    if args.json:
        command = f"python scripts/cube_failures.py {args.policy} " + (f"--seeds {','.join(map(str, args.seeds))}" if args.seeds else f"--episodes {args.episodes} --seed {args.seed}")
        command += f" --blend-steps {args.blend_steps}" if args.blend_steps is not None else ""
        command += f" --inference-steps {args.inference_steps}" if args.inference_steps is not None else ""
        command += f" --action-steps {args.action_steps}" if args.action_steps is not None else ""
        command += " --episode-noise" if args.episode_noise else ""
        write_text_atomic(args.json, json.dumps({"command": command, **summary, "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
