"""Can the operator feel a carried cube land? Touchdown cues in recorded CubeStack demonstrations.

    .venv/bin/python scripts/touchdown_cues.py datasets/raw/CubeStack_operator_haptics_100 [--json out.json]

A person stacking by teleoperation feels only the vibration motors, so releasing when the cube
touches the one below needs that contact to change the vibration. This tool finds each touchdown
in the successful raw episodes (the carried cube, lifted, comes within `--gap-mm` of resting on
the cube below; ground truth from `observation.privileged_state`) and compares a window before
it (`--before-s`, ending 0.2 s before touchdown) with a window just after it (`--after-s`) for
each finger:

- vibration duty (`haptics.duty`, 0-255): the change, as a fraction of the duty before;
- total pad deformation (`observation.tactile`): the same relative change;
- contact centroid (deformation-weighted taxel position relative to the pad's mean taxel
  position, from `observation.tactile_points`): how far it moves, mm.

The same comparison 1 s earlier (`--control-s`: both windows while the cube is carried and
lowered, no touchdown between them) is the control: what changes anyway. It prints the medians
and 90th percentiles over touchdowns (of each event's largest finger change), for touchdown and
control, and the fraction of touchdowns in which some finger's duty changes by more than
`--weber` (0.2: the order of the discrimination threshold for vibration amplitude, an assumed
figure), i.e. could be felt at all.

`--transient-share S` (with `--transient-tau-s`, `--transient-rise`, `--transient-floor-mm`)
replays the recorded pad maps through a haptic mapping that also renders contact events
(`vihateleop_envs.teleop.haptics`) and reports its duties instead of the recorded ones: what an
operator would have felt with it, on the same demonstrations. With `--transient-share 0` the
replay reproduces the recorded duties. Where the operator set cubes down by feel (collected with
`vihateleop-collect --haptic-events`), it also reports how long after each touchdown the
operator felt the landing (`felt_after_s`).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from vihateleop_envs.demos.format import CorruptEpisodeError, list_episodes, read_episode, read_meta
from vihateleop_envs.errors import ConfigError
from vihateleop_envs.files import write_text_atomic
from vihateleop_envs.tasks import cube_stack, privileged_layout
from vihateleop_envs.teleop.haptics import HapticsConfig, duties_for

CUBE_M = 2 * cube_stack.CUBE_HALF_M
STACK_ORDER = tuple(zip(cube_stack.CUBES, cube_stack.CUBES[1:]))
"""(below, carried) for the two placements: blue on red, yellow on blue."""


def touchdowns(state: np.ndarray, gap_m: float) -> list[tuple[int, str]]:
    """(frame, carried cube) of each touchdown: the first frame after the carried cube was lifted
    one cube height above its resting height in which it is within `gap_m` of resting on the one below."""
    def z(cube: str) -> np.ndarray:
        return state[:, privileged_layout("CubeStack", f"{cube}_cube")[0]][:, 2]

    events = []
    for below, carried in STACK_ORDER:
        gap = z(carried) - z(below) - CUBE_M
        lifted = np.flatnonzero(gap > CUBE_M)
        if len(lifted) == 0:
            continue
        landed = np.flatnonzero((np.arange(len(gap)) > lifted[0]) & (gap < gap_m))
        if len(landed):
            events.append((int(landed[0]), carried))
    return events


def pad_centroids_mm(tactile_points: np.ndarray, pads: int) -> np.ndarray:
    """(T, pads, 3) deformation-weighted taxel position relative to each pad's mean taxel, mm."""
    T = len(tactile_points)
    p = tactile_points.reshape(T, pads, -1, 4)
    xyz, d = p[..., :3], np.clip(p[..., 3], 0.0, None)
    centre = xyz.mean(2)
    w = d.sum(2, keepdims=True)
    centroid = (d[..., None] * xyz).sum(2) / np.maximum(w, 1e-9)
    return 1e3 * np.where(w > 1e-9, centroid - centre, 0.0)


def event_changes(episode: dict[str, np.ndarray], t: int, dt_s: float, before_s: float, after_s: float) -> dict[str, float] | None:
    """The largest per-finger change across touchdown `t`, or None if a window leaves the episode
    or the hand is not holding on through it."""
    lead = int(round(0.2 / dt_s))
    n_before, n_after = max(1, int(round(before_s / dt_s))), max(1, int(round(after_s / dt_s)))
    pre = slice(t - lead - n_before, t - lead)
    post = slice(t + 1, t + 1 + n_after)
    if pre.start < 0 or post.stop > len(episode["action"]):
        return None
    duty = episode["haptics.duty"][:, 0].astype(np.float64)
    deformation = episode["observation.tactile"].sum((2, 3)).astype(np.float64)
    if np.any(duty[post].mean(0) < 1.0):  # a finger let go inside the window: not a touchdown while gripping
        return None
    centroid = pad_centroids_mm(episode["observation.tactile_points"].astype(np.float64), duty.shape[1])

    def relative(x: np.ndarray) -> float:
        a, b = x[pre].mean(0), x[post].mean(0)
        return float(np.max(np.abs(b - a) / np.maximum(a, 1e-9)))

    shift = np.linalg.norm(centroid[post].mean(0) - centroid[pre].mean(0), axis=-1)
    return {"duty": relative(duty), "deformation": relative(deformation), "centroid_mm": float(shift.max())}


def landings_felt_s(operator_events: list[dict]) -> dict[str, float]:
    """When the operator felt each carried cube land (`landing_felt`, logged by operators who feel
    contact events), by cube colour."""
    felt, placing = {}, None
    for event in operator_events:
        if event["event"] == "place":
            placing = event["obj"].removesuffix("_cube")
        elif event["event"] == "landing_felt" and placing is not None:
            felt.setdefault(placing, event["t_s"])
    return felt


def replayed_duties(episode: dict[str, np.ndarray], meta: dict, a: argparse.Namespace) -> np.ndarray:
    """The right hand's duties (T, 1, 3) under the `--transient-*` mapping. A frame records the
    observation before its step and the duties computed after it, from the next frame's maps."""
    recorded = meta.get("source_config", {}).get("session", {}).get("haptics")
    if recorded is None:
        raise ValueError("the episodes do not record their haptic mapping (source_config.session.haptics); cannot replay it")
    config = replace(HapticsConfig(**recorded), transient_share=a.transient_share, transient_tau_s=a.transient_tau_s,
                     transient_rise=a.transient_rise, transient_floor_mm=a.transient_floor_mm)  # fmt: skip
    maps = episode["observation.tactile"][:, :3].astype(np.float64)
    duties = duties_for(maps[1:], config)
    return np.concatenate([duties, duties[-1:]])[:, None, :]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("raw", type=Path, help="raw CubeStack demonstrations (vihateleop-collect --out)")
    p.add_argument("--gap-mm", type=float, default=2.0)
    p.add_argument("--before-s", type=float, default=0.3)
    p.add_argument("--after-s", type=float, default=0.2)
    p.add_argument("--control-s", type=float, default=1.0)
    p.add_argument("--weber", type=float, default=0.2)
    p.add_argument("--transient-share", type=float, help="replay the pad maps with this share of the duty for contact events")
    p.add_argument("--transient-tau-s", type=float, default=HapticsConfig.transient_tau_s)
    p.add_argument("--transient-rise", type=float, default=HapticsConfig.transient_rise)
    p.add_argument("--transient-floor-mm", type=float, default=HapticsConfig.transient_floor_mm)
    p.add_argument("--json", type=Path, help="also write the per-event changes and the summary here")
    a = p.parse_args(argv)
    files = list_episodes(a.raw)
    if not files:
        print(f"touchdown_cues: no episode_*.npz in {a.raw}", file=sys.stderr)
        return 2
    try:
        return report(files, a)
    except (CorruptEpisodeError, ValueError, ConfigError) as exc:
        print(f"touchdown_cues: {exc}", file=sys.stderr)
        return 2


def report(files: list[Path], a: argparse.Namespace) -> int:
    events = []
    for f in files:
        meta = read_meta(f)
        if meta["task"] != cube_stack.CubeStackEnv.task_name:
            raise ValueError(f"{f} is a {meta['task']} episode, not CubeStack")
        if not meta["success"]:
            continue
        episode = read_episode(f).arrays
        missing = [k for k in ("observation.privileged_state", "haptics.duty") if k not in episode]
        if missing:
            raise ValueError(f"{f} was recorded without {missing} (operator demonstrations record both)")
        if a.transient_share is not None:
            episode["haptics.duty"] = replayed_duties(episode, meta, a)
        felt = landings_felt_s(meta.get("operator_events", []))
        for t, carried in touchdowns(episode["observation.privileged_state"], 1e-3 * a.gap_mm):
            dt_s = meta["control_dt_s"]
            change = event_changes(episode, t, dt_s, a.before_s, a.after_s)
            control = event_changes(episode, t - int(round(a.control_s / dt_s)), dt_s, a.before_s, a.after_s)
            if change is not None and control is not None:
                felt_after_s = round(felt[carried] - t * dt_s, 3) if carried in felt else None
                events.append({"episode": f.name, "frame": t, "cube": carried, **change, "control": control,
                               "felt_after_s": felt_after_s})  # fmt: skip
    if not events:
        print("touchdown_cues: no touchdown while gripping found", file=sys.stderr)
        return 2
    rendering = "recorded" if a.transient_share is None else {
        k: getattr(a, k) for k in ("transient_share", "transient_tau_s", "transient_rise", "transient_floor_mm")}
    summary = {"touchdowns": len(events), "episodes": len({e["episode"] for e in events}), "weber": a.weber, "duties": rendering,
               "felt_fraction": float(np.mean([e["duty"] > a.weber for e in events])),
               "control_felt_fraction": float(np.mean([e["control"]["duty"] > a.weber for e in events]))}  # fmt: skip
    print(f"{summary['touchdowns']} touchdowns in {summary['episodes']} successful episodes ({a.raw}); median [p90]")
    print("                                       touchdown         control")
    for key, label in (("duty", "vibration duty change (relative)"), ("deformation", "pad deformation change (relative)"),
                       ("centroid_mm", "contact centroid shift (mm)")):  # fmt: skip
        x, c = np.array([e[key] for e in events]), np.array([e["control"][key] for e in events])
        summary[key] = {"median": float(np.median(x)), "p90": float(np.percentile(x, 90)),
                        "control_median": float(np.median(c)), "control_p90": float(np.percentile(c, 90))}  # fmt: skip
        print(f"  {label:35s}  {np.median(x):6.2f} [{np.percentile(x, 90):5.2f}]    {np.median(c):6.2f} [{np.percentile(c, 90):5.2f}]")
    print(f"  duty change above {a.weber:.2f} (could be felt): {summary['felt_fraction']:.1%} of touchdowns, "
          f"{summary['control_felt_fraction']:.1%} of controls")
    lags = np.array([e["felt_after_s"] for e in events if e["felt_after_s"] is not None])
    if len(lags):
        summary["felt_after_s"] = {"landings_felt": len(lags), "median": float(np.median(lags)),
                                   "p10": float(np.percentile(lags, 10)), "p90": float(np.percentile(lags, 90))}  # fmt: skip
        print(f"  the operator felt {len(lags)} of the {len(events)} landings, a median {np.median(lags):.2f} s after touchdown "
              f"(p10-p90 {np.percentile(lags, 10):.2f} to {np.percentile(lags, 90):.2f} s)")
    if a.json:
        write_text_atomic(a.json, json.dumps({"summary": summary, "events": events}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
