"""The exceptions quadgain raises.

Every error derives from :class:`QuadgainError`. Errors caused by bad input (a keyword
argument, a scenario file, an action, a snapshot) also derive from :class:`ValueError`, so
``except ValueError`` catches them as it would for any library.
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "EpisodeFinishedError",
    "InvalidActionError",
    "QuadgainError",
    "RegulatorError",
    "ScenarioError",
    "SnapshotError",
]


class QuadgainError(Exception):
    """Base class of every quadgain error."""


class ConfigError(QuadgainError, ValueError):
    """A configuration value, keyword argument or reset option is invalid (the message names it)."""


class ScenarioError(ConfigError):
    """A scenario or its reference path cannot be built (names the file, line or field)."""


class InvalidActionError(ConfigError):
    """An action holds NaN or infinity (the message names the index)."""


class SnapshotError(QuadgainError, ValueError):
    """A snapshot is malformed or does not fit the environment it is restored into."""


class RegulatorError(QuadgainError, ValueError):
    """An exported regulator cannot be loaded or run (names the tensor or manifest field)."""


class EpisodeFinishedError(QuadgainError, RuntimeError):
    """``step`` was called on an episode that has ended; call ``reset`` first."""
