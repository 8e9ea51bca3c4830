"""A natively vectorised quadgain env: one Rust batch steps all N envs in one call."""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from quadgain import _core
from quadgain._batch import ENV_STATE, BatchOwner, object_arrays
from quadgain._checks import check_action, check_bool, options_json, vector_seeds
from quadgain.env import FEATURES
from quadgain.exceptions import ConfigError, ResetNeededError


class QuadgainVectorEnv(BatchOwner, VectorEnv):
    """``N`` quadgain envs stepped together in Rust, in parallel, with the GIL released.

    Same arguments as :class:`quadgain.env.QuadgainEnv` plus ``num_envs`` (at most
    ``quadgain._core.MAX_NUM_ENVS`` = 4096), ``num_threads`` (default: the number of CPUs, at
    most ``num_envs``; at most ``quadgain._core.MAX_NUM_THREADS`` = 256) and
    ``max_episode_steps`` (truncation, counted per env). Both sizes, and
    ``num_envs * window * 20 <= 2**26`` observation floats, are checked before anything is built. Finished envs are reset on their **next** step (Gymnasium's
    ``AutoresetMode.NEXT_STEP``): that step ignores the env's action and returns its first
    observation with reward 0 and both flags false.

    ``step`` takes actions of exactly ``(num_envs, 12)`` with a float or integer dtype
    (``(12, 2)``, a flat ``(24,)``, bool or str are refused, naming both shapes / the dtype).

    Info, in Gymnasium's vector convention (per-env arrays, each with a ``_key`` mask that is
    false where the env was auto-reset instead of stepped): the single env's keys, ``t``,
    ``position`` and ``position_ref`` ``(N, 3)``, ``position_error_m``, ``mpc_status`` and
    ``crash_reason`` (object arrays), ``mpc_fallback``, ``mpc_fallbacks``, ``chattering``, ``control_increment``,
    ``alpha`` ``(N, 12)``, plus ``crashed``, and with ``report_timing`` the wall-clock
    ``mpc_solve_time_us``. ``reset`` info: ``scenario`` (object array) and ``seed``, masked to
    the envs reset.

    Seeding (the rule of :class:`~quadgain.env.QuadgainEnv`): ``reset(seed=s)`` seeds env ``i``
    with ``s + i``, so env ``i`` flies exactly as a single env seeded ``s + i``; a list seeds
    each env (``None`` entries continue that env's stream); ``reset()`` continues every stream.
    An env never seeded starts from OS entropy, so unseeded runs differ across processes.

    Partial reset: ``reset(options={"reset_mask": mask})`` (a bool array of shape
    ``(num_envs,)`` with at least one True, as Gymnasium's ``SyncVectorEnv``) resets only the
    masked envs; the others keep their episode and their current observation is returned.

    Per env: :meth:`snapshot` / :meth:`restore`, :meth:`get_attr` / :meth:`call` for
    ``scenario_name``, ``episode_seed``, ``elapsed_steps``, ``episode_periods``, ``done``,
    ``snapshot``, and the shared ``window``, ``report_timing``, ``render_mode``;
    :meth:`set_attr` for ``report_timing``. ``pickle`` / ``copy.deepcopy`` go through the
    snapshots and continue bit-identically.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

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
        report_timing: bool = False,
        mpc_time_budget_us: float | None = None,
        distribution: str | dict | None = None,
        render_mode: str | None = None,
    ) -> None:
        """Build ``num_envs`` envs of one configuration."""
        if render_mode is not None:
            raise ConfigError("the vector env does not render; render a single env instead")
        self.num_envs = self._build_batch(
            num_envs,
            num_threads,
            None,
            (scenario, scenarios, scenario_json, controller, window, perturbation, wind_scale, reward, max_episode_steps, mpc_time_budget_us, distribution),
        )
        self.window = int(window)
        self.report_timing = check_bool("report_timing", report_timing)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(12,), dtype=np.float32)
        self.single_observation_space = spaces.Box(-_core.FEATURE_CLIP, _core.FEATURE_CLIP, shape=(self.window, FEATURES), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None
        self._needs_reset = True

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env (or those of ``options["reset_mask"]``); ``seed``: an int (env ``i``
        gets ``seed + i``), one seed per env, or None."""
        seeds = vector_seeds(seed, self.num_envs)
        # VectorEnv.reset seeds self.np_random; it takes one python int only
        super().reset(seed=int(seed) if seeds is not None and isinstance(seed, numbers.Integral) else None)
        options = dict(options) if options is not None else None
        mask = None
        if options is not None and "reset_mask" in options:
            mask = self._reset_mask(options.pop("reset_mask"))
        obs, info = self._batch.reset(seeds, mask, options_json(options))
        self._needs_reset = False
        return obs, object_arrays(info)

    def _reset_mask(self, mask: Any) -> list[bool]:
        m = np.asarray(mask)
        if m.dtype != np.bool_:
            raise ConfigError(f"options['reset_mask'] must have dtype bool, got {m.dtype}")
        if m.shape != (self.num_envs,):
            raise ConfigError(f"options['reset_mask'] must have shape ({self.num_envs},), got {m.shape}")
        if not m.any():
            raise ConfigError("options['reset_mask'] must have at least one True value")
        return m.tolist()

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step all envs with ``actions`` of shape ``(num_envs, 12)``."""
        if self._needs_reset:
            raise ResetNeededError("Cannot call step() before calling reset()")
        a = check_action(actions, (self.num_envs, 12), "actions")
        obs, rew, term, trunc, info = self._batch.step(a, False)
        if not self.report_timing:
            del info["mpc_solve_time_us"], info["_mpc_solve_time_us"]
        return obs, rew, term, trunc, object_arrays(info)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Per-env values of ``name`` (an attribute, or a method called with the arguments)."""
        every = range(self.num_envs)
        if name in ENV_STATE:
            return tuple(self._env_state(name, list(every)))
        if name == "snapshot":
            return tuple(self.snapshot(i) for i in every)
        if name in ("window", "report_timing", "render_mode"):
            return tuple(getattr(self, name) for _ in every)
        raise AttributeError(
            f"QuadgainVectorEnv envs have no attribute {name!r} to call or get; "
            f"available: {', '.join((*ENV_STATE, 'snapshot', 'window', 'report_timing', 'render_mode'))}"
        )

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Per-env values of the attribute ``name`` (see :meth:`call`)."""
        return self.call(name)

    def set_attr(self, name: str, values: Any) -> None:
        """Set ``report_timing`` (one value, or one per env, all equal: it is batch-wide)."""
        if name != "report_timing":
            raise AttributeError(f"QuadgainVectorEnv can set only 'report_timing', not {name!r}")
        vals = list(values) if isinstance(values, list | tuple) else [values]
        flags = [check_bool("report_timing", v) for v in vals]
        if len(set(flags)) != 1:
            raise ConfigError(f"report_timing is batch-wide: give one value, got {vals!r}")
        self.report_timing = flags[0]
