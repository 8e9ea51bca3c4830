"""Shared fixtures: one thread for torch, registered ids, the release binary."""

from __future__ import annotations

import pathlib
import shutil
import subprocess

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
BINARY = ROOT / "target" / "release" / "quadgain"

IDS = ["quadgain/Track-v0", "quadgain/Step-v0", "quadgain/UrbanCanyon-v0"]


@pytest.fixture(autouse=True, scope="session")
def _torch_threads():
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass


@pytest.fixture(scope="session")
def quadgain_binary() -> pathlib.Path:
    """The release ``quadgain`` binary, built (or brought up to date) with cargo.

    Skips only where cargo is not installed and no binary has been built (a Python-only
    install); ``make test`` always has both, so the tests that use it run in CI.
    """
    if shutil.which("cargo") is not None:
        subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "quadgain-deploy"], cwd=ROOT, check=True)
    elif not BINARY.exists():
        pytest.skip("cargo is not installed and target/release/quadgain has not been built")
    return BINARY


def closed_loop_windows(env, regulator, steps: int = 24, seed: int = 4) -> np.ndarray:
    """``(steps, W, 20)`` observation windows of one episode flown by ``regulator`` itself.

    Closed-loop windows (not zeros, not random noise) for the parity checks of a trained export
    against its PyTorch policy; the flight must neither crash nor end in ``steps``.
    """
    obs, _ = env.reset(seed=seed)
    windows = []
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(regulator(obs))
        windows.append(obs)
        assert not (terminated or truncated)
    return np.stack(windows)
