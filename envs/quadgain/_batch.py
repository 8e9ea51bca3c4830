"""What the Gymnasium vector env and the SB3 adapter share: building the Rust batch (with its
size limits), per-env snapshots, per-env attributes, pickling and the info arrays."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from quadgain import _core
from quadgain._checks import check_index, check_int, check_snapshot, entropy_seed
from quadgain.env import build_config

#: per-env attributes read from the Rust batch (``get_attr`` / ``call``)
ENV_STATE = ("scenario_name", "episode_seed", "elapsed_steps", "episode_periods", "done")
#: per-env step-info keys that hold strings or None (object arrays in the vector info)
OBJECT_KEYS = ("mpc_status", "crash_reason")


class BatchOwner:
    """Owns a ``_core.BatchEnv``; mixed into the vector env and the SB3 adapter."""

    _batch: _core.BatchEnv
    _config_json: str
    num_envs: int

    def _build_batch(
        self,
        num_envs: Any,
        num_threads: Any,
        seed: int | None,
        config_args: tuple[Any, ...],
    ) -> int:
        """Check the sizes (before anything is built), build the batch; returns ``num_envs``."""
        n = check_int("num_envs", num_envs, minimum=1, maximum=_core.MAX_NUM_ENVS)
        if num_threads is None:
            threads = min(n, os.cpu_count() or 1)
        else:
            threads = check_int("num_threads", num_threads, minimum=1, maximum=_core.MAX_NUM_THREADS)
        self._config_json = build_config(*config_args)
        self._batch = _core.BatchEnv(self._config_json, n, threads, entropy_seed() if seed is None else seed)
        return n

    @property
    def num_threads(self) -> int:
        """Threads stepping the batch."""
        return self._batch.num_threads

    def snapshot(self, index: int) -> bytes:
        """Env ``index``'s state as bytes (as ``QuadgainEnv.snapshot``)."""
        return bytes(self._batch.snapshot(check_index("index", index, self.num_envs)))

    def restore(self, index: int, snapshot: bytes) -> None:
        """Continue env ``index`` from snapshot bytes of an env of the same configuration (a
        single env built with the same arguments qualifies); an ended episode is reset on the
        env's next step."""
        self._batch.restore(check_index("index", index, self.num_envs), check_snapshot(snapshot))

    def _env_state(self, name: str, indices: list[int]) -> list[Any]:
        return [self._batch.env_state(i)[name] for i in indices]

    def __getstate__(self) -> dict[str, Any]:
        """Pickle through the per-env snapshots (the Rust batch itself is not picklable)."""
        state = self.__dict__.copy()
        state["_batch"] = (self._batch.num_threads, [self.snapshot(i) for i in range(self.num_envs)])
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Rebuild the batch from the configuration and restore every env."""
        threads, snapshots = state.pop("_batch")
        self.__dict__.update(state)
        self._batch = _core.BatchEnv(self._config_json, len(snapshots), threads, 0)
        for i, s in enumerate(snapshots):
            self._batch.restore(i, s)


def object_arrays(info: dict[str, Any]) -> dict[str, Any]:
    """Turn the core's string lists (``mpc_status``, ``crash_reason``, ``scenario``) into the
    object arrays of Gymnasium's vector-info convention."""
    for key in (*OBJECT_KEYS, "scenario"):
        if key in info:
            arr = np.empty(len(info[key]), dtype=object)
            arr[:] = info[key]
            info[key] = arr
    return info
