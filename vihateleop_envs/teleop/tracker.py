"""The hand-tracker process: fisheye camera -> undistortion -> hand landmarks -> UDP stream.

Runs beside the session loop (its own process, so MediaPipe's numpy < 2 wheels never meet the
simulation's environment) and feeds `inputs.UdpInput`:

    python -m vihateleop_envs.teleop.tracker --camera 0 --intrinsics fisheye.json --udp 127.0.0.1:5005

Each camera image is undistorted with the calibrated fisheye model (`fisheye.py`), passed to a
`HandDetector` (MediaPipe Hands by default: 21 world landmarks in metres), and the keypoints are
sent as one `inputs.NETWORK_FORMAT` datagram for the chosen hand. The wrist pose comes from a
separate tracker (the Vive) and is not part of this process: its field is sent as null unless
a `wrist_source` is given (a callable returning a `Pose` or None), so a Vive bridge can either
run here or send its own datagrams. Frames where no hand is found send nothing, so the session
holds the last command (and disengages after `UdpInput.timeout_s`).
"""

from __future__ import annotations

import argparse
import logging
import socket
import sys
import time
from collections.abc import Callable, Iterable
from typing import Protocol

import numpy as np

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.fisheye import FisheyeIntrinsics, FisheyeUndistorter
from vihateleop_envs.teleop.frames import Pose
from vihateleop_envs.teleop.inputs import HandInput, OperatorFrame, send_frame

logger = logging.getLogger(__name__)


class HandDetector(Protocol):
    """Finds one hand in an RGB image (H, W, 3) uint8: 21 landmarks (m) in MediaPipe order, or None."""

    def __call__(self, image_rgb: np.ndarray) -> np.ndarray | None: ...


class MediaPipeHands:
    """MediaPipe Hands (legacy `solutions.hands`, model complexity 1, as the recorded data used)
    returning the world landmarks of the hand of the wanted handedness.

    Needs the optional `mediapipe` package (its wheels need numpy < 2: install it in the
    tracker's own environment, not the simulation's).
    """

    def __init__(self, side: str = "right", min_detection_confidence: float = 0.5):
        try:
            import mediapipe as mp
        except ImportError as err:  # pragma: no cover - optional dependency
            raise ConfigError("the MediaPipe tracker needs `pip install mediapipe` (in an environment with numpy < 2)") from err
        self.side = side
        self._hands = mp.solutions.hands.Hands(
            static_image_mode=False, max_num_hands=2, model_complexity=1, min_detection_confidence=min_detection_confidence
        )

    def __call__(self, image_rgb: np.ndarray) -> np.ndarray | None:  # pragma: no cover - needs mediapipe
        result = self._hands.process(image_rgb)
        if not result.multi_hand_world_landmarks:
            return None
        for landmarks, handedness in zip(result.multi_hand_world_landmarks, result.multi_handedness):
            # MediaPipe labels handedness as seen in a mirrored selfie image; a wrist camera
            # looking at the operator's own hand sees it unmirrored
            label = handedness.classification[0].label.lower()
            if {"left": "right", "right": "left"}[label] == self.side:
                return np.array([[p.x, p.y, p.z] for p in landmarks.landmark])
        return None


def stream(
    images: Iterable[np.ndarray],
    detector: HandDetector,
    undistorter: FisheyeUndistorter | None,
    address: tuple[str, int],
    side: str = "right",
    wrist_source: Callable[[], Pose | None] | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> int:
    """Undistort, detect and send every image of `images` (RGB uint8); returns frames sent."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent = 0
    start = clock()
    try:
        for image in images:
            rectified = undistorter.undistort_image(image) if undistorter is not None else image
            keypoints = detector(rectified)
            if keypoints is None:
                continue
            wrist = wrist_source() if wrist_source is not None else None
            send_frame(sock, address, OperatorFrame(clock() - start, {side: HandInput(wrist, keypoints, True)}))
            sent += 1
    finally:
        sock.close()
    return sent


def _camera_images(index: int):  # pragma: no cover - needs a camera
    import cv2

    capture = cv2.VideoCapture(index)
    if not capture.isOpened():
        raise ConfigError(f"camera {index} cannot be opened")
    try:
        while True:
            ok, bgr = capture.read()
            if not ok:
                return
            yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    finally:
        capture.release()


def main(argv: list[str] | None = None) -> int:  # pragma: no cover - needs a camera and mediapipe
    parser = argparse.ArgumentParser(prog="python -m vihateleop_envs.teleop.tracker", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.add_argument("--camera", type=int, default=0)
    parser.add_argument("--intrinsics", help="fisheye calibration JSON (see FisheyeIntrinsics.from_json)")
    parser.add_argument("--udp", default="127.0.0.1:5005", help="where the session listens")
    parser.add_argument("--side", choices=["right", "left"], default="right")
    args = parser.parse_args(argv)
    host, _, port = args.udp.rpartition(":")
    undistorter = FisheyeUndistorter(FisheyeIntrinsics.from_json(args.intrinsics)) if args.intrinsics else None
    sent = stream(_camera_images(args.camera), MediaPipeHands(args.side), undistorter, (host, int(port)), args.side)
    print(f"sent {sent} frames")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
