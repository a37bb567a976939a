"""`vihateleop-teleop`: run a teleoperation session on one task.

    vihateleop-teleop --task PegInHole --replay ../shared/data/human_hand/human_joint_right_mano.npy --steps 200
    vihateleop-teleop --task EggTransfer --udp 127.0.0.1:5005 --realtime --viewer --haptics serial:/dev/ttyUSB0

Input: `--replay FILE` (a `.npz` replay, see `inputs.REPLAY_FORMAT`, or bare keypoints `.npy`
(N, 21, 3) played at `--fps` with the wrist held), or `--udp HOST:PORT` (an external tracker
streaming `inputs.NETWORK_FORMAT`; the default when no replay is given). Headless by default;
`--viewer` opens MuJoCo's viewer when a display exists. `--haptics` is `null`, `log` or
`serial:PORT[,PORT_LEFT]` (one ESP32 per hand); `--haptic-events SHARE` also renders contact
events through a held object (`haptics.py`). Prints a one-line JSON summary at the end.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

import gymnasium as gym
import numpy as np

import vihateleop_envs
from vihateleop_envs.errors import ConfigError, ViHaTeleopError
from vihateleop_envs.teleop.haptics import HapticsConfig
from vihateleop_envs.teleop.inputs import OperatorInput, ReplayInput, UdpInput
from vihateleop_envs.teleop.serial_link import HapticSink, make_sink
from vihateleop_envs.teleop.session import SessionConfig, TeleopSession


def _sinks(spec: str, sides: list[str]) -> dict[str, HapticSink]:
    if spec.startswith("serial:"):
        ports = spec[len("serial:") :].split(",")
        if len(ports) != len(sides):
            raise ConfigError(f"--haptics serial needs one port per hand ({len(sides)}), got {ports}")
        return {side: make_sink(f"serial:{port}", side) for side, port in zip(sides, ports)}
    return {side: make_sink(spec, side) for side in sides}


def _source(args: argparse.Namespace, bimanual: bool) -> OperatorInput:
    if args.replay:
        if args.replay.endswith(".npy") and bimanual:
            # one recorded hand drives both: the left one gets its mirror image
            return ReplayInput.from_keypoints(np.load(args.replay), fps=args.fps, mirror_to_left=True)
        return ReplayInput.from_file(args.replay, fps=args.fps)
    host, _, port = args.udp.rpartition(":")
    if not host or not port.isdigit():
        raise ConfigError(f"--udp must be HOST:PORT, got {args.udp!r}")
    return UdpInput(host, int(port))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vihateleop-teleop", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="PegInHole", choices=sorted(vihateleop_envs.TASKS))
    parser.add_argument("--steps", type=int, default=400, help="control steps to run (20 Hz)")
    parser.add_argument("--seed", type=int, default=0)
    inputs = parser.add_mutually_exclusive_group()
    inputs.add_argument("--replay", metavar="FILE", help=".npz replay or (N, 21, 3) keypoints .npy")
    inputs.add_argument("--udp", metavar="HOST:PORT", default="127.0.0.1:5005", help="tracker stream (default)")
    parser.add_argument("--fps", type=float, default=30.0, help="rate of a keypoint .npy replay")
    parser.add_argument("--haptics", default="null", help="null | log | serial:PORT[,PORT_LEFT]")
    parser.add_argument("--haptic-events", type=float, default=0.0, metavar="SHARE",
                        help="give this share of each motor's duty to contact events (teleop/haptics.py; default 0, "
                             "the paper's pressure mapping)")  # fmt: skip
    parser.add_argument("--parallel", choices=["auto", "on", "off"], default="auto", help="fingertip parallelism term")
    parser.add_argument("--realtime", action="store_true", help="hold the 20 Hz period (live operation)")
    parser.add_argument("--viewer", action="store_true", help="MuJoCo viewer (needs a display)")
    parser.add_argument("-v", "--verbose", action="store_true")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    parallel = {"auto": None, "on": True, "off": False}[args.parallel]
    env = source = session = None
    try:
        env = gym.make(vihateleop_envs.env_id(args.task))
        sides = [robot.side for robot in env.unwrapped.robots]
        source = _source(args, bimanual=len(sides) == 2)
        session = TeleopSession(
            env, source, SessionConfig(parallel=parallel, realtime=args.realtime, haptics=HapticsConfig(transient_share=args.haptic_events)),
            sinks=_sinks(args.haptics, sides), viewer=args.viewer,
        )  # fmt: skip
        summary = session.run(args.steps, seed=args.seed)
    except (ViHaTeleopError, OSError) as err:
        print(f"vihateleop-teleop: error: {err}", file=sys.stderr)
        return 2
    finally:
        for thing in (session, source, env):
            if thing is not None:
                thing.close()
    print(json.dumps({"task": args.task, "parallel": session.parallel, **summary}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
