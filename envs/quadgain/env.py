"""The quadgain Gymnasium environment: a quadrotor flown by the hybrid MPC + PID + SMDOB loop,
whose action is the PID's 12 gain-adjustment factors."""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from quadgain import _core
from quadgain.exceptions import ConfigError

FEATURES = 20
CONTROLLERS = ("hybrid", "hybrid-no-smdob", "hybrid-no-hinf")


def build_config(
    scenario: str | None,
    scenarios: list[str] | tuple[str, ...] | None,
    scenario_json: dict | None,
    controller: str,
    window: int,
    perturbation: float,
    wind_scale: tuple[float, float],
    reward: dict | None,
    max_episode_steps: int | None = None,
) -> str:
    """The JSON ``EnvConfig`` the Rust core is built from (validated there, errors name fields)."""
    if scenarios is not None and scenario is not None and scenario not in scenarios:
        raise ConfigError(f"scenario {scenario!r} is not among scenarios={list(scenarios)!r}")
    names = list(scenarios) if scenarios is not None else ([scenario] if scenario is not None else [])
    unknown = [n for n in names if n not in _core.SCENARIOS]
    if unknown:
        raise ConfigError(f"unknown scenario {unknown[0]!r}; valid: {', '.join(_core.SCENARIOS)}")
    if controller not in CONTROLLERS:
        raise ConfigError(f"unknown controller {controller!r}; the action adapts the PID of: {', '.join(CONTROLLERS)}")
    cfg: dict[str, Any] = {
        "scenarios": names,
        "controller": controller,
        "window": int(window),
        "perturbation": float(perturbation),
        "wind_scale": [float(wind_scale[0]), float(wind_scale[1])],
    }
    if scenario_json is not None:
        cfg["scenario_json"] = scenario_json
        cfg["scenarios"] = []
    if reward is not None:
        cfg["reward"] = dict(reward)
    if max_episode_steps is not None:
        cfg["max_episode_steps"] = int(max_episode_steps)
    return json.dumps(cfg)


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
    ``Kd = Kd0 (1 + 0.4 alpha[8:12])`` for the roll, pitch, yaw and thrust channels.

    ## Action Space

    ``Box(-1, 1, (12,), float32)``. Entries outside ``[-1, 1]`` are **clipped**; NaN or
    infinity raises :class:`~quadgain.exceptions.InvalidActionError` (a ``ValueError``) naming
    the index.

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

    ``reset``: ``scenario``, ``seed`` (the core's seed). ``step``: ``t`` (s), ``position`` and
    ``position_ref`` (m), ``position_error_m``, ``mpc_status`` (``fast_path``, ``solved``,
    ``almost_solved``, ``infeasible``, ``max_iterations``, ``numerical_error``),
    ``mpc_fallback``, ``chattering``, ``control_increment``, ``alpha`` (as applied, clipped),
    ``crash_reason`` (None while flying) and, with ``report_timing``, ``mpc_solve_time_us``.

    ## Episode End

    1. Termination: a crash: roll or pitch beyond 80 degrees, more than 5 m from the reference,
       1 m below the lowest reference point, a non-finite state, or outside the geofence
       (``info["crash_reason"]`` says which).
    2. Truncation: the scenario's path has been flown to its end, or ``max_episode_steps``.

    ## Arguments

    | Parameter     | Type              | Default          | Description |
    |---------------|-------------------|------------------|-------------|
    | scenario      | str               | ``"V1_02_medium"`` | built-in scenario (``quadgain.SCENARIOS``) |
    | scenarios     | list[str] or None | None             | draw one per reset (overrides ``scenario``) |
    | scenario_json | dict or None      | None             | a full scenario document instead of a name |
    | controller    | str               | ``"hybrid"``     | ``hybrid``, ``hybrid-no-smdob`` or ``hybrid-no-hinf`` |
    | window        | int               | 16               | observation window W |
    | perturbation  | float             | 0.0              | half-width of the parameter perturbation (paper: 0.25) |
    | wind_scale    | (float, float)    | (1.0, 1.0)       | range of the disturbance intensity factor |
    | reward        | dict or None      | None             | override reward weights (``error_scale_m``, ...) |
    | report_timing | bool              | False            | add the MPC's wall time ``mpc_solve_time_us`` to ``info`` (off by default: it is the one non-deterministic value) |
    | render_mode   | str or None       | None             | ``"rgb_array"`` or ``"human"`` |

    Unknown keyword arguments raise ``TypeError`` naming them; bad values raise
    :class:`~quadgain.exceptions.ConfigError` naming the field.

    ## Vectorized environment

    ``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` returns a
    :class:`quadgain.vector.QuadgainVectorEnv`: one Rust batch steps all ``N`` envs in one call
    with the GIL released, in parallel (``num_threads`` kwarg), with ``NEXT_STEP`` autoreset.
    :class:`quadgain.sb3.QuadgainVecEnv` wraps the same batch for stable-baselines3.

    ## Snapshots

    ``env.unwrapped.snapshot()`` returns bytes (picklable) capturing the whole simulation;
    ``env.unwrapped.restore(s)`` continues bit-identically.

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
        scenario: str | None = "V1_02_medium",
        scenarios: list[str] | tuple[str, ...] | None = None,
        scenario_json: dict | None = None,
        controller: str = "hybrid",
        window: int = 16,
        perturbation: float = 0.0,
        wind_scale: tuple[float, float] = (1.0, 1.0),
        reward: dict | None = None,
        report_timing: bool = False,
        render_mode: str | None = None,
    ) -> None:
        """Build the environment (see the class docstring for the arguments)."""
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self._config_json = build_config(
            scenario, scenarios, scenario_json, controller, window, perturbation, wind_scale, reward
        )
        self._core = _core.Env(self._config_json, 0)
        self.window = int(window)
        self.report_timing = bool(report_timing)
        self.render_mode = render_mode
        self.action_space = spaces.Box(-1.0, 1.0, shape=(12,), dtype=np.float32)
        self.observation_space = spaces.Box(-_core.FEATURE_CLIP, _core.FEATURE_CLIP, shape=(self.window, FEATURES), dtype=np.float32)
        self._renderer = None

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode; the simulation's seed is drawn from ``self.np_random``."""
        super().reset(seed=seed)
        core_seed = int(self.np_random.integers(0, 2**63 - 1))
        opts = None if options is None else json.dumps(options)
        obs = self._core.reset(core_seed, opts)
        info = {"scenario": self._core.scenario_name, "seed": core_seed}
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Fly one 50 ms period with gain factors ``action`` (clipped to [-1, 1])."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (12,):
            raise ConfigError(f"action has shape {np.shape(action)}, expected (12,)")
        obs, reward, terminated, truncated, info = self._core.step(np.ascontiguousarray(a))
        if not self.report_timing:
            del info["mpc_solve_time_us"]
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), bool(terminated), bool(truncated), info

    def snapshot(self) -> bytes:
        """The whole simulation state as bytes (picklable); see :meth:`restore`."""
        return bytes(self._core.snapshot())

    def restore(self, snapshot: bytes) -> None:
        """Continue bit-identically from :meth:`snapshot` bytes."""
        self._core.restore(bytes(snapshot))

    def render(self) -> np.ndarray | None:
        """A 3D view of the path, the reference point and the vehicle."""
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
