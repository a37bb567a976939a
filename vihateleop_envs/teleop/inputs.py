"""Operator input sources behind one interface: recorded replays, a network stream, and (next
issue) synthetic operators.

An `OperatorInput` is polled by the session loop: `read(t_s)` returns the newest
`OperatorFrame` at session time `t_s` (seconds since `reset()`), or None while nothing has
arrived. A frame holds, per hand ("right", "left"), a `HandInput`: the wrist pose in the
tracker frame (`Pose`, wxyz; None when the tracker lost it), the 21 MediaPipe-ordered keypoints
in metres in any frame (MediaPipe world landmarks, or already the hand frame H: the retargeting
front end rebuilds H from the keypoints themselves), and whether the operator is engaged
(clutch: while False the robot holds its command).

Sources
-------
- `ReplayInput`: frames recorded in a file (`save_replay`/`load_replay`, `.npz`; see
  `REPLAY_FORMAT`) or bare keypoint arrays (N, 21, 3) such as `human_joint_right_mano.npy`,
  played back at their own rate with sample-and-hold.
- `UdpInput`: JSON datagrams from an external tracker process (MediaPipe on the undistorted
  fisheye image, a Vive bridge) on localhost; `encode_message` / `send_frame` build them. One
  datagram is one frame, `NETWORK_FORMAT` documents the fields. Reading never blocks; malformed
  datagrams are counted and logged, never raised; a stream that falls silent for `timeout_s`
  disengages every hand.
- Synthetic operators implement `OperatorInput` (the demo-collection issue).
"""

from __future__ import annotations

import json
import logging
import socket
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.errors import TeleopInputError
from vihateleop_envs.teleop.frames import Pose
from vihateleop_envs.teleop.keypoints import N_KEYPOINTS, mirror_hand_frame, to_hand_frame

logger = logging.getLogger(__name__)

SIDES = ("right", "left")


@dataclass(frozen=True)
class HandInput:
    """One hand of the operator at one instant.

    Attributes:
        wrist: T_tracker_wrist (None: not tracked).
        keypoints_m: (21, 3) MediaPipe-ordered keypoints, metres (None: not tracked).
        engaged: whether the robot should follow this hand.
    """

    wrist: Pose | None = None
    keypoints_m: np.ndarray | None = None
    engaged: bool = True

    def __post_init__(self) -> None:
        if self.wrist is not None and not isinstance(self.wrist, Pose):
            raise TeleopInputError(f"wrist must be a Pose or None, got {type(self.wrist).__name__}")
        if self.keypoints_m is not None:
            kp = np.asarray(self.keypoints_m, dtype=float)
            if kp.shape != (N_KEYPOINTS, 3):
                raise TeleopInputError(f"keypoints must have shape (21, 3), got {kp.shape}")
            kp = kp.copy()
            kp.setflags(write=False)
            object.__setattr__(self, "keypoints_m", kp)


@dataclass(frozen=True)
class OperatorFrame:
    """Everything the operator sent for one instant: `t_s` (source time, s) and the hands."""

    t_s: float
    hands: dict[str, HandInput] = field(default_factory=dict)

    def __post_init__(self) -> None:
        bad = [side for side in self.hands if side not in SIDES]
        if bad:
            raise TeleopInputError(f"hand names must be in {SIDES}, got {bad}")

    def hand(self, side: str) -> HandInput | None:
        return self.hands.get(side)


class OperatorInput(ABC):
    """A source of operator frames, polled by the session loop."""

    @abstractmethod
    def reset(self) -> None:
        """Start over (replays rewind; live sources drop what is queued)."""

    @abstractmethod
    def read(self, t_s: float) -> OperatorFrame | None:
        """The newest frame at session time `t_s` (s since `reset`), or None if none yet."""

    @property
    def finished(self) -> bool:
        """True once a finite source has nothing more to give (live sources: never)."""
        return False

    def close(self) -> None:
        """Release resources (idempotent)."""


# --------------------------------------------------------------------------- replay
REPLAY_FORMAT = """Replay file (.npz): `fps` (scalar), and per recorded side ("right"/"left")
`<side>_wrist` (N, 7) [x, y, z, qw, qx, qy, qz] in the tracker frame (NaN rows: not tracked),
`<side>_keypoints` (N, 21, 3) metres (NaN: not tracked), `<side>_engaged` (N,) bool."""


class ReplayInput(OperatorInput):
    """Plays recorded frames back at `fps` (frame k is current from k / fps on).

    Args:
        frames: the recording, one `OperatorFrame` per sample.
        fps: the recording rate.
        loop: start over after the last frame instead of holding it.
    """

    def __init__(self, frames: list[OperatorFrame], fps: float, loop: bool = False):
        if not frames:
            raise ConfigError("a replay needs at least one frame")
        if not fps > 0:
            raise ConfigError(f"replay fps must be > 0, got {fps!r}")
        self.frames = list(frames)
        self.fps = float(fps)
        self.loop = loop
        self._last_index = -1

    def __len__(self) -> int:
        return len(self.frames)

    @classmethod
    def from_keypoints(
        cls,
        keypoints_m: np.ndarray,
        fps: float = 30.0,
        side: str = "right",
        wrist: Pose | np.ndarray | None = None,
        mirror_to_left: bool = False,
        loop: bool = False,
    ) -> "ReplayInput":
        """A replay of bare keypoints (N, 21, 3), always engaged.

        Args:
            wrist: one fixed wrist pose, or (N, 7) poses; None: the identity (the arm holds).
            mirror_to_left: also drive the left hand with the mirror image of each frame
                (`keypoints.mirror_hand_frame`), e.g. to exercise a bimanual scene.
        """
        kp = np.asarray(keypoints_m, dtype=float)
        if kp.ndim != 3 or kp.shape[1:] != (N_KEYPOINTS, 3):
            raise TeleopInputError(f"keypoint replay needs shape (N, 21, 3), got {kp.shape}")
        if side not in SIDES:
            raise ConfigError(f"side must be one of {SIDES}, got {side!r}")
        if wrist is None or isinstance(wrist, Pose):
            poses = [wrist or Pose.identity()] * len(kp)
        else:
            arr = np.asarray(wrist, dtype=float)
            if arr.shape != (len(kp), 7):
                raise TeleopInputError(f"wrist poses must have shape ({len(kp)}, 7), got {arr.shape}")
            poses = [Pose.from_list(row) for row in arr]
        frames = []
        for k, (pts, pose) in enumerate(zip(kp, poses)):
            hands = {side: HandInput(pose, pts, True)}
            if mirror_to_left:
                hands["left"] = HandInput(pose, mirror_hand_frame(to_hand_frame(pts)), True)
            frames.append(OperatorFrame(k / fps, hands))
        return cls(frames, fps, loop)

    @classmethod
    def from_file(cls, path: str | Path, fps: float = 30.0, loop: bool = False) -> "ReplayInput":
        """Load a `.npz` replay (`REPLAY_FORMAT`) or a bare keypoint `.npy` (N, 21, 3) at `fps`."""
        path = Path(path)
        if not path.is_file():
            raise TeleopInputError(f"replay file {str(path)!r} does not exist")
        if path.suffix == ".npy":
            return cls.from_keypoints(np.load(path), fps=fps, loop=loop)
        if path.suffix == ".npz":
            return cls(*load_replay(path), loop=loop)
        raise TeleopInputError(f"replay file must be .npz ({REPLAY_FORMAT}) or .npy keypoints, got {str(path)!r}")

    def reset(self) -> None:
        self._last_index = -1

    @property
    def finished(self) -> bool:
        return not self.loop and self._last_index >= len(self.frames) - 1

    def read(self, t_s: float) -> OperatorFrame | None:
        index = int(np.floor(t_s * self.fps + 1e-9))
        if index < 0:
            return None
        index = index % len(self.frames) if self.loop else min(index, len(self.frames) - 1)
        self._last_index = index
        return self.frames[index]


def save_replay(path: str | Path, frames: list[OperatorFrame], fps: float) -> None:
    """Write frames as a `.npz` replay (`REPLAY_FORMAT`)."""
    arrays: dict[str, np.ndarray] = {"fps": np.asarray(float(fps))}
    sides = sorted({side for frame in frames for side in frame.hands})
    for side in sides:
        wrist = np.full((len(frames), 7), np.nan)
        keypoints = np.full((len(frames), N_KEYPOINTS, 3), np.nan)
        engaged = np.zeros(len(frames), dtype=bool)
        for k, frame in enumerate(frames):
            hand = frame.hand(side)
            if hand is None:
                continue
            engaged[k] = hand.engaged
            if hand.wrist is not None:
                wrist[k] = hand.wrist.to_list()
            if hand.keypoints_m is not None:
                keypoints[k] = hand.keypoints_m
        arrays |= {f"{side}_wrist": wrist, f"{side}_keypoints": keypoints, f"{side}_engaged": engaged}
    np.savez(Path(path), **arrays)


def load_replay(path: str | Path) -> tuple[list[OperatorFrame], float]:
    """Frames and fps of a `.npz` replay (`REPLAY_FORMAT`)."""
    with np.load(Path(path)) as data:
        if "fps" not in data:
            raise TeleopInputError(f"{path}: not a replay file (no 'fps'); expected {REPLAY_FORMAT}")
        fps = float(data["fps"])
        sides = [s for s in SIDES if f"{s}_engaged" in data]
        if not sides:
            raise TeleopInputError(f"{path}: no hand recorded; expected {REPLAY_FORMAT}")
        n = len(data[f"{sides[0]}_engaged"])
        columns = {s: (data[f"{s}_wrist"], data[f"{s}_keypoints"], data[f"{s}_engaged"]) for s in sides}
    frames = []
    for k in range(n):
        hands = {}
        for side, (wrist, keypoints, engaged) in columns.items():
            pose = Pose.from_list(wrist[k]) if np.all(np.isfinite(wrist[k])) else None
            kp = keypoints[k] if np.all(np.isfinite(keypoints[k])) else None
            hands[side] = HandInput(pose, kp, bool(engaged[k]))
        frames.append(OperatorFrame(k / fps, hands))
    return frames, fps


# --------------------------------------------------------------------------- network
NETWORK_FORMAT = """One UTF-8 JSON object per UDP datagram:
{"t": <source time, s>, "hands": {"right": {"wrist": [x, y, z, qw, qx, qy, qz] | null,
"keypoints": [[x, y, z] * 21] | null, "engaged": true | false}, "left": {...}}}
Positions in metres, the wrist in the tracker frame, keypoints in MediaPipe order (any frame)."""

MAX_DATAGRAM_BYTES = 65507


def encode_message(frame: OperatorFrame) -> bytes:
    """The datagram of a frame (`NETWORK_FORMAT`)."""
    hands = {}
    for side, hand in frame.hands.items():
        hands[side] = {
            "wrist": hand.wrist.to_list() if hand.wrist is not None else None,
            "keypoints": np.asarray(hand.keypoints_m).tolist() if hand.keypoints_m is not None else None,
            "engaged": bool(hand.engaged),
        }
    return json.dumps({"t": float(frame.t_s), "hands": hands}, separators=(",", ":")).encode()


def decode_message(payload: bytes) -> OperatorFrame:
    """The frame of a datagram.

    Raises:
        TeleopInputError: not valid JSON or not `NETWORK_FORMAT`.
    """
    try:
        message = json.loads(payload.decode())
        hands = {}
        for side, hand in message["hands"].items():
            wrist = hand.get("wrist")
            keypoints = hand.get("keypoints")
            hands[side] = HandInput(
                Pose.from_list(wrist) if wrist is not None else None,
                np.asarray(keypoints, dtype=float) if keypoints is not None else None,
                bool(hand.get("engaged", True)),
            )
        return OperatorFrame(float(message["t"]), hands)
    except (ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError) as err:
        raise TeleopInputError(f"malformed operator message ({type(err).__name__}: {err}); expected {NETWORK_FORMAT}") from err


def send_frame(sock: socket.socket, address: tuple[str, int], frame: OperatorFrame) -> None:
    """Send one frame as a datagram (the tracker process's side)."""
    sock.sendto(encode_message(frame), address)


class UdpInput(OperatorInput):
    """Frames from an external tracker process over UDP (module docstring).

    Args:
        host, port: where to listen (port 0 picks a free one; see `address`).
        timeout_s: silence after which every hand reads as disengaged.
        clock: seconds source for the timeout (`time.monotonic` by default).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 5005, timeout_s: float = 0.5, clock=None):
        if not timeout_s > 0:
            raise ConfigError(f"timeout_s must be > 0, got {timeout_s!r}")
        self.timeout_s = timeout_s
        self._clock = clock or time.monotonic
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((host, port))
        self._sock.setblocking(False)
        self._latest: OperatorFrame | None = None
        self._latest_at_s = -np.inf
        self.received = 0
        self.malformed = 0

    @property
    def address(self) -> tuple[str, int]:
        """The (host, port) the socket is bound to."""
        return self._sock.getsockname()

    def reset(self) -> None:
        self._drain()
        self._latest = None
        self._latest_at_s = -np.inf

    def _drain(self) -> None:
        while True:
            try:
                payload = self._sock.recv(MAX_DATAGRAM_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as err:
                logger.warning("operator socket error: %s", err)
                return
            try:
                frame = decode_message(payload)
            except TeleopInputError as err:
                self.malformed += 1
                logger.warning("dropped a malformed operator datagram: %s", err)
                continue
            self.received += 1
            self._latest = frame
            self._latest_at_s = self._clock()

    def read(self, t_s: float) -> OperatorFrame | None:
        self._drain()
        if self._latest is None:
            return None
        if self._clock() - self._latest_at_s > self.timeout_s:
            hands = {side: HandInput(h.wrist, h.keypoints_m, False) for side, h in self._latest.hands.items()}
            return OperatorFrame(self._latest.t_s, hands)
        return self._latest

    def close(self) -> None:
        self._sock.close()
