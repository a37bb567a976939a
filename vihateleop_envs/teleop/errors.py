"""Exceptions of the teleoperation stack, all under the package's `ViHaTeleopError`.

Configuration mistakes raise `vihateleop_envs.errors.ConfigError`; the classes here cover what
arrives at run time from outside (operator data, wire bytes).
"""

from __future__ import annotations

from vihateleop_envs.errors import ViHaTeleopError


class TeleopInputError(ViHaTeleopError, ValueError):
    """Operator data (keypoints, poses, a replay file, a network message) is malformed."""


class ProtocolError(ViHaTeleopError, ValueError):
    """A haptics frame on the serial link is malformed (bad header, length or checksum)."""
