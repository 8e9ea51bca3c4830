"""Input checks shared by the single env, the vector env and the SB3 adapter.

Everything the user passes is checked here, in Python, before it is encoded as JSON for the
Rust core, so that each error names the argument (``window``, ``reward.error_scale_m``,
``options.wind_scale``, ``action``) instead of a JSON position.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from quadgain.exceptions import ConfigError, EnvIndexError, InvalidActionError, SnapshotError

U64 = 2**64
# Deepest nesting of a dict / list argument (a scenario document, reward, options): deeper, or a
# container that holds itself, is refused by name instead of Python's RecursionError.
MAX_NESTING = 32


def check_int(name: str, value: Any, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """``value`` as an ``int``: integers only (no bool, float or str), within the bounds."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ConfigError(f"{name} must be an int, got {type(value).__name__} {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ConfigError(f"{name} must be at least {minimum}, got {v}")
    if maximum is not None and v > maximum:
        raise ConfigError(f"{name} must be at most {maximum}, got {v}")
    return v


def check_float(name: str, value: Any) -> float:
    """``value`` as a finite ``float`` (real numbers only: no bool, str or complex)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{name} must be finite, got {v}")
    return v


def check_bool(name: str, value: Any) -> bool:
    """``value`` as a ``bool``: ``True`` / ``False`` (numpy's included) only; a string, number or
    array is refused (``bool("no")`` would be True)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ConfigError(f"{name} must be True or False, got {type(value).__name__} {value!r}")


def check_index(name: str, index: Any, n: int) -> int:
    """An env index in ``0 .. n - 1``: an int (numpy's included; no bool), not negative."""
    if isinstance(index, (bool, np.bool_)) or not isinstance(index, numbers.Integral):
        raise EnvIndexError(f"{name} must be an int env index in 0..{n - 1}, got {type(index).__name__} {index!r}")
    i = int(index)
    if not 0 <= i < n:
        raise EnvIndexError(f"{name} = {i} is out of range: the envs are numbered 0..{n - 1}")
    return i


def check_snapshot(value: Any) -> bytes:
    """Snapshot bytes (``bytes``, ``bytearray`` or ``memoryview``): anything else is a
    :class:`SnapshotError` (a ``str`` is not a snapshot, even a JSON one)."""
    if isinstance(value, (bytes, bytearray, memoryview)):
        return bytes(value)
    raise SnapshotError(f"a snapshot is the bytes of snapshot(), got {type(value).__name__}")


def plain(name: str, value: Any, _depth: int = 0) -> Any:
    """A JSON-ready copy of ``value``: numpy scalars and arrays become Python numbers and lists;
    NaN, infinity, non-string keys, other types and nesting deeper than ``MAX_NESTING`` (or a
    container holding itself) raise :class:`ConfigError` naming the path."""
    if _depth > MAX_NESTING:
        raise ConfigError(f"{name}: nested deeper than {MAX_NESTING} levels (or a container that holds itself)")
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return check_float(name, value)
    if isinstance(value, np.ndarray):
        return plain(name, value.tolist(), _depth + 1)
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise ConfigError(f"{name}: keys must be strings, got {type(k).__name__} {k!r}")
            out[k] = plain(f"{name}.{k}", v, _depth + 1)
        return out
    if isinstance(value, (list, tuple)):
        return [plain(f"{name}[{i}]", v, _depth + 1) for i, v in enumerate(value)]
    raise ConfigError(f"{name}: {type(value).__name__} {value!r} is not a number, string, list or dict")


def options_json(options: Any) -> str | None:
    """``reset`` options as JSON for the core (keys are checked there, by name)."""
    if options is None:
        return None
    if not isinstance(options, Mapping):
        raise ConfigError(f"options must be a dict or None, got {type(options).__name__}")
    return json.dumps(plain("options", options), allow_nan=False)


def check_action(value: Any, shape: tuple[int, ...], name: str = "action") -> np.ndarray:
    """``value`` as a C-contiguous float64 array of exactly ``shape``, from a numeric dtype."""
    try:
        a = np.asarray(value)
    except (ValueError, TypeError) as e:
        raise InvalidActionError(f"{name} is not an array of shape {shape}: {e}") from e
    if a.dtype.kind not in "fiu":
        raise InvalidActionError(f"{name} must have a real numeric dtype (float or int), got {a.dtype}")
    if a.shape != shape:
        raise InvalidActionError(f"{name} has shape {a.shape}, expected {shape}")
    return np.ascontiguousarray(a, dtype=np.float64)


def check_seed(name: str, seed: Any) -> int | None:
    """A seed: ``None`` or a non-negative integer (numpy integers included)."""
    if seed is None:
        return None
    return check_int(name, seed, minimum=0)


def entropy_seed() -> int:
    """A fresh seed from OS entropy (as Gymnasium's ``seeding.np_random(None)``)."""
    return int(np.random.SeedSequence().entropy) % U64


def vector_seeds(seed: Any, num_envs: int) -> list[int | None] | None:
    """The seeds of a vector reset: ``None``; an int ``s`` (env ``i`` gets ``s + i``); or one
    seed (int or None) per env."""
    if seed is None:
        return None
    if isinstance(seed, numbers.Integral) and not isinstance(seed, (bool, np.bool_)):
        s = check_seed("seed", seed)
        return [(s + i) % U64 for i in range(num_envs)]
    if isinstance(seed, np.ndarray):
        seed = seed.tolist()
    if not isinstance(seed, Sequence) or isinstance(seed, str):
        raise ConfigError(f"seed must be an int, a list of {num_envs} ints (or None) or None, got {type(seed).__name__}")
    if len(seed) != num_envs:
        raise ConfigError(f"seed: got {len(seed)} seeds for {num_envs} envs")
    return [None if s is None else check_seed(f"seed[{i}]", s) % U64 for i, s in enumerate(seed)]


def has_display() -> bool:
    """Whether a window can be shown (a display on Linux/BSD, and no non-interactive backend)."""
    if os.environ.get("MPLBACKEND", "").lower() in {"agg", "pdf", "ps", "svg", "cairo", "template", "pgf"}:
        return False
    if sys.platform.startswith("linux") or "bsd" in sys.platform:
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True
