"""The study runner on real episodes: synthetic and replayed-human participants, crash and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vihateleop_envs.demos.format import read_episode
from vihateleop_envs.errors import ConfigError
from vihateleop_envs.study.analysis import analyse
from vihateleop_envs.study.cli import human_input, main as study_main
from vihateleop_envs.study.protocol import StudyProtocol, operator_config
from vihateleop_envs.study.runner import HumanStation, StudyRunner

HUMAN_KEYPOINTS = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "human_hand" / "mediapipe_world_landmarks.npy"
SYNTHETIC = {"name": "sim", "seed": 5, "tasks": ["EggTransfer"], "trials_per_condition": 1,
             "participants": [{"id": "P1", "kind": "synthetic", "operator": {"speed_factor": [0.9, 1.0], "noise_scale": 1.2}}]}  # fmt: skip


def write_protocol(folder: Path, raw: dict) -> Path:
    import yaml

    path = folder / "protocol_in.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def without_wall(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def read_rows(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_a_killed_study_resumes_at_the_next_trial_and_matches_an_uninterrupted_one(tmp_path):
    protocol_file = write_protocol(tmp_path, SYNTHETIC)
    out = tmp_path / "study"
    env = os.environ | {"PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "vihateleop_envs.study.cli", "run", str(protocol_file), "--out", str(out),
                             "--workers", "1"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    trials = out / "trials.jsonl"
    deadline = time.monotonic() + 240
    while not (trials.is_file() and trials.read_text().count("\n") >= 1):
        assert proc.poll() is None and time.monotonic() < deadline, "the first trial never finished"
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    first = read_rows(trials)
    assert len(first) == 1 and first[0]["order"] == 0
    with open(trials, "a") as f:
        f.write('{"order": 1, "participant": "P')  # a write torn by the crash

    summary = StudyRunner(StudyProtocol.load(protocol_file), out, progress=False).run()
    assert summary["trials"] == 2 and summary["ran"] == 1
    rows = read_rows(trials)
    assert [r["order"] for r in rows] == [0, 1] and rows[0] == first[0]
    assert {r["condition"] for r in rows} == {"haptics_on", "haptics_off"} and rows[0]["seed"] == rows[1]["seed"]
    for row in rows:
        episode = read_episode(out / row["demo"])
        assert episode.meta["source"] == "operator" and episode.meta["success"] == row["success"]
        assert episode.meta["source_config"]["haptics"] == row["haptics"]
        assert "operator.keypoints" in episode.arrays and "haptics.duty" in episode.arrays
    likert = read_rows(out / "likert.jsonl")
    assert len(likert) == 2 and all(v is None for r in likert for v in r["ratings"].values())

    again = tmp_path / "again"
    assert StudyRunner(StudyProtocol.load(protocol_file), again, progress=False).run()["ran"] == 2
    assert without_wall(read_rows(again / "trials.jsonl")) == without_wall(rows)  # same seed, same trials
    result = analyse(out)
    assert result["tasks"]["EggTransfer"]["participants"] == 1


def test_a_human_participant_is_prompted_and_rates_each_condition(tmp_path):
    raw = SYNTHETIC | {"name": "human", "participants": [{"id": "H1", "kind": "human"}]}
    answers = iter(["", "7", "4", "3", "5", "", "2", "2", "1"])  # Enter, ratings (one invalid), Enter, ratings
    prompts = []

    def ask(prompt: str) -> str:
        prompts.append(prompt)
        return next(answers)

    station = HumanStation(human_input(f"replay:{HUMAN_KEYPOINTS}"), ask=ask, realtime=False)
    summary = StudyRunner(StudyProtocol.from_dict(raw), tmp_path, human=station, progress=False).run()
    assert summary["ran"] == 2
    rows = read_rows(tmp_path / "trials.jsonl")
    episode = read_episode(tmp_path / rows[0]["demo"])
    assert episode.meta["source"] == "teleop" and episode.meta["source_config"]["participant"] == "H1"
    recorded, human = episode.arrays["operator.keypoints"][:, 0], np.load(HUMAN_KEYPOINTS)
    closest = np.abs(recorded[:50, None] - human[None, :80]).max(axis=(2, 3)).min(axis=1)
    assert closest.max() < 1e-5  # every frame sent is one of the person's recorded hand poses
    likert = read_rows(tmp_path / "likert.jsonl")
    assert [r["condition"] for r in likert] == [rows[0]["condition"], rows[1]["condition"]]
    assert likert[0]["ratings"] == {"ease": 4, "contact_clarity": 3, "grasp_confidence": 5}
    assert likert[1]["ratings"] == {"ease": 2, "contact_clarity": 2, "grasp_confidence": 1}
    assert sum("Press Enter" in p for p in prompts) == 2
    rated = analyse(tmp_path)["likert"]["ease"]
    assert rated["n"] == 1 and rated[rows[0]["condition"]][0] in (4.0, 2.0)


def test_bad_protocols_and_result_files_are_clear_errors(tmp_path):
    with pytest.raises(ConfigError, match="unknown operator parameters"):
        StudyProtocol.from_dict(SYNTHETIC | {"participants": [{"id": "P1", "operator": {"speed": 2.0}}]})
    with pytest.raises(ConfigError, match="noise_scale"):
        StudyProtocol.from_dict(SYNTHETIC | {"participants": [{"id": "P1", "operator": {"noise_scale": -1}}]})
    with pytest.raises(ConfigError, match="human participants"):
        StudyRunner(StudyProtocol.from_dict(SYNTHETIC | {"participants": [{"id": "H1", "kind": "human"}]}), tmp_path)
    noisy = operator_config(StudyProtocol.from_dict(SYNTHETIC).participants[0])
    assert noisy.speed_factor == (0.9, 1.0) and noisy.tremor_rms_m == pytest.approx(1.2 * 0.0002)

    runner = StudyRunner(StudyProtocol.from_dict(SYNTHETIC), tmp_path, progress=False)
    runner.prepare()
    with pytest.raises(ConfigError, match="another protocol"):
        StudyRunner(StudyProtocol.from_dict(SYNTHETIC | {"seed": 6}), tmp_path).prepare()
    row = runner.schedule[0].to_dict() | {"success": True, "completion_time_s": 3.0}
    (tmp_path / "trials.jsonl").write_text("not json\n" + json.dumps(row) + "\n")
    with pytest.raises(ConfigError, match=r"trials.jsonl:1: not valid JSON"):
        runner.finished()
    (tmp_path / "trials.jsonl").write_text(json.dumps(row | {"seed": 1}) + "\n")
    with pytest.raises(ConfigError, match="does not match"):
        runner.finished()
    assert study_main(["analyze", str(tmp_path / "nowhere")]) == 2
