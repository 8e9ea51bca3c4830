"""The nominal-flight share of RL training (training/rl/mixed.py): one VecEnv over two batches,
seeded by the single env's rule, nominal flight only on training paths."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from quadgain import _core  # noqa: E402
from quadgain.sb3 import QuadgainVecEnv  # noqa: E402

from training.rl.mixed import NOMINAL_TRAIN_KWARGS  # noqa: E402
from training.rl.train import make_venv  # noqa: E402


def test_nominal_share_flies_training_paths_with_the_seeding_rule() -> None:
    spec = json.loads(_core.default_distribution())
    train_euroc = {p["name"] for p in spec["train"]["paths"] if p["kind"] == "euroc"}
    held_out = {p["name"] for s in ("validation", "test") for p in spec[s]["paths"] if p["kind"] == "euroc"}
    assert set(NOMINAL_TRAIN_KWARGS["scenarios"]) <= train_euroc and not set(NOMINAL_TRAIN_KWARGS["scenarios"]) & held_out

    kw = {"distribution": "train", "max_episode_steps": 8}
    venv = make_venv(kw, 4, seed=10, nominal=1)
    obs = venv.reset()
    assert obs.shape == (4, 16, 20)
    # env 3 is a single nominal env seeded 10 + 3; envs 0-2 the training split seeded 10-12
    alone = QuadgainVecEnv(num_envs=1, seed=13, num_threads=1, max_episode_steps=8,
                           **{k: v for k, v in NOMINAL_TRAIN_KWARGS.items()})
    first = QuadgainVecEnv(num_envs=3, seed=10, num_threads=1, **kw)
    np.testing.assert_array_equal(obs[3:], alone.reset())
    np.testing.assert_array_equal(obs[:3], first.reset())
    a = np.zeros((4, 12), dtype=np.float32)
    for _ in range(10):  # past an episode end: the auto-reset of both parts
        venv.step_async(a)
        o, r, d, infos = venv.step_wait()
        alone.step_async(a[3:])
        o1, r1, d1, _ = alone.step_wait()
        np.testing.assert_array_equal(o[3:], o1)
        assert r[3] == r1[0] and d[3] == d1[0] and len(infos) == 4
    assert venv.get_attr("scenario_name", [3])[0] in NOMINAL_TRAIN_KWARGS["scenarios"]
    with pytest.raises(ValueError, match="nominal"):
        make_venv(kw, 2, seed=0, nominal=3)
