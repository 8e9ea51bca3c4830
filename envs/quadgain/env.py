"""The quadgain Gymnasium environment: a quadrotor flown by the hybrid MPC + PID + SMDOB loop,
whose action is the PID's 12 gain-adjustment factors."""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from quadgain import _core
from quadgain._checks import (
    U64,
    check_action,
    check_float,
    check_int,
    check_bool,
    check_seed,
    check_snapshot,
    has_display,
    options_json,
    plain,
)
from quadgain.exceptions import ConfigError, ResetNeededError

FEATURES = 20
CONTROLLERS = ("hybrid", "hybrid-no-hinf")
# the stack's fixed-gain controllers (no adaptive PID for the action to act on): refused by name
# hybrid-no-smdob flies alpha = 0: the regulator was trained with the observer's estimates among
# its inputs, and an ablation must fly what it claims to ablate (docs/CONTROL.md)
# the full-rate baselines (se3, indi, l1-se3) have no PID at all
FIXED_GAIN_CONTROLLERS = ("cascade-pid", "mpc-pid", "hybrid-fixed", "hybrid-no-smdob", "se3", "indi", "l1-se3")
DEFAULT_SCENARIO = "V1_02_medium"


def _scenario_names(scenario: Any, scenarios: Any) -> list[str]:
    """The built-in scenario names the env draws from (``scenarios`` wins; a str is one name)."""
    if scenarios is None:
        names = [DEFAULT_SCENARIO if scenario is None else scenario]
    else:
        if isinstance(scenarios, str):
            scenarios = [scenarios]
        if not isinstance(scenarios, Sequence):
            raise ConfigError(f"scenarios must be a list of names, got {type(scenarios).__name__}")
        names = list(scenarios)
        if not names:
            raise ConfigError(f"scenarios is empty: name at least one of {', '.join(_core.SCENARIOS)}")
        if scenario is not None and scenario not in names:
            raise ConfigError(f"scenario {scenario!r} is not among scenarios={names!r}")
    for i, n in enumerate(names):
        if not isinstance(n, str):
            raise ConfigError(f"scenarios[{i}] must be a scenario name (str), got {type(n).__name__} {n!r}")
        if n not in _core.SCENARIOS:
            raise ConfigError(f"unknown scenario {n!r}; valid: {', '.join(_core.SCENARIOS)}")
    return names


def build_config(
    scenario: str | None,
    scenarios: list[str] | tuple[str, ...] | str | None,
    scenario_json: dict | None,
    controller: str,
    window: int,
    perturbation: float,
    wind_scale: float | tuple[float, float],
    reward: dict | None,
    max_episode_steps: int | None = None,
    mpc_time_budget_us: float | None = None,
    distribution: str | Mapping | None = None,
) -> str:
    """The JSON ``EnvConfig`` the Rust core is built from.

    Types, finiteness and the combination of arguments are checked here, naming the argument
    (and the key path inside ``reward`` / ``scenario_json``); ranges are checked by the core,
    which names the field too.
    """
    if distribution is not None:
        if scenario_json is not None or scenarios is not None:
            given = "scenario_json" if scenario_json is not None else "scenarios"
            raise ConfigError(f"{given} and distribution are both given; the distribution draws every episode's path")
        scenario = None
        scenario_json = None
        if isinstance(distribution, str):
            distribution = {"split": distribution}
        if not isinstance(distribution, Mapping):
            raise ConfigError(
                f"distribution must be a split name ('train', 'validation', 'test') or a dict "
                f"{{'split': ..., 'spec': {{...}}}}, got {type(distribution).__name__}"
            )
        names: list[str] = []
    elif scenario_json is not None:
        if scenario is not None or scenarios is not None:
            given = "scenario" if scenario is not None else "scenarios"
            raise ConfigError(
                f"{given} and scenario_json are both given; pass one of them "
                "(the gym.make ids set scenario: add scenario=None to fly scenario_json)"
            )
        if not isinstance(scenario_json, Mapping):
            raise ConfigError(f"scenario_json must be a dict (a scenario document), got {type(scenario_json).__name__}")
        names: list[str] = []
    else:
        names = _scenario_names(scenario, scenarios)
    if isinstance(controller, str) and controller in FIXED_GAIN_CONTROLLERS:
        raise ConfigError(
            f"controller {controller!r} does not adapt its gains, so the action would be ignored; "
            f"the action adapts the PID of: {', '.join(CONTROLLERS)}"
        )
    if not isinstance(controller, str) or controller not in CONTROLLERS:
        raise ConfigError(f"unknown controller {controller!r}; the action adapts the PID of: {', '.join(CONTROLLERS)}")
    if isinstance(wind_scale, (str, bytes)) or not isinstance(wind_scale, Sequence | np.ndarray):
        lo = hi = check_float("wind_scale", wind_scale)
    else:
        if len(wind_scale) != 2:
            raise ConfigError(f"wind_scale must be a number or a pair (lo, hi), got {len(wind_scale)} values")
        lo, hi = check_float("wind_scale[0]", wind_scale[0]), check_float("wind_scale[1]", wind_scale[1])
    cfg: dict[str, Any] = {
        "scenarios": names,
        "controller": controller,
        "window": check_int("window", window, minimum=1),
        "perturbation": check_float("perturbation", perturbation),
        "wind_scale": [lo, hi],
    }
    if scenario_json is not None:
        cfg["scenario_json"] = plain("scenario_json", scenario_json)
    if reward is not None:
        if not isinstance(reward, Mapping):
            raise ConfigError(f"reward must be a dict of weights and scales, got {type(reward).__name__}")
        cfg["reward"] = {k: check_float(f"reward.{k}", v) for k, v in plain("reward", reward).items()}
    if max_episode_steps is not None:
        cfg["max_episode_steps"] = check_int("max_episode_steps", max_episode_steps, minimum=1, maximum=U64 - 1)
    if mpc_time_budget_us is not None:
        cfg["mpc_time_budget_us"] = check_float("mpc_time_budget_us", mpc_time_budget_us)
    if distribution is not None:
        cfg["distribution"] = plain("distribution", distribution)
    return json.dumps(cfg, allow_nan=False)


class QuadgainEnv(gym.Env):
    r"""A quadrotor tracking a reference path under disturbances; the agent sets the PID gains.

    ## Description

    The vehicle (Table 4 of Zhou et al. 2026: 1.2 kg X-layout quadrotor) is flown by the paper's
    hybrid controller, all in Rust: an H-infinity robust MPC (20 Hz) plans roll, pitch and
    thrust references; a 4-channel PID (500 Hz) tracks them with the sliding-mode disturbance
    observer's estimates fed forward; RK4 physics runs at 1 kHz with wind, turbulence, gusts,
    sensor noise and actuator faults from the scenario. Each step the agent chooses the
    **gain-adjustment factor** ``alpha`` (what the paper's Transformer outputs) for the next
    50 ms: ``Kp = Kp0 (1 + 0.6 alpha[0:4])``, ``Ki = Ki0 (1 + 0.7 alpha[4:8])``,
    ``Kd = Kd0 (1 + 0.4 alpha[8:12])`` for the roll, pitch, yaw and thrust channels. Every action
    is clipped to ``[-1, 1]`` and then projected into the **certified gain box**
    (:meth:`alpha_bounds`; docs/CONTROL.md): the part of the paper's box where the lower layer
    keeps 30 deg of phase and 6 dB of gain margin over the +-25 % parameter family.

    ## Action Space

    ``Box(-1, 1, (12,), float32)``. Entries outside ``[-1, 1]`` are **clipped**; NaN or
    infinity raises :class:`~quadgain.exceptions.InvalidActionError` (a ``ValueError``) naming
    the index. The action must have exactly the shape ``(12,)`` (``(1, 12)`` or ``(12, 1)`` are
    refused, not reshaped) and a float or integer dtype (bool and str are refused); the error
    names the expected and the received shape or dtype.

    | Num  | Action                           | Min | Max |
    |------|----------------------------------|-----|-----|
    | 0-3  | Kp factor: roll, pitch, yaw, thrust | -1 | 1 |
    | 4-7  | Ki factor: roll, pitch, yaw, thrust | -1 | 1 |
    | 8-11 | Kd factor: roll, pitch, yaw, thrust | -1 | 1 |

    ## Observation Space

    ``Box(-5, 5, (W, 20), float32)``: the last ``W`` (default 16) feature vectors of
    Eq. 9, oldest first, zero rows before ``W`` steps have been taken. Feature ``4 q + c`` is
    quantity ``q`` of channel ``c`` (roll, pitch, yaw, thrust), divided by a fixed scale and
    clipped to ``[-5, 5]`` (``quadgain.FEATURE_CLIP``), which is why the space is bounded
    rather than ``(-inf, inf)`` (``quadgain.FEATURE_NAMES`` lists them):

    | Num   | Observation (roll, pitch, yaw, thrust) | Unit                      | Scale (divisor)         |
    |-------|----------------------------------------|---------------------------|-------------------------|
    | 0-3   | error ``e`` (attitude; altitude)       | rad, rad, rad, m          | 0.2, 0.2, 0.5, 0.5      |
    | 4-7   | integral of ``e``                      | rad s, rad s, rad s, m s  | 0.05, 0.05, 0.1, 0.2    |
    | 8-11  | filtered error rate                    | rad/s, rad/s, rad/s, m/s  | 2.0, 2.0, 2.0, 1.0      |
    | 12-15 | SMDOB estimate ``d_hat``               | rad/s^2 (x3), m/s^2       | 3.0, 3.0, 4.0, 2.5      |
    | 16-19 | last PID output                        | N m (x3), N               | 1.0, 1.0, 0.12, 6.0     |

    (``docs/CONTROL.md`` holds the authoritative scales.)

    ## Rewards

    Per step, while flying: ``r = 1 - tanh(e / 0.3 m) - 0.1 tanh(du / 0.5) - 0.1 tanh(c / 0.05)``
    with ``e`` the position error at the end of the step, ``du`` the step's change of the
    normalised PID outputs and ``c`` their per-inner-step variation (chattering). So
    ``r <= 1``, and a step that crashes gives ``-10``. Weights and scales are the ``reward`` kwarg.

    ## Starting State

    At rest on the path's first point, level, heading along the path's yaw, rotors at hover
    speed. At each reset the scenario (from ``scenarios``), the parameter perturbation
    (``U(1-p, 1+p)`` on mass, inertia, k_f, k_m independently) and the disturbance intensity
    (``U(*wind_scale)``) are drawn from the env's seeded generator; ``reset(options=...)`` pins
    them: ``{"scenario": "V2_03_difficult", "perturbation": {"mass_scale": 1.25}, "wind_scale": 2.0}``.

    ## Info

    ``reset``: ``scenario``, ``seed`` (the core's seed), and with ``distribution`` ``distribution_episode`` (the index in its split). ``step``: ``t`` (s), ``position`` and
    ``position_ref`` (m), ``position_error_m``, ``mpc_status`` (``fast_path``, ``active_set``,
    ``solved``, ``almost_solved``, ``budget_exceeded``, ``infeasible``, ``max_iterations``,
    ``numerical_error``), ``mpc_fallback`` (this period's command came from the fallback),
    ``mpc_fallbacks`` (fallbacks so far in the episode), ``chattering``, ``control_increment``, ``alpha`` (as applied: clipped, then projected into the certified box),
    ``crash_reason`` (None while flying) and, with ``report_timing``, ``mpc_solve_time_us``.

    ## Episode End

    1. Termination: a crash: roll or pitch beyond 80 degrees, more than 5 m from the reference,
       1 m below the lowest reference point, a non-finite state, or outside the geofence
       (``info["crash_reason"]`` says which).
    2. Truncation: the scenario's path has been flown to its end, or ``max_episode_steps``.

    ## Arguments

    | Parameter     | Type              | Default          | Description |
    |---------------|-------------------|------------------|-------------|
    | scenario      | str or None       | None (``"V1_02_medium"``) | built-in scenario (``quadgain.SCENARIOS``); the ids set it |
    | scenarios     | list[str], str or None | None        | draw one per reset (``scenario``, if given, must be among them); a str is one name |
    | scenario_json | dict or None      | None             | a full scenario document instead of a name (refused together with ``scenario``/``scenarios``: ``gym.make(id, scenario=None, scenario_json=doc)``) |
    | controller    | str               | ``"hybrid"``     | ``hybrid`` or ``hybrid-no-hinf``; the fixed-gain controllers (``cascade-pid``, ``mpc-pid``, ``hybrid-fixed``, ``hybrid-no-smdob``, ``se3``, ``indi``, ``l1-se3``) are refused: the action would be ignored |
    | window        | int               | 16               | observation window W (an int: ``2.7`` or ``"16"`` are refused) |
    | perturbation  | float             | 0.0              | half-width of the parameter perturbation (paper: 0.25) |
    | wind_scale    | float or (float, float) | (1.0, 1.0) | range of the disturbance intensity factor; a number ``x`` means ``(x, x)`` |
    | reward        | dict or None      | None             | override reward weights (``error_scale_m``, ...) |
    | report_timing | bool              | False            | add the MPC's wall time ``mpc_solve_time_us`` to ``info`` (off by default: it is the one non-deterministic value) |
    | mpc_time_budget_us | float or None | None          | the MPC's hard time budget per solve, us: a solve that would exceed it flies the shifted previous plan (``mpc_status`` ``budget_exceeded``). None (default) keeps seeded episodes bit-identical whatever the machine's load; 500 is the real-time setting |
    | distribution  | str, dict or None | None             | draw every episode from a split of the regulator's training distribution (``training/README.md``): ``"train"``, ``"validation"``, ``"test"``, or ``{"split": ..., "spec": {...}}`` (default spec: ``_core.default_distribution()``). Episode ``k`` of a split is the one ``quadgain-label`` and ``quadgain-eval-regulators`` fly for index ``k`` (path, perturbation, wind, fault, seed). Refused with ``scenarios``, ``scenario_json``, ``perturbation`` or ``wind_scale`` (the distribution draws them); ``scenario`` is ignored |
    | render_mode   | str or None       | None             | ``"rgb_array"`` or ``"human"`` (with no display, ``"human"`` warns once and draws nothing) |

    Unknown keyword arguments raise ``TypeError`` naming them; bad values (wrong type, NaN or
    infinity anywhere, out of range) raise :class:`~quadgain.exceptions.ConfigError` naming the
    field, e.g. ``reward.error_scale_m`` or ``scenario_json.plant.dt``.

    ## Seeding

    One rule for the single env, the vector env and the SB3 adapter: an env seeded ``s`` owns
    an *episode stream* (in Rust, from ``s`` modulo 2**64); every episode, explicit reset or
    auto-reset, is flown with the stream's next core seed (``info["seed"]``).
    ``reset(seed=s)`` restarts the stream (and seeds ``np_random`` as Gymnasium does);
    ``reset()`` continues it. Env ``i`` of a vector env seeded ``s`` is seeded ``s + i``, so it
    flies exactly the trajectories of a single env seeded ``s + i``. An env never seeded draws
    its seed from OS entropy at its first reset (Gymnasium's ``np_random_seed``), so unseeded
    runs differ across processes.

    ## Vectorized environment

    ``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` returns a
    :class:`quadgain.vector.QuadgainVectorEnv`: one Rust batch steps all ``N`` envs in one call
    with the GIL released, in parallel (``num_threads`` kwarg), with ``NEXT_STEP`` autoreset.
    :class:`quadgain.sb3.QuadgainVecEnv` wraps the same batch for stable-baselines3.

    ## Snapshots

    ``env.unwrapped.snapshot()`` returns bytes (picklable) capturing the whole simulation;
    ``env.unwrapped.restore(s)`` continues bit-identically. A snapshot carries its format
    version (``quadgain._core.SNAPSHOT_VERSION``) and the fingerprint of the env's
    configuration; restoring it into an env built with other arguments (scenarios, controller,
    window, perturbation, wind_scale, reward, ...), from another version, with unknown keys or
    with a step counter beyond the episode raises :class:`~quadgain.exceptions.SnapshotError`.
    ``pickle``, ``copy.deepcopy`` and ``cloudpickle`` of the env go through the snapshot: the
    copy continues bit-identically.

    ## Version History

    * v0: initial version.

    Example:
        >>> import gymnasium as gym
        >>> import quadgain
        >>> env = gym.make("quadgain/Track-v0", scenario="V1_02_medium")
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape
        (16, 20)
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        scenario: str | None = None,
        scenarios: list[str] | tuple[str, ...] | str | None = None,
        scenario_json: dict | None = None,
        controller: str = "hybrid",
        window: int = 16,
        perturbation: float = 0.0,
        wind_scale: float | tuple[float, float] = (1.0, 1.0),
        reward: dict | None = None,
        report_timing: bool = False,
        render_mode: str | None = None,
        mpc_time_budget_us: float | None = None,
        distribution: str | dict | None = None,
    ) -> None:
        """Build the environment (see the class docstring for the arguments)."""
        if render_mode is not None and (not isinstance(render_mode, str) or render_mode not in self.metadata["render_modes"]):
            raise ConfigError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self._config_json = build_config(
            scenario,
            scenarios,
            scenario_json,
            controller,
            window,
            perturbation,
            wind_scale,
            reward,
            mpc_time_budget_us=mpc_time_budget_us,
            distribution=distribution,
        )
        self._core = _core.Env(self._config_json, 0)
        self.window = int(window)
        self.report_timing = check_bool("report_timing", report_timing)
        self.render_mode = render_mode
        self.action_space = spaces.Box(-1.0, 1.0, shape=(12,), dtype=np.float32)
        self.observation_space = spaces.Box(-_core.FEATURE_CLIP, _core.FEATURE_CLIP, shape=(self.window, FEATURES), dtype=np.float32)
        self._renderer = None
        self._needs_reset = True
        self._stream_seeded = False
        self._draw_human = render_mode == "human" and has_display()
        if render_mode == "human" and not self._draw_human:
            warnings.warn(
                'render_mode="human" but no display is available (no DISPLAY / WAYLAND_DISPLAY, or a '
                'non-interactive MPLBACKEND): nothing will be drawn; use render_mode="rgb_array" for frames',
                UserWarning,
                stacklevel=2,
            )

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode: ``seed`` restarts the env's episode stream, ``None`` continues it
        (see "Seeding"); ``options`` pins the randomisation."""
        seed = check_seed("seed", seed)
        super().reset(seed=seed)
        opts = options_json(options)
        if seed is not None:
            stream: int | None = seed % U64
        elif not self._stream_seeded:
            # never seeded: Gymnasium's entropy seed, drawn on first use of np_random
            entropy = self.np_random_seed
            stream = (entropy if entropy >= 0 else int(self.np_random.integers(0, 2**63))) % U64
        else:
            stream = None
        obs = self._core.reset_seeded(stream, opts)
        self._stream_seeded = True
        self._needs_reset = False
        info = {"scenario": self._core.scenario_name, "seed": self._core.episode_seed}
        if self._core.distribution_episode is not None:
            info["distribution_episode"] = self._core.distribution_episode
        if self._draw_human:
            self.render()
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Fly one 50 ms period with gain factors ``action`` (shape ``(12,)``, clipped to [-1, 1])."""
        if self._needs_reset:
            raise ResetNeededError("Cannot call env.step() before calling env.reset()")
        a = check_action(action, (12,))
        obs, reward, terminated, truncated, info = self._core.step(a)
        if not self.report_timing:
            del info["mpc_solve_time_us"]
        if self._draw_human:
            self.render()
        return obs, float(reward), bool(terminated), bool(truncated), info

    def __getstate__(self) -> dict[str, Any]:
        """Pickle through the snapshot (the Rust core itself is not picklable)."""
        state = self.__dict__.copy()
        state["_core"] = self._core.snapshot()
        state["_renderer"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Rebuild the core from the configuration and continue from the snapshot."""
        snapshot = state.pop("_core")
        self.__dict__.update(state)
        self._core = _core.Env(self._config_json, 0)
        self._core.restore(snapshot)

    def alpha_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The certified gain box ``(lower, upper)`` (12 values each) that every action is
        projected into after clipping to ``[-1, 1]`` (docs/CONTROL.md, the gain certificate)."""
        lo, hi = self._core.alpha_bounds()
        return np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)

    def snapshot(self) -> bytes:
        """The whole simulation state as bytes (picklable); see :meth:`restore`."""
        return bytes(self._core.snapshot())

    def restore(self, snapshot: bytes) -> None:
        """Continue bit-identically from :meth:`snapshot` bytes, also in a fresh env before any
        :meth:`reset` (the snapshot carries the episode and the seed stream)."""
        self._core.restore(check_snapshot(snapshot))
        self._needs_reset = False
        self._stream_seeded = True

    def render(self) -> np.ndarray | None:
        """A 3D view of the path, the reference point and the vehicle."""
        if self.render_mode == "human" and not self._draw_human:
            return None
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                'You can specify the render_mode at initialization, e.g. gym.make("quadgain/Track-v0", render_mode="rgb_array")'
            )
            return None
        if self._renderer is None:
            from quadgain.render import Renderer

            self._renderer = Renderer(self._core.path_points(400), human=self.render_mode == "human")
        p, euler, p_ref, t = self._core.render_state()
        frame = self._renderer.draw(np.asarray(p), np.asarray(euler), np.asarray(p_ref), t)
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
