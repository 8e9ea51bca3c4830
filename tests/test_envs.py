"""API conformance, determinism, snapshots and bad input of the Gymnasium environments."""

from __future__ import annotations

import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import quadgain
from quadgain.vector import QuadgainVectorEnv

from conftest import IDS

SEED = 0
NUM_STEPS = 50


def rollout(env, seed, steps, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for k in range(steps):
        obs, r, term, trunc, info = env.step(actions[k])
        out.append((obs, r, term, trunc, info["position_error_m"]))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("env_id", IDS)
def test_check_env(env_id):
    env = gym.make(env_id).unwrapped
    check_env(env, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_check_env(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id).unwrapped
    # the only advisory: the (W, 20) window is neither an image nor a flat vector, by design
    # (it is the Transformer's token sequence); every check passes
    with pytest.warns(UserWarning, match="unconventional shape"):
        sb3_check_env(env, warn=True)


@pytest.mark.parametrize("env_id", IDS)
def test_make_vec(env_id):
    envs = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, QuadgainVectorEnv)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, _ = envs.reset(seed=1)
    assert obs.shape == (3, 16, 20) and obs.dtype == np.float32
    obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
    assert obs.shape == (3, 16, 20) and rew.shape == (3,) and term.dtype == np.bool_
    assert info["position_error_m"].shape == (3,) and info["_position_error_m"].all()
    envs.close()


def test_same_seed_same_rollout_single():
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, size=(NUM_STEPS, 12))
    a = rollout(gym.make("quadgain/Track-v0"), SEED, NUM_STEPS, actions)
    b = rollout(gym.make("quadgain/Track-v0"), SEED, NUM_STEPS, actions)
    assert data_equivalence(a, b, exact=True)
    c = rollout(gym.make("quadgain/Track-v0"), SEED + 1, NUM_STEPS, actions)
    assert not data_equivalence(a, c, exact=True)


def test_same_seed_same_rollout_vector():
    rng = np.random.default_rng(4)
    actions = rng.uniform(-1, 1, size=(NUM_STEPS, 2, 12))

    def run():
        envs = gym.make_vec("quadgain/Track-v0", num_envs=2, vectorization_mode="vector_entry_point")
        out = [envs.reset(seed=7)[0]]
        for k in range(NUM_STEPS):
            obs, rew, term, trunc, _ = envs.step(actions[k])
            out.append((obs, rew, term, trunc))
        return out

    assert data_equivalence(run(), run(), exact=True)


def test_vector_matches_single_env():
    """Env i of a vector env seeded s flies exactly like a single env seeded s + i."""
    envs = QuadgainVectorEnv(num_envs=2)
    obs_v, _ = envs.reset(seed=11)
    single = quadgain.env.QuadgainEnv()
    obs_s, _ = single.reset(seed=12)
    assert np.array_equal(obs_v[1], obs_s)
    act = np.full((2, 12), 0.3)
    for _ in range(20):
        ov, rv, *_ = envs.step(act)
        os_, rs, *_ = single.step(act[1])
        assert np.array_equal(ov[1], os_) and rv[1] == rs


def test_snapshot_restore_exact_and_pickles():
    env = gym.make("quadgain/Track-v0")
    env.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(30):
        env.step(rng.uniform(-1, 1, 12))
    snap = pickle.loads(pickle.dumps(env.unwrapped.snapshot()))
    assert len(snap) < 64 * 1024, f"snapshot is {len(snap)} bytes"
    actions = rng.uniform(-1, 1, size=(40, 12))
    first = [env.step(a) for a in actions]
    env.unwrapped.restore(snap)
    second = [env.step(a) for a in actions]
    assert data_equivalence(first, second, exact=True)
    other = gym.make("quadgain/Track-v0")
    other.reset(seed=99)
    other.unwrapped.restore(snap)
    third = [other.step(a) for a in actions]
    assert data_equivalence(first, third, exact=True)


def test_nan_action_names_index():
    env = gym.make("quadgain/Track-v0")
    env.reset(seed=0)
    a = np.zeros(12)
    a[7] = np.nan
    with pytest.raises(ValueError, match=r"action\[7\]"):
        env.step(a)
    with pytest.raises(quadgain.InvalidActionError):
        env.step(np.full(12, np.inf))


def test_out_of_range_actions_are_clipped():
    a = gym.make("quadgain/Track-v0")
    b = gym.make("quadgain/Track-v0")
    a.reset(seed=2)
    b.reset(seed=2)
    for _ in range(10):
        ra = a.step(np.full(12, 5.0))
        rb = b.step(np.full(12, 1.0))
        assert data_equivalence(ra, rb, exact=True)


def test_bad_shapes_and_names():
    env = gym.make("quadgain/Track-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape"):
        env.step(np.zeros(11))
    with pytest.raises(TypeError, match="not_a_kwarg"):
        gym.make("quadgain/Track-v0", not_a_kwarg=1)
    with pytest.raises(ValueError, match="Nowhere_01"):
        gym.make("quadgain/Track-v0", scenario="Nowhere_01")
    with pytest.raises(ValueError, match="pid-only"):
        gym.make("quadgain/Track-v0", controller="pid-only")
    with pytest.raises(ValueError, match="perturbation"):
        gym.make("quadgain/Track-v0", perturbation=0.9)
    with pytest.raises(ValueError, match="bogus"):
        env.reset(seed=0, options={"bogus": 1})
    with pytest.raises(ValueError, match="error_scale_m"):
        gym.make("quadgain/Track-v0", reward={"error_scale_m": -1.0})
    with pytest.raises(quadgain.SnapshotError):
        env.unwrapped.restore(b"not a snapshot")


def test_step_after_end_is_an_error_until_reset():
    env = quadgain.env.QuadgainEnv(scenario="step")
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(12))
        done = term or trunc
    with pytest.raises(quadgain.EpisodeFinishedError):
        env.step(np.zeros(12))
    env.reset(seed=0)
    env.step(np.zeros(12))


def test_reset_options_pin_randomisation():
    env = quadgain.env.QuadgainEnv(scenarios=["V1_02_medium", "V2_02_medium"], perturbation=0.25, wind_scale=(0.5, 2.0))
    seen = {env.reset(seed=s)[1]["scenario"] for s in range(8)}
    assert seen == {"V1_02_medium", "V2_02_medium"}
    _, info = env.reset(seed=0, options={"scenario": "V2_02_medium", "wind_scale": 0.0})
    assert info["scenario"] == "V2_02_medium"


def test_module_prefix_make_without_import():
    code = "import gymnasium as gym; e = gym.make('quadgain:quadgain/Track-v0'); print(e.reset(seed=0)[0].shape)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "(16, 20)" in out


def test_render_rgb_array():
    env = gym.make("quadgain/Track-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(12))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0
    env.close()
