"""The ESP32 haptics link: frame format, and the serial sink through a real pseudo-terminal."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.errors import ProtocolError
from vihateleop_envs.teleop.serial_link import (
    FrameParser,
    LoggingSink,
    NullSink,
    SerialSink,
    crc8,
    decode_frame,
    encode_frame,
    make_sink,
)


class FakeDevice:
    """The device end of a real pty pair (the master side), reading with the reference parser."""

    def __init__(self) -> None:
        self.master, self._slave = os.openpty()
        self.path = os.ttyname(self._slave)
        os.set_blocking(self.master, False)
        self.parser = FrameParser()

    def read(self) -> list[tuple[int, int, int]]:
        frames = []
        deadline = time.monotonic() + 0.5
        while time.monotonic() < deadline:
            try:
                chunk = os.read(self.master, 4096)
            except BlockingIOError:
                if frames:
                    break
                time.sleep(0.005)
                continue
            frames += self.parser.feed(chunk)
        return frames

    def unplug(self) -> None:
        os.close(self.master)
        os.close(self._slave)


def test_crc_and_frame_layout():
    assert crc8(b"123456789") == 0xF4  # CRC-8/SMBUS check value
    frame = encode_frame([10.2, 200.0, 300.0])
    assert frame == bytes([0xA5, 0x5A, 10, 200, 255, crc8(bytes([10, 200, 255]))])
    assert decode_frame(frame) == (10, 200, 255)
    for bad in (frame[:5], b"\x00" + frame[1:], frame[:5] + bytes([frame[5] ^ 1])):
        with pytest.raises(ProtocolError):
            decode_frame(bad)
    with pytest.raises(ProtocolError):
        encode_frame([1.0, 2.0])


def test_parser_resynchronises_after_garbage_and_split_frames():
    frames = [encode_frame(d) for d in ([1, 2, 3], [4, 5, 6], [7, 8, 9])]
    corrupted = frames[1][:4] + bytes([frames[1][4] ^ 0xFF]) + frames[1][5:]
    stream = b"\x00\xa5\x13" + frames[0] + corrupted + b"\xa5" + frames[2]
    parser = FrameParser()
    out = []
    for k in range(0, len(stream), 3):  # arbitrary chunking
        out += parser.feed(stream[k : k + 3])
    assert out == [(1, 2, 3), (7, 8, 9)]
    assert parser.rejected >= 1


def test_frames_round_trip_through_a_pseudo_terminal():
    device = FakeDevice()
    # The framing is under test here, not the 2 ms write budget, which a loaded machine can miss
    # by being descheduled mid-write (the unplug test below covers the budget).
    sink = SerialSink(device.path, write_timeout_s=0.2)
    try:
        assert sink.connected
        sent = [np.array([k, 2 * k, 255 - k], float) for k in range(0, 120, 7)]
        for duty in sent:
            assert sink.send(duty)
        received = device.read()
        assert received == [tuple(int(v) for v in d) for d in sent]
        assert sink.frames_sent == len(sent) and sink.frames_dropped == 0
    finally:
        sink.close()
        device.unplug()


def test_unplugging_never_blocks_and_the_device_is_picked_up_again(tmp_path):
    """The sink talks to a stable symlink (like /dev/serial/by-id, which udev removes on unplug
    and re-creates on replug); the pty behind it goes away and a new one appears. (Removing the
    link matters here: pty numbers are reused machine-wide, so a dangling link could soon point
    at another process's terminal.)"""
    link = tmp_path / "ttyESP32"
    device = FakeDevice()
    link.symlink_to(device.path)
    sink = SerialSink(str(link), reconnect_interval_s=0.05)
    try:
        assert sink.send(np.array([1.0, 2.0, 3.0]))
        assert device.read() == [(1, 2, 3)]
        device.unplug()
        link.unlink()
        t0 = time.perf_counter()
        results = [sink.send(np.array([9.0, 9.0, 9.0])) for _ in range(200)]
        per_call_ms = (time.perf_counter() - t0) / 200 * 1e3
        assert not any(results) and not sink.connected
        assert per_call_ms < 5.0  # about 0.01 ms idle; the bound leaves room for a loaded machine's preemptions
        replugged = FakeDevice()
        link.symlink_to(replugged.path)
        deadline = time.perf_counter() + 2.0  # a reconnect is tried every 0.05 s; give a loaded machine time
        while not sink.send(np.array([4.0, 5.0, 6.0])) and time.perf_counter() < deadline:
            time.sleep(0.01)
        assert sink.connected
        # A write that timed out (False) may still have gone out, so a loaded machine can deliver
        # the frame more than once; nothing else may arrive.
        frames = replugged.read()
        assert frames and set(frames) == {(4, 5, 6)}, frames
        assert sink.connections == 2
        replugged.unplug()
    finally:
        sink.close()


def test_a_device_that_stops_reading_costs_bounded_time():
    """Nobody drains the pty: once its buffer is full, writes time out after ~2 ms, and after
    three in a row the sink lets go of the port instead of paying that every step."""
    device = FakeDevice()
    sink = SerialSink(device.path, write_timeout_s=0.002, max_timeouts=3, reconnect_interval_s=10.0)
    try:
        worst_s = 0.0
        for _ in range(200_000):  # up to 1.2 MB; pty buffers hold a few to some tens of kB
            t0 = time.perf_counter()
            sink.send(np.array([1.0, 1.0, 1.0]))
            worst_s = max(worst_s, time.perf_counter() - t0)
            if not sink.connected:
                break
        assert not sink.connected and sink.frames_dropped >= 3
        assert worst_s < 0.2  # ~2 ms write timeouts; a blocking write would hang, the bound allows preemption
        t0 = time.perf_counter()
        assert not sink.send(np.zeros(3))  # let go: the next sends cost nothing
        assert time.perf_counter() - t0 < 0.05
    finally:
        sink.close()
        device.unplug()


def test_a_missing_device_is_not_an_error(tmp_path):
    sink = SerialSink(str(tmp_path / "nothing_here"), reconnect_interval_s=0.0)
    assert not sink.connected
    assert not sink.send(np.zeros(3))
    assert sink.frames_dropped == 1


def test_simulation_sinks_and_specs():
    log = LoggingSink(history=2)
    for k in range(3):
        assert log.send(np.array([k, k, k], float))
    assert list(log.frames) == [(1, 1, 1), (2, 2, 2)]
    assert NullSink().send(np.zeros(3))
    assert isinstance(make_sink("null"), NullSink) and isinstance(make_sink("log"), LoggingSink)
    with pytest.raises(ConfigError, match="serial"):
        make_sink("usb")
