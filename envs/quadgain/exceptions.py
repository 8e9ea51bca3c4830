"""The exceptions quadgain raises.

Every error derives from :class:`QuadgainError`. Errors caused by bad input (a keyword
argument, a scenario file, an action, a snapshot) also derive from :class:`ValueError`, so
``except ValueError`` catches them as it would for any library.
"""

from __future__ import annotations

from gymnasium import error as _gym_error

__all__ = [
    "ConfigError",
    "EnvIndexError",
    "EpisodeFinishedError",
    "InvalidActionError",
    "NoAsyncCallError",
    "OutputError",
    "QuadgainError",
    "RegulatorError",
    "ResetNeededError",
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
    """An action has the wrong shape or dtype, or holds NaN or infinity (the message names the
    expected and received shape / dtype, or the index)."""


class SnapshotError(QuadgainError, ValueError):
    """A snapshot is malformed, of another format version, has unknown keys or absurd counters,
    or belongs to an env of another configuration (the message says which)."""


class RegulatorError(QuadgainError, ValueError):
    """An exported regulator cannot be loaded or run (names the tensor or manifest field)."""


class EpisodeFinishedError(QuadgainError, RuntimeError):
    """``step`` was called on an episode that has ended; call ``reset`` first."""


class ResetNeededError(QuadgainError, _gym_error.ResetNeeded):
    """``step`` was called before the first ``reset`` (Gymnasium's ``ResetNeeded``)."""


class NoAsyncCallError(QuadgainError, _gym_error.NoAsyncCallError):
    """``step_wait`` was called without a pending ``step_async`` (Gymnasium's ``NoAsyncCallError``)."""


class OutputError(QuadgainError, OSError):
    """An output cannot be written: it is one of the inputs (also through a link), it is not a
    regular file (a FIFO, device or folder), its folder is busy with another writer, or the
    write failed (the message names the path). Nothing was replaced."""


class EnvIndexError(QuadgainError, IndexError):
    """An env index of a vector env is out of range (negative indices included: the envs are
    numbered ``0 .. num_envs - 1``)."""
