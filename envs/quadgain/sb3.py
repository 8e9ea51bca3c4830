"""A stable-baselines3 ``VecEnv`` over the Rust batch, so SB3 trains on it directly."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from quadgain import _core
from quadgain._batch import ENV_STATE, OBJECT_KEYS, BatchOwner
from quadgain._checks import U64, check_action, check_bool, check_index, check_seed, options_json
from quadgain.env import FEATURES
from quadgain.exceptions import NoAsyncCallError, ResetNeededError

#: the single env's step-info keys, copied per env into SB3's ``infos`` list
INFO_KEYS = (
    "t",
    "position",
    "position_ref",
    "position_error_m",
    "mpc_status",
    "mpc_fallback",
    "mpc_fallbacks",
    "chattering",
    "control_increment",
    "alpha",
    "crash_reason",
    "crashed",
)


class QuadgainVecEnv(BatchOwner, VecEnv):
    """``num_envs`` quadgain envs in one Rust batch, with SB3's conventions.

    SB3 resets finished envs inside ``step`` and returns the new episode's first observation;
    the final one is in ``infos[i]["terminal_observation"]`` and time-limit ends are flagged by
    ``infos[i]["TimeLimit.truncated"]``. Each ``infos[i]`` carries the single env's step-info
    keys (``t``, ``position``, ``position_error_m``, ``mpc_status``, ``alpha``,
    ``crash_reason``, ..., with ``report_timing`` also ``mpc_solve_time_us``); ``reset_infos[i]``
    holds ``scenario`` and ``seed`` of env ``i``'s current episode. Arguments and limits as
    :class:`quadgain.vector.QuadgainVectorEnv`, plus ``seed``.

    Seeding (the rule of :class:`~quadgain.env.QuadgainEnv`): ``QuadgainVecEnv(seed=s)`` is
    ``QuadgainVecEnv(); .seed(s); .reset()``: env ``i`` flies as a single env seeded ``s + i``.
    Without ``seed`` the batch starts from OS entropy.

    ``env_method("snapshot")`` / ``env_method("restore", snap, indices=i)``, ``get_attr`` of the
    per-env state (``scenario_name``, ``episode_seed``, ``elapsed_steps``, ``episode_periods``,
    ``done``, and ``render_mode``, ``window``, ``report_timing``) and ``set_attr`` of
    ``report_timing`` are supported; ``pickle`` / ``copy.deepcopy`` continue bit-identically.
    ``step_wait`` without ``step_async`` raises :class:`~quadgain.exceptions.NoAsyncCallError`
    and stepping before the first ``reset`` raises :class:`~quadgain.exceptions.ResetNeededError`.
    """

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | None = None,
        scenarios: list[str] | tuple[str, ...] | str | None = None,
        scenario_json: dict | None = None,
        controller: str = "hybrid",
        window: int = 16,
        perturbation: float = 0.0,
        wind_scale: float | tuple[float, float] = (1.0, 1.0),
        reward: dict | None = None,
        max_episode_steps: int | None = None,
        num_threads: int | None = None,
        seed: int | None = None,
        report_timing: bool = False,
        mpc_time_budget_us: float | None = None,
        distribution: str | dict | None = None,
    ) -> None:
        """Build the batch (seeded as :meth:`seed` ``(seed)`` when given)."""
        s = check_seed("seed", seed)
        n = self._build_batch(
            num_envs,
            num_threads,
            None if s is None else s % U64,
            (scenario, scenarios, scenario_json, controller, window, perturbation, wind_scale, reward, max_episode_steps, mpc_time_budget_us, distribution),
        )
        self._actions: np.ndarray | None = None
        self._needs_reset = True
        self.window = int(window)
        self.report_timing = check_bool("report_timing", report_timing)
        obs_space = spaces.Box(-_core.FEATURE_CLIP, _core.FEATURE_CLIP, shape=(self.window, FEATURES), dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, shape=(12,), dtype=np.float32)
        super().__init__(n, obs_space, act_space)
        if s is not None:
            self.seed(s)

    def reset(self) -> np.ndarray:
        """Reset every env: with the seeds of :meth:`seed` if set (else each env's stream
        continues) and the options of :meth:`set_options`."""
        seeds = [None if s is None else int(s) % U64 for s in self._seeds]
        groups: dict[str | None, list[bool]] = {}
        for i, opts in enumerate(self._options):
            key = options_json(opts or None)
            groups.setdefault(key, [False] * self.num_envs)[i] = True
        for key, mask in groups.items():
            obs, info = self._batch.reset(seeds, None if len(groups) == 1 else mask, key)
            for i in np.flatnonzero(mask):
                self.reset_infos[i] = {"scenario": info["scenario"][i], "seed": int(info["seed"][i])}
        self._reset_seeds()
        self._reset_options()
        self._needs_reset = False
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Check and store the actions (exactly ``(num_envs, 12)``) for :meth:`step_wait`."""
        if self._needs_reset:
            raise ResetNeededError("Cannot call step_async() before calling reset()")
        self._actions = check_action(actions, (self.num_envs, 12), "actions")

    def step_wait(self) -> VecEnvStepReturn:
        """Step the batch; finished envs are reset in the same step (SB3's convention)."""
        if self._actions is None:
            raise NoAsyncCallError("Calling `step_wait` without any prior call to `step_async`.", "step")
        obs, rewards, terminated, truncated, info = self._batch.step(self._actions, True)
        self._actions = None
        dones = terminated | truncated
        keys = (*INFO_KEYS, "mpc_solve_time_us") if self.report_timing else INFO_KEYS
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for key in keys:
            values = info[key]
            as_py = (lambda v: v) if key in OBJECT_KEYS else (lambda v: v.tolist())
            for i in range(self.num_envs):
                infos[i][key] = as_py(values[i])
        if dones.any():
            terminal = self._batch.terminal_observations()
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = terminal[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                state = self._batch.env_state(int(i))
                self.reset_infos[i] = {"scenario": state["scenario_name"], "seed": state["episode_seed"]}
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        """Nothing to release (the batch is freed with the object)."""

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Per-env state (``scenario_name``, ``episode_seed``, ``elapsed_steps``,
        ``episode_periods``, ``done``) or the shared ``render_mode``, ``window``, ``report_timing``."""
        idx = self._indices(indices)
        if attr_name in ENV_STATE:
            return self._env_state(attr_name, idx)
        if attr_name == "render_mode":
            return [None] * len(idx)
        if attr_name in ("window", "report_timing"):
            return [getattr(self, attr_name)] * len(idx)
        raise AttributeError(
            f"QuadgainVecEnv envs expose no attribute {attr_name!r}; "
            f"available: {', '.join((*ENV_STATE, 'render_mode', 'window', 'report_timing'))}"
        )

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Only ``report_timing`` can be set, and for every env (it is batch-wide)."""
        if attr_name != "report_timing":
            raise AttributeError(f"cannot set {attr_name!r} on the Rust batch's envs (only 'report_timing')")
        if indices is not None and sorted(self._indices(indices)) != list(range(self.num_envs)):
            raise AttributeError("report_timing is batch-wide: set it for all envs (indices=None)")
        self.report_timing = check_bool("report_timing", value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any) -> list[Any]:
        """``snapshot`` (no arguments) or ``restore`` (one snapshot) on the selected envs."""
        idx = self._indices(indices)
        if method_name == "snapshot" and not method_args and not method_kwargs:
            return [self.snapshot(i) for i in idx]
        if method_name == "restore" and len(method_args) == 1 and not method_kwargs:
            return [self.restore(i, method_args[0]) for i in idx]
        raise AttributeError(
            f"the Rust batch's envs have no method {method_name!r} with these arguments; "
            "available: snapshot(), restore(snapshot)"
        )

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """The batch's envs are never wrapped."""
        return [False] * len(self._indices(indices))

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed env ``i`` with ``seed + i`` at the next :meth:`reset` (SB3's rule); ``seed`` is
        ``None`` or a non-negative int, as for the single env."""
        return super().seed(check_seed("seed", seed))

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, np.ndarray):
            indices = indices.tolist()
        if not isinstance(indices, Iterable) or isinstance(indices, (str, bytes)):
            indices = [indices]
        return [check_index(f"indices[{k}]", i, self.num_envs) for k, i in enumerate(indices)]
