"""A natively vectorised quadgain env: one Rust batch steps all N envs in one call."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from quadgain import _core
from quadgain.env import FEATURES, build_config
from quadgain.exceptions import ConfigError


class QuadgainVectorEnv(VectorEnv):
    """``N`` quadgain envs stepped together in Rust, in parallel, with the GIL released.

    Same arguments as :class:`quadgain.env.QuadgainEnv` plus ``num_envs``, ``num_threads``
    (default: the number of CPUs, at most ``num_envs``) and ``max_episode_steps`` (truncation,
    counted per env). Finished envs are reset on their **next** step (Gymnasium's
    ``AutoresetMode.NEXT_STEP``): that step ignores the env's action and returns its first
    observation with reward 0 and both flags false. ``info`` holds per-env arrays with the
    ``_key`` masks of Gymnasium's vector convention (``t``, ``position_error_m``,
    ``chattering``, ``control_increment``, ``mpc_fallback``, ``crashed``, and with
    ``report_timing`` the wall-clock ``mpc_solve_time_us``).

    Seeding: ``reset(seed=s)`` seeds env ``i`` with ``s + i``; a list seeds each env.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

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
        report_timing: bool = False,
        render_mode: str | None = None,
    ) -> None:
        """Build ``num_envs`` envs of one configuration."""
        if render_mode is not None:
            raise ConfigError("the vector env does not render; render a single env instead")
        if int(num_envs) < 1:
            raise ConfigError(f"num_envs must be at least 1, got {num_envs}")
        self.num_envs = int(num_envs)
        threads = int(num_threads) if num_threads is not None else min(self.num_envs, os.cpu_count() or 1)
        config = build_config(
            scenario, scenarios, scenario_json, controller, window, perturbation, wind_scale, reward, max_episode_steps
        )
        self._batch = _core.BatchEnv(config, self.num_envs, threads, 0)
        self.window = int(window)
        self.report_timing = bool(report_timing)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(12,), dtype=np.float32)
        self.single_observation_space = spaces.Box(-_core.FEATURE_CLIP, _core.FEATURE_CLIP, shape=(self.window, FEATURES), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None

    @property
    def num_threads(self) -> int:
        """Threads stepping the batch."""
        return self._batch.num_threads

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env; ``seed`` (int: env ``i`` gets ``seed + i``; or one per env)."""
        super().reset(seed=seed)
        if seed is None:
            seeds = None
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = [int(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise ConfigError(f"got {len(seeds)} seeds for {self.num_envs} envs")
        import json

        obs = self._batch.reset(seeds, None if options is None else json.dumps(options))
        return obs, {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step all envs with ``actions`` of shape ``(num_envs, 12)``."""
        a = np.ascontiguousarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 12):
            raise ConfigError(f"actions have shape {np.shape(actions)}, expected ({self.num_envs}, 12)")
        obs, rew, term, trunc, info = self._batch.step(a, False)
        if not self.report_timing:
            del info["mpc_solve_time_us"], info["_mpc_solve_time_us"]
        return obs, rew, term, trunc, info
