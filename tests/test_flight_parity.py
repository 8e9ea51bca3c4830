"""Flight parity: the ``quadgain`` binary flying the Rust regulator and the Python env flying the
same network in PyTorch trace the same trajectory.

Both sides build their loop with ``quadgain_control::config_with`` and seed the flight
with the same master seed, so the only difference is where ``alpha`` comes from: the Rust forward
pass in the binary, PyTorch here (they agree to about 1e-6 on alpha).
"""

from __future__ import annotations

import csv
import os
import pathlib
import subprocess

import numpy as np
import pytest
import torch
from quadgain.env import QuadgainEnv

from training.export import load

ROOT = pathlib.Path(__file__).resolve().parent.parent
FIXTURES = ROOT / "rust" / "nn" / "tests" / "fixtures"
SCENARIO = "V1_02_medium"
SEED = 5
#: Largest allowed distance between the two trajectories, m, at any period.
TOL_M = 1e-4


def rust_flight(binary: pathlib.Path, tmp_path: pathlib.Path) -> tuple[np.ndarray, np.ndarray]:
    """Fly the binary; return the logged times ``(T,)`` and true positions ``(T, 3)``."""
    log = tmp_path / "flight.csv"
    cmd = [
        str(binary), "fly", "--controller", "hybrid", "--regulator", str(FIXTURES / "model.json"),
        "--scenario", SCENARIO, "--seed", str(SEED), "--log", str(log), "--json",
    ]
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True,
                   env={**os.environ, "NO_COLOR": "1"})
    with log.open(newline="") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t"]) for r in rows])
    p = np.array([[float(r["p_x"]), float(r["p_y"]), float(r["p_z"])] for r in rows])
    return t, p


def python_flight() -> tuple[np.ndarray, np.ndarray, bool]:
    """Fly the env with PyTorch's alpha each step; return times, positions and whether it crashed."""
    torch.set_num_threads(1)
    model = load(FIXTURES, "model")
    env = QuadgainEnv(scenario=SCENARIO, controller="hybrid")
    env.reset(seed=0)  # Gymnasium's order (step before reset is refused); then pin the CLI's seed
    obs = env._core.reset(SEED, None)
    times, positions = [], []
    terminated = truncated = False
    while not (terminated or truncated):
        with torch.no_grad():
            alpha = model(torch.from_numpy(obs)[None])[0].double().numpy()
        obs, _, terminated, truncated, info = env.step(alpha)
        times.append(info["t"])
        positions.append(info["position"])
    env.close()
    return np.array(times), np.array(positions), terminated


def test_binary_and_env_fly_the_same_trajectory(quadgain_binary: pathlib.Path, tmp_path: pathlib.Path) -> None:
    """Same scenario, seed and network: positions agree within 1e-4 m over the whole flight."""
    t_rust, p_rust = rust_flight(quadgain_binary, tmp_path)
    t_py, p_py, crashed = python_flight()
    assert not crashed, "the fixture-regulated flight crashed; pick another seed"
    assert len(t_rust) == len(t_py) > 1000, (len(t_rust), len(t_py))
    np.testing.assert_allclose(t_rust, t_py, rtol=0, atol=1e-9)
    err = np.linalg.norm(p_rust - p_py, axis=1)
    worst = int(np.argmax(err))
    print(f"{len(err)} periods, max |p_rust - p_py| = {err.max():.3e} m at t = {t_py[worst]:.2f} s, "
          f"mean {err.mean():.3e} m")
    assert err.max() <= TOL_M, f"max {err.max():.3e} m at t = {t_py[worst]:.2f} s"
