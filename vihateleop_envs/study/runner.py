"""Running a study protocol: every scheduled trial through the teleop stack, recorded, resumable.

A study folder holds:

- `protocol.yaml`: the protocol it runs (running it with another protocol is refused);
- `schedule.json`: the counterbalanced schedule (`schedule.make_schedule`);
- `demos/trial_<order>.npz`: each trial's episode in the raw demo format (operator inputs and
  haptic duties included);
- `trials.jsonl`: one line per finished trial (the schedule entry, success, completion time,
  failure, `stacked`, the demo path), appended and fsynced after its demo is written;
- `likert.jsonl`: one line per participant and condition block once the block is complete:
  the three ratings of a human (asked on the console), null for a synthetic participant.

Resume: a trial is done when its line is in `trials.jsonl`; running the study again runs the
rest. A line torn by a crash mid-write (the last one, without its newline) is dropped with a
warning and the trial runs again; any other malformed line is an error naming file and line.

Conditions: factor "haptics" switches the vibration feedback (the duties are computed and
recorded either way; off, the operator does not get them), parallelism on; factor
"parallelism" switches the retargeter's fingertip parallelism term, haptics as the protocol's
`haptics`. Both run with `operators.OPERATOR_SESSION`'s workspace for every participant.

Human participants run one trial at a time in schedule order, with their tracker input and
haptic devices (`HumanStation`) and a prompt before each trial. Synthetic participants do not
learn or tire and each trial is seeded, so their trials may run in any order and in parallel
processes (`workers`); the schedule still fixes which conditions and seeds they meet.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.files import write_text_atomic
from vihateleop_envs.study.protocol import LIKERT_ITEMS, Participant, StudyProtocol, operator_config
from vihateleop_envs.study.schedule import Trial, make_schedule
from vihateleop_envs.teleop.inputs import OperatorInput

logger = logging.getLogger("vihateleop.study")

TRIALS_FILE, LIKERT_FILE, SCHEDULE_FILE, PROTOCOL_FILE = "trials.jsonl", "likert.jsonl", "schedule.json", "protocol.yaml"


@dataclass
class HumanStation:
    """How a person takes part: the tracker input, the vibration devices and the console.

    Attributes:
        make_input: task name, number of arms -> the operator input for one trial.
        haptics: per side, a sink spec for the vibration motors ("null", "log", "serial:PORT").
        ask: shows a prompt and returns the answer (default `input`).
        realtime: hold the 20 Hz control period, as live operation needs.
    """

    make_input: Callable[[str, int], OperatorInput]
    haptics: dict[str, str] | None = None
    ask: Callable[[str], str] = input
    realtime: bool = True


def trial_settings(protocol: StudyProtocol, condition: str) -> tuple[bool, str]:
    """(haptics on, parallelism "on"/"off") of a condition."""
    if protocol.factor == "haptics":
        return condition == "haptics_on", "on"
    return protocol.haptics, "on" if condition == "parallelism_on" else "off"


def run_synthetic_trial(protocol: dict[str, Any], participant: dict[str, Any], trial: dict[str, Any], demo: str) -> dict[str, Any]:
    """One trial by a synthetic participant (picklable arguments: it runs in worker processes)."""
    from vihateleop_envs.demos.recording import run_operator_episode

    proto = StudyProtocol.from_dict(protocol)
    haptics, parallel = trial_settings(proto, trial["condition"])
    config = operator_config(Participant(**participant))
    row = run_operator_episode(trial["task"], trial["order"], trial["seed"], str(Path(demo).parent), False, haptics,
                               parallel, config=config, episode_file=demo)  # fmt: skip
    return _trial_row(row)


def _trial_row(row: dict[str, Any]) -> dict[str, Any]:
    """A trial's result from its episode's summary row (`demos.recording.episode_row`)."""
    stacked = row["progress"].get("stacked")
    return {"success": row["success"], "completion_time_s": row["completion_time_s"], "failure": row["failure"],
            "n_steps": row["n_steps"], "stacked": None if stacked is None else int(stacked), "wall_s": row["wall_s"]}  # fmt: skip


def run_human_trial(protocol: StudyProtocol, trial: Trial, demo: Path, station: HumanStation) -> dict[str, Any]:
    """One trial by a person at `station`: their input drives the session until the episode ends."""
    import time

    import gymnasium as gym

    import vihateleop_envs
    from vihateleop_envs.demos.recording import episode_row
    from vihateleop_envs.demos.format import write_episode
    from vihateleop_envs.demos.operators import OPERATOR_SESSION
    from vihateleop_envs.demos.recorder import EpisodeRecorder
    from vihateleop_envs.demos.teleop_recording import TeleopRecorder
    from vihateleop_envs.episode import run_episode
    from vihateleop_envs.teleop.serial_link import make_sink
    from vihateleop_envs.teleop.session import SessionConfig, TeleopSession

    haptics, parallel = trial_settings(protocol, trial.condition)
    env = gym.make(vihateleop_envs.env_id(trial.task)).unwrapped
    sides = [robot.side for robot in env.robots]
    source = station.make_input(trial.task, len(sides))
    specs = station.haptics or {}
    sinks = {side: make_sink(specs.get(side, "null") if haptics else "null", side) for side in sides}
    config = SessionConfig(arm=OPERATOR_SESSION.arm, parallel=parallel == "on", realtime=station.realtime)
    session = TeleopSession(env, source, config, sinks=sinks)
    try:
        recorder = EpisodeRecorder(task=trial.task, env_id=vihateleop_envs.env_id(trial.task), seed=trial.seed, source="teleop",
                                   control_dt_s=env.control_dt_s,
                                   source_config={"participant": trial.participant, "condition": trial.condition,
                                                  "haptics": haptics, "parallel": parallel == "on"})  # fmt: skip
        hook = TeleopRecorder(recorder, session.sides)
        session.reset(seed=trial.seed)
        session.recorder = hook
        started = time.perf_counter()
        run_episode(session.step, env.max_episode_steps, env.control_dt_s)
        episode = hook.finish(session.observation)
        write_episode(demo, episode)
    finally:
        session.close()
        source.close()
        env.close()
    return _trial_row(episode_row(trial.order, episode.meta) | {"wall_s": round(time.perf_counter() - started, 2)})


def _append_line(path: Path, row: dict[str, Any]) -> None:
    with open(path, "a") as f:
        f.write(json.dumps(row) + "\n")
        f.flush()
        os.fsync(f.fileno())


def _read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a JSON-lines file, dropping (and warning about) a last line torn mid-write."""
    if not path.is_file():
        return []
    text = path.read_text()
    lines = text.split("\n")
    rows = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError as exc:
            if number == len(lines) and not text.endswith("\n"):
                logger.warning("%s: dropping the last line, torn by an interrupted write; its trial runs again", path)
                write_text_atomic(path, "\n".join(lines[:-1]) + ("\n" if len(lines) > 1 else ""))
                break
            raise ConfigError(f"{path}:{number}: not valid JSON ({exc.msg})") from exc
    return rows


class StudyRunner:
    """Runs `protocol` into `folder` (module docstring).

    Args:
        protocol: the study protocol.
        folder: the study folder (created; an existing one must hold the same protocol).
        workers: processes for synthetic trials.
        human: the station for human participants (required when the protocol has any).
        progress: show a progress bar.
    """

    def __init__(self, protocol: StudyProtocol, folder: str | Path, workers: int = 1, human: HumanStation | None = None,
                 progress: bool = True):  # fmt: skip
        if workers < 1:
            raise ConfigError(f"workers must be >= 1, got {workers}")
        if human is None and any(p.kind == "human" for p in protocol.participants):
            raise ConfigError(f"protocol {protocol.name!r} has human participants: give their station (--human-input)")
        self.protocol, self.folder, self.workers, self.human, self.progress = protocol, Path(folder), workers, human, progress
        self.schedule = make_schedule(protocol)
        self.participants = {p.id: p for p in protocol.participants}
        self.blocks: dict[tuple[str, str], list[int]] = {}
        """(participant, condition) -> the schedule orders of that condition block."""
        for t in self.schedule:
            self.blocks.setdefault((t.participant, t.condition), []).append(t.order)

    # ------------------------------------------------------------------ files
    def prepare(self) -> None:
        import yaml

        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / PROTOCOL_FILE
        if path.is_file():
            existing = StudyProtocol.load(path)
            if existing.to_dict() != self.protocol.to_dict():
                raise ConfigError(f"{self.folder} holds another protocol ({existing.name!r}); use another folder")
        else:
            write_text_atomic(path, yaml.safe_dump(self.protocol.to_dict(), sort_keys=False))
        schedule = self.folder / SCHEDULE_FILE
        if not schedule.is_file():
            write_text_atomic(schedule, json.dumps([t.to_dict() for t in self.schedule], indent=1))

    def finished(self) -> dict[int, dict[str, Any]]:
        """The finished trials by schedule order, checked against the schedule."""
        rows = {}
        for row in _read_rows(self.folder / TRIALS_FILE):
            order = row.get("order")
            if not isinstance(order, int) or not 0 <= order < len(self.schedule):
                raise ConfigError(f"{self.folder / TRIALS_FILE}: trial order {order!r} is not in the schedule")
            expected = self.schedule[order].to_dict()
            if any(row.get(k) != v for k, v in expected.items()):
                raise ConfigError(f"{self.folder / TRIALS_FILE}: trial {order} does not match this protocol's schedule")
            rows[order] = row
        return rows

    def demo_path(self, trial: Trial) -> Path:
        return self.folder / "demos" / f"trial_{trial.order:05d}.npz"

    def _record(self, trial: Trial, outcome: dict[str, Any]) -> dict[str, Any]:
        haptics, parallel = trial_settings(self.protocol, trial.condition)
        row = trial.to_dict() | outcome | {"haptics": haptics, "parallel": parallel == "on",
                                           "demo": str(self.demo_path(trial).relative_to(self.folder))}  # fmt: skip
        _append_line(self.folder / TRIALS_FILE, row)
        return row

    # ------------------------------------------------------------------ Likert
    def _ask_rating(self, participant: str, condition: str, item: str) -> int:
        question = LIKERT_ITEMS[item]
        for _ in range(5):
            answer = self.human.ask(f"[{participant}, {condition}] {question} (1 = strongly disagree ... 5 = strongly agree): ").strip()
            if answer in {"1", "2", "3", "4", "5"}:
                return int(answer)
            print(f"  please answer with a whole number from 1 to 5 (got {answer!r})")
        raise ConfigError(f"no valid rating for {item!r} from {participant} after 5 tries")

    def _questionnaires(self, done: dict[int, dict[str, Any]]) -> None:
        """Likert rows for every block that is complete and not yet rated."""
        path = self.folder / LIKERT_FILE
        rated = {(r["participant"], r["condition"]) for r in _read_rows(path)}
        for (pid, condition), orders in self.blocks.items():
            if (pid, condition) in rated or not all(o in done for o in orders):
                continue
            if self.participants[pid].kind == "human":
                ratings = {item: self._ask_rating(pid, condition, item) for item in LIKERT_ITEMS}
                note = None
            else:
                ratings = {item: None for item in LIKERT_ITEMS}
                note = "synthetic participant: no ratings"
            _append_line(path, {"participant": pid, "condition": condition, "ratings": ratings, "note": note})

    # ------------------------------------------------------------------ running
    def run(self) -> dict[str, Any]:
        """Runs every trial not yet finished; returns {"trials", "ran", "successes"}."""
        from tqdm import tqdm

        self.prepare()
        done = self.finished()
        todo = [t for t in self.schedule if t.order not in done]
        bar = tqdm(total=len(self.schedule), initial=len(done), desc=f"study {self.protocol.name}", unit="trial",
                   disable=not self.progress)  # fmt: skip
        ran = 0
        try:
            for trial in (t for t in todo if self.participants[t.participant].kind == "human"):
                self.human.ask(f"Next: {trial.participant}, {trial.task} trial {trial.trial + 1}, {trial.condition}. "
                               "Press Enter when ready. ")  # fmt: skip
                done[trial.order] = self._record(trial, run_human_trial(self.protocol, trial, self.demo_path(trial), self.human))
                ran += 1
                bar.update()
                self._questionnaires(done)
            synthetic = [t for t in todo if self.participants[t.participant].kind == "synthetic"]
            args = [(self.protocol.to_dict(), asdict(self.participants[t.participant]), t.to_dict(), str(self.demo_path(t)))
                    for t in synthetic]  # fmt: skip
            if self.workers == 1:
                for trial, a in zip(synthetic, args):
                    done[trial.order] = self._record(trial, run_synthetic_trial(*a))
                    ran += 1
                    bar.update()
                    self._questionnaires(done)
            else:
                with ProcessPoolExecutor(max_workers=self.workers, mp_context=get_context("spawn")) as pool:
                    futures = {pool.submit(run_synthetic_trial, *a): trial for trial, a in zip(synthetic, args)}
                    for future in as_completed(futures):
                        trial = futures[future]
                        done[trial.order] = self._record(trial, future.result())
                        ran += 1
                        bar.update()
                        self._questionnaires(done)
        finally:
            bar.close()
        self._questionnaires(done)
        return {"trials": len(done), "ran": ran, "successes": sum(bool(r["success"]) for r in done.values())}
