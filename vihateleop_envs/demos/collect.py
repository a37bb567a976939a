"""`vihateleop-collect`: record demonstrations of a task into the raw demo format.

    vihateleop-collect --task PegInHole --episodes 50 --out datasets/raw/peg_in_hole --seed 0 \\
        [--source expert|operator] [--haptics on|off] [--parallel on|off|task] [--perturb-mrad 10 [--perturb-tau-s 0.5]] \\
        [--grasp-spread-mm 10] [--approach-offset-mm 0] [--place-height-spread-mm 60] [--haptic-events 0.3] [--align-tolerance-mm 2.5] \\
        [--push-slip-drop 0.25] [--retry-align-tolerance-mm 0.8] [--grasp-miss-share 0.2] [--workers 2] [--videos 2] [--backend local|ray [--address auto|HOST:PORT]]

Sources (one episode each is recorded by `demos/recording.py`): `expert`, the scripted
joint-space experts (`demos/experts.py`); `operator`, the synthetic operators
(`demos/operators/`) driving the real teleoperation stack, recorded with the operator inputs and
the haptic duties. For operators,
`--haptics off` withholds the vibration feedback from the operator (the session still computes
and records the duties), and `--parallel` sets the retargeter's parallelism term (`task`: the
paper's per-task rule, each task's `retarget_parallelism`; default `on`, see `OPERATOR_SESSION`).
`--perturb-mrad S` makes demonstrations that show recoveries (DART; `demos/perturbation.py`): the
robot executes the operator's arm targets plus correlated noise of S mrad per joint (correlation
time `--perturb-tau-s`), the episode records the commanded targets as `action` and the executed
ones as `action.executed`. `--grasp-spread-mm D` has the operators take hold up to D mm off the
centre of the pinched faces, across the pinch axis (`OperatorConfig.grasp_spread_m`), so the held
object sits off the pinch centre and their placing (which aims the object, as seen, at its
target) makes up for it: demonstrations whose placing depends on where the object is in the hand.
`--approach-offset-mm D` sets how far off the pre-grasp point the operators hover before they look
and correct (uniform in +-D per axis, `OperatorConfig.approach_offset_m`; default 10): at 0 only
their seeing and moving errors are left to correct. `--place-height-spread-mm H` has them come in
over each place target up to H mm higher than the task's carry height (uniform per place,
`OperatorConfig.place_height_spread_m`): demonstrations that come down onto the target from a
range of heights. `--haptic-events S` gives a share S of each vibration motor's duty to contact
events (`teleop/haptics.py`): a firm grip holds the paper's pressure mapping at full duty, so a
cube landing on the one below changes the pad map but not the vibration; with events rendered
the landing can be felt, and the CubeStack operators (haptics on) stop a cube's descent where
they feel it land: demonstrations whose release depends on contact. `--align-tolerance-mm T` sets
how closely the PegInHole operators line the tube up with the hole by eye before they push
(`OperatorConfig.hole_align_tolerance_m`; default 0.8, under the 1.5 mm clearance): at 2-3 mm
they line up about as well as a policy's camera resolves the hole and leave the rest to the
pinch's compliance, demonstrations whose push does not wait for sub-millimetre corrections.
`--push-slip-drop F` has the PegInHole operators (haptics on) stop a push where they feel the tube
slip in the pinch, the index's felt duty dropping by the share F (`OperatorConfig.push_slip_drop`;
a jammed tube stays put while the fingers slide down it), then lift, line up and push again:
demonstrations whose reaction to a jammed push comes from touch, not from a look afterwards;
`--retry-align-tolerance-mm T` has them line up again that closely after a jam.
`--grasp-miss-share P` has the operators misjudge the first attempt of a share P of their picks
(`OperatorConfig.grasp_miss_share`): the pinch closes 40 mm too high (on air, over a 5 cm cube),
the lift shows the object stayed down, and they open, rise and take hold again: demonstrations of
the recovery from a failed grasp, which the operators otherwise rarely need; the converted
dataset records the mistaken steps, which training can leave out (`train.skip_mistakes`).

Episode i uses seed `seed + i` and lands in `<out>/episode_<i>.npz`. A run can be interrupted and
started again with the same arguments: finished episodes are skipped, a corrupt one is reported
by name, set aside as `*.corrupt` and recorded again. Failed episodes are kept, marked in their
metadata. At the end `<out>/summary.json` holds the success rate, the mean completion time of the
successes and the failure reasons over all the folder's episodes, and how many of them this run
recorded (`recorded`) in how long (`wall_time_s`: a resumed run's own time); `--videos K`
renders the first K episodes to `<out>/videos/`.
An operator episode also ends when its operator has finished its script (a few seconds after
its last movement) or given up, with `truncation_reason` "operator_finished" / "operator_gave_up".

`--backend ray` records every episode as a Ray task, on this machine or across a cluster
(`vihateleop_envs.distributed`); the episode comes back to this process, which writes it, so the
folder, the resume and the episodes themselves are those of the local backend.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from vihateleop_envs.demos.format import CorruptEpisodeError, episode_path, read_episode
from vihateleop_envs.demos.perturbation import PerturbationConfig
from vihateleop_envs.demos.recording import PARALLEL_CHOICES, check_parallel, episode_row, record_episode
from vihateleop_envs.episode import summarise
from vihateleop_envs.errors import ConfigError, MissingExtraError
from vihateleop_envs.files import write_bytes_atomic, write_text_atomic

logger = logging.getLogger("vihateleop.collect")

SOURCES = ("expert", "operator")
OPERATOR_OVERRIDES = ("grasp_spread_m", "approach_offset_m", "place_height_spread_m", "hole_align_tolerance_m", "push_slip_drop",
                      "retry_align_tolerance_m", "grasp_miss_share")
"""The `OperatorConfig` fields a collection may set."""


def _check_config(out: Path, config: dict[str, Any]) -> None:
    path = out / "collection.json"
    if path.is_file():
        previous = json.loads(path.read_text())
        changed = {k: (previous.get(k), config.get(k)) for k in {**previous, **config} if previous.get(k) != config.get(k)}
        if changed:
            raise ConfigError(
                f"{out} was collected with other settings ({', '.join(f'{k}: {a!r} -> {b!r}' for k, (a, b) in changed.items())}); "
                "use another --out or the original settings"
            )


def _exit_with_parent(parent_pid: int, poll_s: float = 1.0) -> None:
    """Worker initializer: end this worker when the collecting process is gone (killed with
    SIGKILL it cannot stop its pool, and a worker holds a simulation worth hundreds of MB)."""
    import threading

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()


def _write_json(path: Path, payload: dict) -> None:
    write_text_atomic(path, json.dumps(payload, indent=2))


def _existing(out: Path, index: int, config: dict[str, Any]) -> dict[str, Any] | None:
    """The summary row of a finished episode, None if it must be (re)collected.

    The whole file is read and validated (a damaged block in the middle of an archive is found
    here, not later by the converter); a corrupt file is set aside as `*.corrupt`. A readable
    episode of another task, seed or source is an error: it is someone else's data.
    """
    path = episode_path(out, index)
    if not path.exists():
        return None
    try:
        meta = read_episode(path).meta
    except CorruptEpisodeError as err:
        aside = path.with_suffix(".npz.corrupt")
        os.replace(path, aside)
        logger.warning("corrupt episode %s (%s); moved to %s and recording it again", path, err.reason, aside.name)
        return None
    expected = {"task": config["task"], "seed": config["seed"] + index, "source": config["source"]}
    wrong = {k: (meta.get(k), v) for k, v in expected.items() if meta.get(k) != v}
    if wrong:
        found = ", ".join(f"{k} {a!r} (this collection: {b!r})" for k, (a, b) in wrong.items())
        raise ConfigError(f"{path} is not an episode of this collection: {found}; use another --out")
    return episode_row(index, meta)


def record_episode_remote(*args) -> tuple[dict[str, Any], bytes]:
    """`record_episode` on a Ray worker: recorded into a private temporary folder there, returned
    to the driver as (summary row, the episode file's bytes), which the driver writes."""
    import shutil
    import tempfile

    folder = tempfile.mkdtemp(prefix="vihateleop-episode-")
    try:
        task, source, index, seed, _out, _video, *operator_settings = args
        row = record_episode(task, source, index, seed, folder, False, *operator_settings)
        return row, episode_path(folder, index).read_bytes()
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _record_on_ray(args: list[tuple], out: Path, workers: int, address: str | None):
    """Yield the summary rows of `record_episode` jobs run as Ray tasks, writing each episode here."""
    from vihateleop_envs.distributed import run_tasks

    for _, (row, data) in run_tasks(record_episode_remote, args, address=address, num_cpus=workers):
        write_bytes_atomic(episode_path(out, row["index"]), data)
        yield row


def _collection_config(task: str, episodes: int, source: str, seed: int, workers: int, videos: int, haptics: bool | None,
                       parallel: str | None, backend: str, address: str | None,
                       perturbation: PerturbationConfig | None = None, grasp_spread_m: float = 0.0,
                       approach_offset_m: float | None = None, place_height_spread_m: float = 0.0,
                       haptic_events: float = 0.0, hole_align_tolerance_m: float | None = None,
                       push_slip_drop: float = 0.0, retry_align_tolerance_m: float = 0.0,
                       grasp_miss_share: float = 0.0) -> dict[str, Any]:  # fmt: skip
    """The collection's identity (collection.json), every argument checked before anything runs."""
    import vihateleop_envs
    from vihateleop_envs.distributed import check_backend

    if task not in vihateleop_envs.TASKS:
        raise ConfigError(f"unknown task {task!r}; available: {sorted(vihateleop_envs.TASKS)}")
    if source not in SOURCES:
        raise ConfigError(f"unknown source {source!r}; available: {list(SOURCES)}")
    if episodes < 1 or workers < 1 or videos < 0:
        raise ConfigError("--episodes and --workers must be >= 1 and --videos >= 0")
    check_backend(backend, address, videos)
    config = {"task": task, "source": source, "seed": seed, "format": "vihateleop-raw-v1"}
    if source == "operator":
        haptics = True if haptics is None else bool(haptics)
        parallel = "on" if parallel is None else parallel
        check_parallel(parallel)
        config |= {"haptics": haptics, "parallel": parallel}
        if perturbation is not None and perturbation.sigma_rad > 0:  # absent when off: earlier collections resume
            config["perturbation"] = asdict(perturbation)
        if not (math.isfinite(grasp_spread_m) and 0 <= grasp_spread_m <= 0.02):
            raise ConfigError(f"--grasp-spread-mm must lie in [0, 20] (the pads are 24 mm long), got {grasp_spread_m * 1e3:g}")
        if grasp_spread_m > 0:  # likewise absent at 0
            config["grasp_spread_m"] = float(grasp_spread_m)
        if approach_offset_m is not None:  # absent when not given: earlier collections resume
            if not (math.isfinite(approach_offset_m) and 0 <= approach_offset_m <= 0.03):
                raise ConfigError(f"--approach-offset-mm must lie in [0, 30], got {approach_offset_m * 1e3:g}")
            config["approach_offset_m"] = float(approach_offset_m)
        if not (math.isfinite(place_height_spread_m) and 0 <= place_height_spread_m <= 0.1):
            raise ConfigError(f"--place-height-spread-mm must lie in [0, 100], got {place_height_spread_m * 1e3:g}")
        if place_height_spread_m > 0:  # absent at 0
            config["place_height_spread_m"] = float(place_height_spread_m)
        if not (math.isfinite(haptic_events) and 0 <= haptic_events <= 0.5):
            raise ConfigError(f"--haptic-events must lie in [0, 0.5] (a share of the motor's duty), got {haptic_events:g}")
        if haptic_events > 0:  # absent at 0
            config["haptic_events"] = float(haptic_events)
        if hole_align_tolerance_m is not None:  # absent when not given
            if not (math.isfinite(hole_align_tolerance_m) and 0.0002 <= hole_align_tolerance_m <= 0.01):
                raise ConfigError(f"--align-tolerance-mm must lie in [0.2, 10], got {hole_align_tolerance_m * 1e3:g}")
            config["hole_align_tolerance_m"] = float(hole_align_tolerance_m)
        if not (math.isfinite(push_slip_drop) and 0 <= push_slip_drop < 1):
            raise ConfigError(f"--push-slip-drop must lie in [0, 1) (a share of the felt duty), got {push_slip_drop:g}")
        if push_slip_drop > 0:  # absent at 0
            config["push_slip_drop"] = float(push_slip_drop)
        if retry_align_tolerance_m:  # absent at 0 (as closely as the first line-up)
            if not (math.isfinite(retry_align_tolerance_m) and 0.0002 <= retry_align_tolerance_m <= 0.01):
                raise ConfigError(f"--retry-align-tolerance-mm must lie in [0.2, 10], got {retry_align_tolerance_m * 1e3:g}")
            config["retry_align_tolerance_m"] = float(retry_align_tolerance_m)
        if not (math.isfinite(grasp_miss_share) and 0 <= grasp_miss_share <= 1):
            raise ConfigError(f"--grasp-miss-share must lie in [0, 1] (a share of the picks), got {grasp_miss_share:g}")
        if grasp_miss_share > 0:  # absent at 0
            config["grasp_miss_share"] = float(grasp_miss_share)
    elif (haptics is not None or parallel is not None or perturbation is not None or grasp_spread_m or approach_offset_m is not None
          or place_height_spread_m or haptic_events or hole_align_tolerance_m is not None or push_slip_drop
          or retry_align_tolerance_m or grasp_miss_share):
        raise ConfigError("haptics, parallel, perturbation, grasp spread, approach offset, place height spread, haptic events, "
                          "align tolerances, push slip drop and grasp miss share are settings of the operator source "
                          "(--source operator)")  # fmt: skip
    return config


def collect(task: str, episodes: int, out: Path, seed: int = 0, source: str = "expert", workers: int = 1, videos: int = 0,
            progress: bool = True, haptics: bool | None = None, parallel: str | None = None, backend: str = "local",
            address: str | None = None, perturbation: PerturbationConfig | None = None,
            grasp_spread_m: float = 0.0, approach_offset_m: float | None = None,
            place_height_spread_m: float = 0.0, haptic_events: float = 0.0,
            hole_align_tolerance_m: float | None = None, push_slip_drop: float = 0.0,
            retry_align_tolerance_m: float = 0.0, grasp_miss_share: float = 0.0) -> dict[str, Any]:  # fmt: skip
    """Record `episodes` episodes (resuming), returning the summary that is also written to
    `out/summary.json`. `haptics` (default True), `parallel` (default "on"), `perturbation`
    (default none), `grasp_spread_m` (default 0, `OperatorConfig.grasp_spread_m`),
    `approach_offset_m` (default None, the `OperatorConfig` default), `place_height_spread_m`
    (default 0), `haptic_events` (default 0: the paper's haptic mapping; else the share of
    the duty given to contact events, `HapticsConfig.transient_share`) and
    `hole_align_tolerance_m` (default None, the `OperatorConfig` default), `push_slip_drop`,
    `retry_align_tolerance_m` and `grasp_miss_share` (default 0, the `OperatorConfig` fields) are operator settings.
    `backend="ray"` records each episode as a Ray task (`vihateleop_envs.distributed`; `address`
    picks the cluster, `workers` the CPUs of a private local instance); the episodes are the same."""
    config = _collection_config(task, episodes, source, seed, workers, videos, haptics, parallel, backend, address, perturbation,
                                grasp_spread_m, approach_offset_m, place_height_spread_m, haptic_events,
                                hole_align_tolerance_m, push_slip_drop, retry_align_tolerance_m, grasp_miss_share)  # fmt: skip
    haptics, parallel = config.get("haptics"), config.get("parallel")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} is a file, not a folder")
    _check_config(out, config)
    rows: dict[int, dict[str, Any]] = {}
    todo = []
    for index in range(episodes):
        row = _existing(out, index, config)
        if row is None:
            todo.append(index)
        else:
            rows[index] = row
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".episode_*.tmp"):  # half-written by a killed run (a finished write renames its file)
        logger.warning("removing %s left by an interrupted collection", stale.name)
        stale.unlink()
    if not (out / "collection.json").is_file():  # written once the folder is known to hold only this collection
        _write_json(out / "collection.json", config)
    if rows:
        logger.info("%d of %d episodes already in %s; recording the other %d", len(rows), episodes, out, len(todo))
    started = time.perf_counter()
    from tqdm import tqdm

    label = source if source != "operator" else f"operator, haptics {'on' if haptics else 'off'}"
    if "perturbation" in config:
        label += f", perturbed {1000 * config['perturbation']['sigma_rad']:g} mrad"
    if "grasp_spread_m" in config:
        label += f", grasp spread {1000 * config['grasp_spread_m']:g} mm"
    if "approach_offset_m" in config:
        label += f", approach offset {1000 * config['approach_offset_m']:g} mm"
    if "place_height_spread_m" in config:
        label += f", place height spread {1000 * config['place_height_spread_m']:g} mm"
    if "haptic_events" in config:
        label += f", haptic events {config['haptic_events']:g}"
    if "hole_align_tolerance_m" in config:
        label += f", hole align tolerance {1000 * config['hole_align_tolerance_m']:g} mm"
    if "push_slip_drop" in config:
        label += f", push slip drop {config['push_slip_drop']:g}"
    if "retry_align_tolerance_m" in config:
        label += f", retry align tolerance {1000 * config['retry_align_tolerance_m']:g} mm"
    if "grasp_miss_share" in config:
        label += f", grasp miss share {config['grasp_miss_share']:g}"
    bar = tqdm(total=episodes, initial=len(rows), desc=f"{task} ({label})", unit="ep", disable=not progress)
    overrides = {k: config[k] for k in OPERATOR_OVERRIDES if k in config}
    extra = ((haptics, parallel, perturbation if "perturbation" in config else None, overrides, config.get("haptic_events", 0.0))
             if source == "operator" else ())  # fmt: skip
    args = [(task, source, i, seed + i, str(out), i < videos, *extra) for i in todo]
    with contextlib.ExitStack() as stack:
        if backend == "ray":
            finished = _record_on_ray(args, out, workers, address)
        elif workers == 1:
            finished = (record_episode(*a) for a in args)
        else:
            pool = stack.enter_context(ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"),
                                                           initializer=_exit_with_parent, initargs=(os.getpid(),)))  # fmt: skip
            finished = (future.result() for future in as_completed([pool.submit(record_episode, *a) for a in args]))
        for row in finished:
            rows[row["index"]] = row
            bar.update()
            bar.set_postfix(success=f"{sum(r['success'] for r in rows.values())}/{len(rows)}")
    bar.close()
    ordered = [rows[i] for i in range(episodes)]
    summary = {"task": task, "source": source, "seed": seed,
               **{k: v for k, v in config.items() if k in ("haptics", "parallel", "perturbation", "haptic_events", *OPERATOR_OVERRIDES)},
               **summarise(ordered),
               "recorded": len(todo), "wall_time_s": round(time.perf_counter() - started, 1), "workers": workers, "backend": backend,
               "episodes_detail": ordered}  # fmt: skip
    _write_json(out / "summary.json", summary)
    return summary


def main(argv: list[str] | None = None) -> int:
    import vihateleop_envs

    parser = argparse.ArgumentParser(prog="vihateleop-collect", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", required=True, choices=sorted(vihateleop_envs.TASKS))
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--out", type=Path, required=True, help="folder for the episode files")
    parser.add_argument("--seed", type=int, default=0, help="episode i uses seed + i")
    parser.add_argument("--source", choices=SOURCES, default="expert", help="who drives the robot")
    parser.add_argument("--haptics", choices=("on", "off"), default=None,
                        help="operator source: vibration feedback to the operator (default on)")
    parser.add_argument("--parallel", choices=PARALLEL_CHOICES, default=None,
                        help="operator source: the retargeter's parallelism term (default on; task = the paper's per-task rule)")
    parser.add_argument("--perturb-mrad", type=float, default=None,
                        help="operator source: correlated noise on the executed arm targets, mrad per joint (DART; default none)")
    parser.add_argument("--grasp-spread-mm", type=float, default=0.0,
                        help="operator: take hold up to this far off the centre of the pinched faces, across the pinch axis "
                             "(uniform per grasp; default 0, the centre)")  # fmt: skip
    parser.add_argument("--approach-offset-mm", type=float, default=None,
                        help="operator: how far off the pre-grasp point they hover before correcting, uniform in +-D per axis "
                             "(default the operators' 10)")  # fmt: skip
    parser.add_argument("--place-height-spread-mm", type=float, default=0.0,
                        help="operator: come in over each place target up to this much higher than the task's carry height "
                             "(uniform per place; default 0)")  # fmt: skip
    parser.add_argument("--haptic-events", type=float, default=0.0,
                        help="operator: give this share of each vibration motor's duty to contact events (rises of the pad's "
                             "deformation), so that a landing through a held object can be felt; operators who feel them set "
                             "cubes down by feel (default 0: the paper's pressure mapping)")  # fmt: skip
    parser.add_argument("--align-tolerance-mm", type=float, default=None,
                        help="operator: how closely to line a held object up with a hole by eye before pushing it in "
                             "(PegInHole; default 0.8, under the 1.5 mm clearance)")  # fmt: skip
    parser.add_argument("--push-slip-drop", type=float, default=0.0,
                        help="operator, haptics on: stop a push into a hole where the held object is felt slipping in the "
                             "pinch (the pinching finger's felt duty drops by this share), lift, line up, push again "
                             "(PegInHole; default 0: push the whole way, then look)")  # fmt: skip
    parser.add_argument("--retry-align-tolerance-mm", type=float, default=0.0,
                        help="operator: after a jammed push, line the object up again this closely (PegInHole; default: "
                             "as closely as the first time, --align-tolerance-mm)")  # fmt: skip
    parser.add_argument("--grasp-miss-share", type=float, default=0.0,
                        help="operator: misjudge the first attempt of this share of the picks (closing 40 mm too high), "
                             "see it fail on the lift and take hold again (default 0: never)")  # fmt: skip
    parser.add_argument("--perturb-tau-s", type=float, default=0.5, help="--perturb-mrad: the noise's correlation time, s")
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="parallel processes")
    parser.add_argument("--videos", type=int, default=0, help="render the first K episodes to <out>/videos/")
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="local: worker processes on this machine; ray: one Ray task per episode, on this machine or a cluster")
    parser.add_argument("--address", help="--backend ray: a running Ray cluster (auto, or HOST:PORT of its head); default a private local one")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        haptics = None if args.haptics is None else args.haptics == "on"
        perturbation = None if args.perturb_mrad is None else PerturbationConfig(args.perturb_mrad / 1000, args.perturb_tau_s)
        summary = collect(args.task, args.episodes, args.out, args.seed, args.source, args.workers, args.videos,
                          haptics=haptics, parallel=args.parallel, backend=args.backend, address=args.address,
                          perturbation=perturbation, grasp_spread_m=args.grasp_spread_mm / 1000,
                          approach_offset_m=None if args.approach_offset_mm is None else args.approach_offset_mm / 1000,
                          place_height_spread_m=args.place_height_spread_mm / 1000, haptic_events=args.haptic_events,
                          hole_align_tolerance_m=None if args.align_tolerance_mm is None else args.align_tolerance_mm / 1000,
                          push_slip_drop=args.push_slip_drop, retry_align_tolerance_m=args.retry_align_tolerance_mm / 1000,
                          grasp_miss_share=args.grasp_miss_share)  # fmt: skip
    except (ConfigError, CorruptEpisodeError, MissingExtraError) as err:
        print(f"vihateleop-collect: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # an --out that cannot be created or written
        print(f"vihateleop-collect: cannot write to {args.out}: {err.strerror or err}", file=sys.stderr)
        return 2
    brief = {k: v for k, v in summary.items() if k != "episodes_detail"}
    print(json.dumps(brief, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
