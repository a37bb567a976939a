"""Operator input sources: file replay and the UDP stream (a real socket on localhost)."""

from __future__ import annotations

import json
import socket
import time

import numpy as np
import pytest

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.errors import TeleopInputError
from vihateleop_envs.teleop.frames import Pose, axis_angle_to_quat
from vihateleop_envs.teleop.inputs import (
    HandInput,
    OperatorFrame,
    OperatorInput,
    ReplayInput,
    UdpInput,
    decode_message,
    encode_message,
    load_replay,
    save_replay,
    send_frame,
)
from vihateleop_envs.teleop.keypoints import mirror_hand_frame, to_hand_frame


def _frame(t_s: float, keypoints: np.ndarray, engaged: bool = True) -> OperatorFrame:
    wrist = Pose([0.1 * t_s, 0.0, 1.0], axis_angle_to_quat([0, 0, 1], 0.1 * t_s))
    return OperatorFrame(t_s, {"right": HandInput(wrist, keypoints, engaged)})


def test_keypoint_replay_plays_at_its_rate(human_mano):
    replay = ReplayInput.from_keypoints(human_mano[:10], fps=30.0)
    assert isinstance(replay, OperatorInput)
    replay.reset()
    assert replay.read(-0.01) is None
    np.testing.assert_array_equal(replay.read(0.0).hand("right").keypoints_m, human_mano[0])
    np.testing.assert_array_equal(replay.read(0.05).hand("right").keypoints_m, human_mano[1])  # 20 Hz reads 30 fps
    np.testing.assert_array_equal(replay.read(0.1).hand("right").keypoints_m, human_mano[3])
    assert not replay.finished
    np.testing.assert_array_equal(replay.read(5.0).hand("right").keypoints_m, human_mano[9])  # holds the last
    assert replay.finished
    replay.reset()
    assert not replay.finished
    looped = ReplayInput.from_keypoints(human_mano[:10], fps=10.0, loop=True)
    np.testing.assert_array_equal(looped.read(1.25).hand("right").keypoints_m, human_mano[2])
    assert not looped.finished


def test_mirrored_replay_feeds_a_left_hand(human_mano):
    replay = ReplayInput.from_keypoints(human_mano[:3], mirror_to_left=True)
    frame = replay.read(0.0)
    np.testing.assert_allclose(frame.hand("left").keypoints_m, mirror_hand_frame(to_hand_frame(human_mano[0])))


def test_npz_replay_round_trip(tmp_path, human_mano):
    frames = [_frame(k / 30, human_mano[k], engaged=k != 2) for k in range(5)]
    frames[3] = OperatorFrame(3 / 30, {"right": HandInput(None, None, True)})  # tracking lost
    path = tmp_path / "session.npz"
    save_replay(path, frames, fps=30.0)
    loaded, fps = load_replay(path)
    assert fps == 30.0 and len(loaded) == 5
    for a, b in zip(frames, loaded):
        ha, hb = a.hand("right"), b.hand("right")
        assert ha.engaged == hb.engaged
        assert (ha.wrist is None) == (hb.wrist is None) and (ha.keypoints_m is None) == (hb.keypoints_m is None)
        if ha.wrist is not None:
            np.testing.assert_allclose(hb.wrist.matrix(), ha.wrist.matrix(), atol=1e-12)
            np.testing.assert_allclose(hb.keypoints_m, ha.keypoints_m)
    replay = ReplayInput.from_file(path)
    assert len(replay) == 5
    with pytest.raises(TeleopInputError):
        ReplayInput.from_file(tmp_path / "missing.npz")
    (tmp_path / "x.txt").write_text("no")
    with pytest.raises(TeleopInputError):
        ReplayInput.from_file(tmp_path / "x.txt")


def test_message_codec(human_mano):
    frame = _frame(1.5, human_mano[7])
    decoded = decode_message(encode_message(frame))
    assert decoded.t_s == 1.5
    np.testing.assert_allclose(decoded.hand("right").keypoints_m, human_mano[7])
    np.testing.assert_allclose(decoded.hand("right").wrist.matrix(), frame.hand("right").wrist.matrix(), atol=1e-12)
    for bad in (b"not json", b"{}", json.dumps({"t": 0, "hands": {"right": {"keypoints": [[0, 0]]}}}).encode(),
                json.dumps({"t": 0, "hands": {"middle": {}}}).encode()):  # fmt: skip
        with pytest.raises(TeleopInputError):
            decode_message(bad)


def test_udp_stream_over_a_real_socket(human_mano):
    source = UdpInput("127.0.0.1", 0, timeout_s=0.2)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        assert source.read(0.0) is None
        for k in range(5):
            send_frame(sender, source.address, _frame(k / 30, human_mano[k]))
        sender.sendto(b"garbage", source.address)
        deadline = time.monotonic() + 1.0
        while source.received < 5 and time.monotonic() < deadline:
            frame = source.read(0.0)
            time.sleep(0.005)
        frame = source.read(0.0)
        assert source.received == 5 and source.malformed == 1
        assert frame.t_s == pytest.approx(4 / 30)  # the newest wins
        np.testing.assert_allclose(frame.hand("right").keypoints_m, human_mano[4])
        assert frame.hand("right").engaged
        time.sleep(0.3)  # the tracker falls silent: every hand disengages
        assert not source.read(1.0).hand("right").engaged
        send_frame(sender, source.address, _frame(1.0, human_mano[9]))
        deadline = time.monotonic() + 1.0
        while source.received < 6 and time.monotonic() < deadline:
            source.read(0.0)
            time.sleep(0.005)
        assert source.read(1.0).hand("right").engaged
        source.reset()
        assert source.read(0.0) is None
    finally:
        sender.close()
        source.close()


def test_bad_inputs():
    with pytest.raises(TeleopInputError):
        HandInput(None, np.zeros((5, 3)))
    with pytest.raises(TeleopInputError):
        OperatorFrame(0.0, {"centre": HandInput()})
    with pytest.raises(ConfigError):
        ReplayInput([], 30.0)
    with pytest.raises(TeleopInputError):
        ReplayInput.from_keypoints(np.zeros((4, 20, 3)))


def test_tracker_process_loop_streams_detected_hands(mediapipe_world):
    """The tracker's loop (undistort -> detect -> send) into a real UdpInput. MediaPipe is not
    installed here: the detector replays the landmarks MediaPipe found on the recorded video."""
    from vihateleop_envs.teleop.fisheye import FisheyeIntrinsics, FisheyeUndistorter
    from vihateleop_envs.teleop.tracker import stream

    intrinsics = FisheyeIntrinsics(215.0, 214.0, 320.0, 240.0, (-0.03, 0.01, -0.005, 0.001), 64, 48)
    detections = iter([mediapipe_world[0], None, mediapipe_world[2], mediapipe_world[3]])
    seen_shapes = []

    def detector(image):
        seen_shapes.append(image.shape)
        return next(detections)

    source = UdpInput("127.0.0.1", 0)
    try:
        images = [np.zeros((48, 64, 3), np.uint8) for _ in range(4)]
        sent = stream(images, detector, FisheyeUndistorter(intrinsics), source.address, side="left")
        assert sent == 3 and seen_shapes == [(48, 64, 3)] * 4
        deadline = time.monotonic() + 1.0
        while source.received < 3 and time.monotonic() < deadline:
            source.read(0.0)
            time.sleep(0.005)
        frame = source.read(0.0)
        assert source.received == 3
        np.testing.assert_allclose(frame.hand("left").keypoints_m, mediapipe_world[3])
        assert frame.hand("left").wrist is None and frame.hand("right") is None
    finally:
        source.close()
