"""`vihateleop-study`: run a haptic-feedback study protocol, then analyse it.

    vihateleop-study run configs/study/sim_haptics.yaml --out results/study/haptics [--workers 2]
        [--human-input udp:127.0.0.1:5005 | replay:keypoints.npy] [--haptics serial:/dev/ttyUSB0[,/dev/ttyUSB1]]
    vihateleop-study analyze results/study/haptics [--zero-method wilcox|pratt|zsplit]

`run` resumes an interrupted study (`runner.py`); `analyze` writes `analysis.json`, `report.md`
(tables shaped like the paper's II-III, and the cube ablation for a parallelism study) and
`success.png` into the study folder, and prints the report.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from pathlib import Path

import numpy as np

from vihateleop_envs.errors import ConfigError, ViHaTeleopError
from vihateleop_envs.study.analysis import analyse, markdown, plot
from vihateleop_envs.study.protocol import StudyProtocol
from vihateleop_envs.study.runner import HumanStation, StudyRunner
from vihateleop_envs.teleop.inputs import OperatorInput, ReplayInput, UdpInput


def human_input(spec: str):
    """A factory (task, number of arms) -> input from "udp:HOST:PORT" or "replay:FILE" (.npz, .npy keypoints)."""
    kind, _, rest = spec.partition(":")
    if kind == "udp":
        host, _, port = rest.rpartition(":")
        if not host or not port.isdigit():
            raise ConfigError(f"--human-input udp needs HOST:PORT, got {spec!r}")
        return lambda task, arms: UdpInput(host, int(port))
    if kind == "replay" and rest:
        path = Path(rest)
        if not path.is_file():
            raise ConfigError(f"--human-input replay file {path} does not exist")

        def replay(task: str, arms: int) -> OperatorInput:
            if path.suffix == ".npy":
                return ReplayInput.from_keypoints(np.load(path), mirror_to_left=arms == 2)
            return ReplayInput.from_file(path)

        return replay
    raise ConfigError(f"--human-input must be udp:HOST:PORT or replay:FILE, got {spec!r}")


def haptic_devices(spec: str | None) -> dict[str, str] | None:
    if not spec:
        return None
    if not spec.startswith("serial:"):
        return {"right": spec, "left": spec}
    ports = spec[len("serial:") :].split(",")
    return {side: f"serial:{port}" for side, port in zip(("right", "left"), ports)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="vihateleop-study", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="run (or resume) a protocol")
    run.add_argument("protocol", type=Path, help="protocol YAML (vihateleop_envs/study/protocol.py)")
    run.add_argument("--out", type=Path, required=True, help="study folder")
    run.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="processes for synthetic trials")
    run.add_argument("--human-input", help="udp:HOST:PORT (tracker stream) or replay:FILE, for human participants")
    run.add_argument("--haptics", help="vibration devices for human participants: serial:PORT[,PORT_LEFT], log or null")
    run.add_argument("--no-realtime", action="store_true", help="do not hold the 20 Hz period for human trials (replays)")
    analyze = commands.add_parser("analyze", help="tables and plots of a study folder")
    analyze.add_argument("folder", type=Path)
    analyze.add_argument("--zero-method", choices=("wilcox", "pratt", "zsplit"), default="wilcox",
                         help="how the Wilcoxon test treats zero differences (SciPy's zero_method)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        if args.command == "run":
            protocol = StudyProtocol.load(args.protocol)
            station = None
            if args.human_input:
                station = HumanStation(human_input(args.human_input), haptic_devices(args.haptics), realtime=not args.no_realtime)
            summary = StudyRunner(protocol, args.out, workers=args.workers, human=station).run()
            print(json.dumps({"study": protocol.name, "out": str(args.out), **summary}))
            return 0
        result = analyse(args.folder, args.zero_method)
        (args.folder / "analysis.json").write_text(json.dumps(result, indent=2))
        report = markdown(result)
        (args.folder / "report.md").write_text(report)
        plot(result, args.folder / "success.png")
        print(report)
        print(f"wrote {args.folder}/ (analysis.json, report.md, success.png)")
        return 0
    except (ViHaTeleopError, OSError) as err:
        print(f"vihateleop-study: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
