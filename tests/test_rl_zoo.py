"""The stock RL Zoo trains the regulator from the project's hyper-parameter file, as a new user
runs it, and its saved model exports for the Rust forward pass.

``python -m rl_zoo3.train --algo ppo --env quadgain/Track-v0 --gym-packages quadgain -conf
training/hyperparams/ppo.yml`` (a tiny budget through the Zoo's own ``-params`` / ``-n``
overrides), then ``quadgain-export --sb3 <the Zoo's zip>``: the export equals the Zoo policy's
deterministic action within the documented parity bound. Skipped where rl_zoo3 is not
installed: it is not a project dependency (``pip install 'quadgain[zoo]'``; pyproject.toml says
why), so ``make test`` skips it; training/README.md records a run.
"""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip(
    "rl_zoo3",
    reason="rl_zoo3 is not installed (optional, not in `make install`: pip install 'quadgain[zoo]')",
)
torch = pytest.importorskip("torch")

import quadgain  # noqa: E402
from conftest import closed_loop_windows  # noqa: E402
from quadgain.env import QuadgainEnv  # noqa: E402

from training.cli import export as export_cli  # noqa: E402
from training.rl.policies import GainTransformerPolicy  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
ENV_ID = "quadgain/Track-v0"
#: max |Rust - PyTorch| of alpha (training/README.md: parity within 1e-5)
PARITY_TOL = 1e-5

pytestmark = pytest.mark.timeout(300)


def test_stock_zoo_trains_from_the_hyperparameter_file_and_exports(tmp_path: pathlib.Path) -> None:
    """The Zoo reads ppo.yml's entry as it is (policy, kwargs); its zip flies in Rust."""
    from stable_baselines3 import PPO

    logs = tmp_path / "logs"
    cmd = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID, "--gym-packages", "quadgain",
        "-conf", str(ROOT / "training" / "hyperparams" / "ppo.yml"), "-f", str(logs), "--seed", "0",
        "--num-threads", "1", "-n", "128", "--eval-freq", "64", "--eval-episodes", "1",
        "--eval-env-kwargs", "distribution:'validation'", "max_episode_steps:32",
        "-params", "n_envs:2", "n_steps:32", "batch_size:32", "n_epochs:1",
        "env_kwargs:dict(distribution='train', max_episode_steps=32)",
    ]
    # cwd: the checkout, so that the policy's import path resolves with or without installing
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=240,
                         env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    run = logs / "ppo" / "quadgain-Track-v0_1"
    saved = run / "quadgain-Track-v0.zip"
    assert saved.is_file() and (run / "best_model.zip").is_file() and (run / "evaluations.npz").is_file()

    model = PPO.load(saved, device="cpu")
    assert isinstance(model.policy, GainTransformerPolicy), "the file's policy, by its import path"
    # the file's entry (gamma 0.98, not the Zoo's 0.99) under the command line's overrides
    assert (model.gamma, model.n_steps, model.n_envs) == (0.98, 32, 2)
    assert model.num_timesteps >= 128

    assert export_cli.main(["--sb3", str(saved), "--out", str(tmp_path / "regulator")]) == 0
    regulator = quadgain.load_regulator(tmp_path / "regulator")
    env = QuadgainEnv(distribution="validation")
    batch = closed_loop_windows(env, regulator)
    env.close()
    action, _ = model.predict(batch, deterministic=True)
    with torch.no_grad():
        actor = model.policy.gain_transformer(torch.from_numpy(batch)).numpy()
    assert np.array_equal(action, actor), "the Zoo policy's deterministic action is the GainTransformer"
    assert np.max(np.abs(regulator(batch) - actor)) <= PARITY_TOL
    assert np.max(np.abs(actor)) > 0
