"""The closed loop's end cases through the Python env: divergence, the MPC's time budget, and
regulator exports given as folders."""

from __future__ import annotations

import pathlib
import shutil

import numpy as np
import pytest

import quadgain
from quadgain import load_regulator
from quadgain.env import QuadgainEnv
from quadgain.vector import QuadgainVectorEnv

ROOT = pathlib.Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "rust" / "nn" / "tests" / "fixtures"


def test_a_numerical_blow_up_terminates_the_episode_as_a_crash() -> None:
    """A 1e6 wind ends the episode with a crash reason; it used to raise ConfigError."""
    env = QuadgainEnv(scenario="V2_03_difficult")
    env.reset(seed=1, options={"wind_scale": 1e6})
    for _ in range(50):
        _, reward, terminated, truncated, info = env.step(np.zeros(12, dtype=np.float32))
        if terminated:
            break
    assert terminated and not truncated
    assert info["crash_reason"] is not None
    assert np.isfinite(reward)


def test_the_vector_env_ends_diverging_episodes_without_raising() -> None:
    envs = QuadgainVectorEnv(num_envs=2, scenario="V2_03_difficult")
    envs.reset(seed=3, options={"wind_scale": 1e6})
    ended = np.zeros(2, dtype=bool)
    for _ in range(30):
        obs, _, terminated, _, _ = envs.step(np.zeros((2, 12)))
        ended |= terminated
    assert ended.all()
    assert np.isfinite(obs).all()


def test_the_mpc_time_budget_is_a_status_and_a_count_in_info() -> None:
    """A budget no iterative solve can meet: every step past the (closed-form, bounded) fast path
    flies the shifted plan, named ``budget_exceeded`` and counted in ``mpc_fallbacks``."""
    env = QuadgainEnv(scenario="V2_03_difficult", mpc_time_budget_us=1e-3)
    env.reset(seed=0, options={"wind_scale": 8.0})
    statuses = []
    for _ in range(60):
        _, _, terminated, _, info = env.step(np.zeros(12, dtype=np.float32))
        statuses.append(info["mpc_status"])
        if terminated:
            break
    assert "budget_exceeded" in statuses, statuses
    assert set(statuses) <= {"fast_path", "budget_exceeded"}, statuses
    assert info["mpc_fallbacks"] == statuses.count("budget_exceeded")
    # without a budget (the default) nothing falls back on a nominal flight
    env = QuadgainEnv(scenario="V1_02_medium")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(12, dtype=np.float32))
    assert info["mpc_fallbacks"] == 0 and info["mpc_status"] != "budget_exceeded"
    with pytest.raises(ValueError, match="mpc_time_budget_us"):
        QuadgainEnv(mpc_time_budget_us=float("nan"))
    with pytest.raises(ValueError, match="time_budget_us"):
        QuadgainEnv(mpc_time_budget_us=-1.0)


def test_load_regulator_accepts_the_export_folder(tmp_path: pathlib.Path) -> None:
    """``quadgain-export --out DIR`` writes a folder; ``load_regulator(DIR)`` reads it."""
    for name in ("model.json", "model.safetensors"):
        shutil.copy(FIXTURES / name, tmp_path / name)
    from_folder = load_regulator(tmp_path)
    from_manifest = load_regulator(FIXTURES / "model.json")
    window = np.random.default_rng(0).standard_normal((from_folder.window, 20)).astype(np.float32)
    assert np.array_equal(from_folder(window), from_manifest(window))
    (tmp_path / "model.safetensors").unlink()
    with pytest.raises(quadgain.RegulatorError, match="model.safetensors"):
        load_regulator(tmp_path)
