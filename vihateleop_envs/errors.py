"""Exceptions raised by `vihateleop_envs`; every one derives from `ViHaTeleopError`."""


class ViHaTeleopError(Exception):
    """Base class of every error this package raises on purpose."""


class AssetNotFoundError(ViHaTeleopError, FileNotFoundError):
    """A robot model or mesh could not be located."""


class ConfigError(ViHaTeleopError, ValueError):
    """A configuration value is out of range or inconsistent with another one."""


class InvalidActionError(ViHaTeleopError, ValueError):
    """A command (joint targets) has the wrong shape or holds NaN / inf."""


class MissingExtraError(ViHaTeleopError, ImportError):
    """A feature needs an optional dependency (an extra of the package) that is not installed."""
