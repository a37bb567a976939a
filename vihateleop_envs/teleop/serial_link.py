"""The haptics link to the ESP32 LRA driver (one device per hand), plus simulation sinks.

Wire protocol (host -> device), version 1
-----------------------------------------
USB CDC serial, 115200 baud, 8N1, no flow control. One 6-byte frame per control step (20 Hz):

| byte | value | meaning |
| --- | --- | --- |
| 0 | 0xA5 | header, first byte |
| 1 | 0x5A | header, second byte |
| 2 | 0-255 | PWM duty of the thumb LRA |
| 3 | 0-255 | PWM duty of the index LRA |
| 4 | 0-255 | PWM duty of the middle LRA |
| 5 | CRC-8 | of bytes 2-4: polynomial 0x07, initial value 0x00, no reflection, no final XOR (CRC-8/SMBUS; "123456789" -> 0xF4) |

Device side: scan for 0xA5 0x5A, read four more bytes, accept the frame only if the CRC matches
(otherwise drop the first header byte and scan again, which resynchronises after a partial
frame), then set each LRA's duty at its resonant carrier. If no valid frame arrives for 200 ms,
switch every motor off (the host has gone or stalled). Nothing is sent back. `FrameParser` is a
reference implementation of this receiver.

Host side (`SerialSink`): never blocks the control loop for more than `write_timeout_s`. A write
that times out (the device stopped draining) drops that frame; `max_timeouts` in a row, an I/O
error (the device was unplugged) or a failed open close the port, and reopening is tried at
most every `reconnect_interval_s`, so the loop keeps its rate while the device is away and
picks it up again when it returns (use a stable path such as /dev/serial/by-id/...).
"""

from __future__ import annotations

import logging
import time
from abc import ABC, abstractmethod
from collections import deque

import numpy as np
import serial

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.teleop.errors import ProtocolError

logger = logging.getLogger(__name__)

HEADER = b"\xa5\x5a"
FRAME_LEN = 6
N_DUTIES = 3


def crc8(data: bytes) -> int:
    """CRC-8/SMBUS: polynomial 0x07, init 0, no reflection, no final XOR."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def encode_frame(duty) -> bytes:
    """The 6-byte frame for three duties (thumb, index, middle), each rounded and clipped to 0-255.

    Raises:
        ProtocolError: not three finite values.
    """
    values = np.asarray(duty, dtype=float).reshape(-1)
    if values.shape != (N_DUTIES,) or not np.all(np.isfinite(values)):
        raise ProtocolError(f"a haptics frame carries 3 finite duties (thumb, index, middle), got {duty!r}")
    payload = bytes(np.clip(np.rint(values), 0, 255).astype(np.uint8).tolist())
    return HEADER + payload + bytes([crc8(payload)])


def decode_frame(frame: bytes) -> tuple[int, int, int]:
    """The duties of one complete frame.

    Raises:
        ProtocolError: wrong length, header or checksum.
    """
    if len(frame) != FRAME_LEN:
        raise ProtocolError(f"a haptics frame is {FRAME_LEN} bytes, got {len(frame)}")
    if frame[:2] != HEADER:
        raise ProtocolError(f"bad header {frame[:2].hex()} (expected {HEADER.hex()})")
    if crc8(frame[2:5]) != frame[5]:
        raise ProtocolError(f"bad checksum {frame[5]:#04x} (expected {crc8(frame[2:5]):#04x})")
    return frame[2], frame[3], frame[4]


class FrameParser:
    """Incremental receiver (the device's side): feed bytes, get the valid frames' duties."""

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.rejected = 0
        """Header matches dropped for a bad checksum."""

    def feed(self, data: bytes) -> list[tuple[int, int, int]]:
        self._buffer.extend(data)
        frames: list[tuple[int, int, int]] = []
        while True:
            start = self._buffer.find(HEADER)
            if start < 0:
                # keep a trailing 0xA5: it may start the next header
                del self._buffer[: max(0, len(self._buffer) - 1)]
                return frames
            del self._buffer[:start]
            if len(self._buffer) < FRAME_LEN:
                return frames
            try:
                frames.append(decode_frame(bytes(self._buffer[:FRAME_LEN])))
                del self._buffer[:FRAME_LEN]
            except ProtocolError:
                self.rejected += 1
                del self._buffer[:1]


class HapticSink(ABC):
    """Where one hand's duties go each control step."""

    @abstractmethod
    def send(self, duty: np.ndarray) -> bool:
        """Deliver three duties (thumb, index, middle); True if they went out, False if they were
        dropped or may not have (a write that timed out can still have delivered them). Never
        raises for a missing device and never blocks for long."""

    def close(self) -> None:
        """Release the device (idempotent)."""


class NullSink(HapticSink):
    """Discards everything (simulation without feedback)."""

    def send(self, duty: np.ndarray) -> bool:
        encode_frame(duty)  # still validates
        return True


class LoggingSink(HapticSink):
    """Logs each frame at DEBUG and keeps the last `history` frames' duties (simulation, tests)."""

    def __init__(self, name: str = "haptics", history: int = 1000):
        self.name = name
        self.frames: deque[tuple[int, int, int]] = deque(maxlen=history)

    def send(self, duty: np.ndarray) -> bool:
        duties = decode_frame(encode_frame(duty))
        self.frames.append(duties)
        logger.debug("%s duty thumb=%d index=%d middle=%d", self.name, *duties)
        return True


class SerialSink(HapticSink):
    """The ESP32 LRA driver on a serial port, with reconnection (module docstring).

    Args:
        port: device path, e.g. /dev/ttyUSB0 or /dev/serial/by-id/usb-Espressif-...
        baudrate: line rate (the device's firmware uses 115200).
        reconnect_interval_s: least time between two attempts to open the port.
        write_timeout_s: longest a write may block before the frame is dropped.
        max_timeouts: consecutive timed-out writes after which the port is closed and reopened.
    """

    def __init__(
        self,
        port: str,
        baudrate: int = 115200,
        reconnect_interval_s: float = 0.5,
        write_timeout_s: float = 0.002,
        max_timeouts: int = 3,
    ):
        if not port:
            raise ConfigError("SerialSink needs a port path, e.g. /dev/ttyUSB0")
        if reconnect_interval_s < 0 or write_timeout_s <= 0 or max_timeouts < 1:
            raise ConfigError(
                "SerialSink needs reconnect_interval_s >= 0, write_timeout_s > 0 and max_timeouts >= 1, got "
                f"{reconnect_interval_s!r}, {write_timeout_s!r}, {max_timeouts!r}"
            )
        self.port = port
        self.baudrate = baudrate
        self.reconnect_interval_s = reconnect_interval_s
        self.write_timeout_s = write_timeout_s
        self.max_timeouts = max_timeouts
        self._serial: serial.Serial | None = None
        self._last_attempt_s = -np.inf
        self._timeouts = 0
        self.frames_sent = 0
        self.frames_dropped = 0
        self.connections = 0
        """Successful opens so far (1 after the first connection; more after reconnects)."""
        self._try_open()

    @property
    def connected(self) -> bool:
        return self._serial is not None

    def _try_open(self) -> None:
        self._last_attempt_s = time.monotonic()
        try:
            self._serial = serial.Serial(self.port, self.baudrate, timeout=0, write_timeout=self.write_timeout_s)
        except (serial.SerialException, OSError, ValueError) as err:
            self._serial = None
            logger.debug("haptics device %s not available: %s", self.port, err)
            return
        self._timeouts = 0
        self.connections += 1
        logger.info("haptics device %s connected", self.port)

    def _drop_connection(self, reason: str) -> None:
        logger.warning("haptics device %s lost (%s); will retry every %.2f s", self.port, reason, self.reconnect_interval_s)
        self.close()

    def send(self, duty: np.ndarray) -> bool:
        frame = encode_frame(duty)
        if self._serial is None and time.monotonic() - self._last_attempt_s >= self.reconnect_interval_s:
            self._try_open()
        if self._serial is None:
            self.frames_dropped += 1
            return False
        try:
            written = self._serial.write(frame)
        except serial.SerialTimeoutException:
            self.frames_dropped += 1
            self._timeouts += 1
            if self._timeouts >= self.max_timeouts:
                self._drop_connection(f"{self._timeouts} writes timed out")
            return False
        except (serial.SerialException, OSError) as err:
            self.frames_dropped += 1
            self._drop_connection(str(err))
            return False
        self._timeouts = 0
        if written != FRAME_LEN:
            self.frames_dropped += 1
            return False
        self.frames_sent += 1
        return True

    def close(self) -> None:
        if self._serial is not None:
            try:
                self._serial.close()
            except (serial.SerialException, OSError):
                pass
        self._serial = None


def make_sink(spec: str, side: str = "right") -> HapticSink:
    """A sink from a short spec: "null", "log" or "serial:/dev/ttyUSB0".

    Raises:
        ConfigError: an unknown spec.
    """
    if spec == "null":
        return NullSink()
    if spec == "log":
        return LoggingSink(name=f"haptics.{side}")
    if spec.startswith("serial:") and len(spec) > len("serial:"):
        return SerialSink(spec[len("serial:") :])
    raise ConfigError(f"haptics sink must be 'null', 'log' or 'serial:<port>', got {spec!r}")
