"""stable-baselines3 trains on the Rust batch directly."""

from __future__ import annotations

import numpy as np

from quadgain.sb3 import QuadgainVecEnv


def test_sb3_vecenv_conventions():
    venv = QuadgainVecEnv(num_envs=2, scenario="step", max_episode_steps=5)
    venv.seed(3)
    obs = venv.reset()
    assert obs.shape == (2, 16, 20)
    for k in range(5):
        venv.step_async(np.zeros((2, 12), dtype=np.float32))
        obs, rew, dones, infos = venv.step_wait()
    assert dones.all(), "max_episode_steps=5 ends both episodes at step 5"
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == (16, 20)
    assert not np.array_equal(obs[0], infos[0]["terminal_observation"]), "obs is the new episode's first"


def test_short_ppo_run():
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    venv = QuadgainVecEnv(num_envs=2, scenario="V1_02_medium", max_episode_steps=64, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=128)
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (2, 12)
