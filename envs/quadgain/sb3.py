"""A stable-baselines3 ``VecEnv`` over the Rust batch, so SB3 trains on it directly."""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from quadgain import _core
from quadgain.env import FEATURES, build_config
from quadgain.exceptions import ConfigError


class QuadgainVecEnv(VecEnv):
    """``num_envs`` quadgain envs in one Rust batch, with SB3's conventions.

    SB3 resets finished envs inside ``step`` and returns the new episode's first observation;
    the final one is in ``infos[i]["terminal_observation"]`` and time-limit ends are flagged by
    ``infos[i]["TimeLimit.truncated"]``. Arguments as :class:`quadgain.vector.QuadgainVectorEnv`.
    """

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | None = "V1_02_medium",
        scenarios: list[str] | tuple[str, ...] | None = None,
        scenario_json: dict | None = None,
        controller: str = "hybrid",
        window: int = 16,
        perturbation: float = 0.0,
        wind_scale: tuple[float, float] = (1.0, 1.0),
        reward: dict | None = None,
        max_episode_steps: int | None = None,
        num_threads: int | None = None,
        seed: int = 0,
    ) -> None:
        """Build the batch (env ``i`` first reset with ``seed + i``)."""
        if int(num_envs) < 1:
            raise ConfigError(f"num_envs must be at least 1, got {num_envs}")
        threads = int(num_threads) if num_threads is not None else min(int(num_envs), os.cpu_count() or 1)
        config = build_config(
            scenario, scenarios, scenario_json, controller, window, perturbation, wind_scale, reward, max_episode_steps
        )
        self._batch = _core.BatchEnv(config, int(num_envs), threads, int(seed))
        self._actions: np.ndarray | None = None
        obs_space = spaces.Box(-_core.FEATURE_CLIP, _core.FEATURE_CLIP, shape=(int(window), FEATURES), dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, shape=(12,), dtype=np.float32)
        super().__init__(int(num_envs), obs_space, act_space)

    def reset(self) -> np.ndarray:
        """Reset every env: with the seeds of :meth:`seed` if set, else each env's next seed."""
        seeds = None if any(s is None for s in self._seeds) else [int(s) for s in self._seeds]
        obs = self._batch.reset(seeds, None)
        self._reset_seeds()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions for :meth:`step_wait`."""
        self._actions = np.ascontiguousarray(np.reshape(actions, (self.num_envs, 12)), dtype=np.float64)

    def step_wait(self) -> VecEnvStepReturn:
        """Step the batch; finished envs are reset in the same step (SB3's convention)."""
        if self._actions is None:
            raise ConfigError("step_wait called without step_async")
        obs, rewards, terminated, truncated, info = self._batch.step(self._actions, True)
        self._actions = None
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [
            {"position_error_m": float(info["position_error_m"][i]), "crashed": bool(info["crashed"][i])}
            for i in range(self.num_envs)
        ]
        if dones.any():
            terminal = self._batch.terminal_observations()
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = terminal[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        """Nothing to release (the batch is freed with the object)."""

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attributes of the (identical) envs: ``render_mode`` is None; others are refused."""
        n = len(self._indices(indices))
        if attr_name == "render_mode":
            return [None] * n
        raise AttributeError(f"QuadgainVecEnv envs expose no attribute {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Setting env attributes is not supported by the Rust batch."""
        raise AttributeError(f"cannot set {attr_name!r} on the Rust batch's envs")

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any) -> list[Any]:
        """Calling env methods is not supported by the Rust batch."""
        raise AttributeError(f"the Rust batch's envs have no method {method_name!r} to call")

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """The batch's envs are never wrapped."""
        return [False] * len(self._indices(indices))

    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return list(indices)
