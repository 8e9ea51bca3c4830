"""The pure-Rust regulator binding (``quadgain.load_regulator``): parity with PyTorch on windows
recorded from flights and on random windows, batching, and bad input."""

from __future__ import annotations

import pathlib
import shutil

import numpy as np
import pytest
import quadgain
import torch
from quadgain import RegulatorError, load_regulator
from quadgain.env import QuadgainEnv

from training.export import load, random_windows

ROOT = pathlib.Path(__file__).resolve().parent.parent
FIXTURES = ROOT / "rust" / "nn" / "tests" / "fixtures"
MANIFEST = FIXTURES / "model.json"
#: The parity bound of DESIGN.md section 8 (Rust forward pass vs PyTorch, on alpha).
TOL = 1e-5


@pytest.fixture(scope="module")
def torch_model() -> torch.nn.Module:
    """The committed Table-2 fixture model, in PyTorch."""
    torch.set_num_threads(1)
    return load(FIXTURES, "model")


@pytest.fixture(scope="module")
def rust_regulator() -> quadgain.RustRegulator:
    """The same export, in Rust."""
    return load_regulator(MANIFEST)


def torch_alpha(model: torch.nn.Module, obs: np.ndarray) -> np.ndarray:
    """PyTorch's alpha for one ``(W, 20)`` window, as float64."""
    with torch.no_grad():
        return model(torch.from_numpy(np.ascontiguousarray(obs))[None])[0].double().numpy()


@pytest.fixture(scope="module")
def flight_windows(torch_model: torch.nn.Module) -> np.ndarray:
    """Observation windows of hybrid flights regulated by the PyTorch model each step.

    Two scenarios (the EuRoC vortex room and the urban canyon), flown to their end or crash.
    """
    windows = []
    for scenario, seed in (("V1_02_medium", 7), ("urban_canyon", 8)):
        env = QuadgainEnv(scenario=scenario, controller="hybrid")
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            windows.append(obs)
            obs, _, terminated, truncated, _ = env.step(torch_alpha(torch_model, obs))
            done = terminated or truncated
        env.close()
    return np.stack(windows)


def test_parity_on_flight_windows(torch_model, rust_regulator, flight_windows) -> None:
    """Rust matches PyTorch to 1e-5 on every window the closed loop produced."""
    assert flight_windows.shape[0] >= 1000, flight_windows.shape
    assert flight_windows.dtype == np.float32
    # the windows are not trivial: features move, and the window fills up over the flight
    assert np.abs(flight_windows[-1]).max() > 0.1
    with torch.no_grad():
        want = torch_model(torch.from_numpy(flight_windows)).double().numpy()
    single = np.stack([rust_regulator(w) for w in flight_windows])
    batch = rust_regulator(flight_windows)
    assert single.dtype == np.float64 and single.shape == (len(flight_windows), 12)
    assert batch.shape == single.shape
    diff = np.abs(single - want).max()
    print(f"flight windows: {len(flight_windows)}, max |rust - torch| = {diff:.3e}")
    assert diff <= TOL
    assert np.abs(batch - want).max() <= TOL
    assert np.abs(batch - single).max() <= 1e-6


def test_parity_on_random_windows(torch_model, rust_regulator) -> None:
    """Rust matches PyTorch to 1e-5 on 2048 random windows around the normalisation."""
    x = random_windows(torch_model.cfg, 2048, torch_model.input_mean, torch_model.input_std, seed=41)
    with torch.no_grad():
        want = torch_model(x).double().numpy()
    got = rust_regulator(x.numpy())
    diff = np.abs(got - want).max()
    print(f"random windows: 2048, max |rust - torch| = {diff:.3e}")
    assert diff <= TOL
    one = np.stack([rust_regulator(w) for w in x.numpy()[:64]])
    assert np.abs(one - got[:64]).max() <= 1e-6


def test_properties_and_layouts(rust_regulator) -> None:
    """Window, names and paths; a Fortran-order or strided window gives the same alpha."""
    assert rust_regulator.window == 16 and rust_regulator.features == 20
    assert rust_regulator.output_names[0] == "kp_roll" and len(rust_regulator.output_names) == 12
    assert rust_regulator.manifest_path.endswith("model.json")
    assert rust_regulator.weights_path.endswith("model.safetensors")
    same = load_regulator(FIXTURES / "model.safetensors")
    rng = np.random.default_rng(3)
    w = rng.normal(size=(16, 20)).astype(np.float32)
    a = rust_regulator(w)
    assert np.all(np.abs(a) < 1.0)
    assert np.array_equal(same(w), a)
    assert np.array_equal(rust_regulator(np.asfortranarray(w)), a)
    wide = np.zeros((16, 40), dtype=np.float32)
    wide[:, ::2] = w
    assert np.array_equal(rust_regulator(wide[:, ::2]), a)
    assert "window=16" in repr(rust_regulator)


@pytest.mark.parametrize(
    ("obs", "match"),
    [
        (np.zeros((16, 19), dtype=np.float32), r"shape \(16, 19\)"),
        (np.zeros((8, 20), dtype=np.float32), r"shape \(8, 20\)"),
        (np.zeros((320,), dtype=np.float32), r"shape \(320,\)"),
        (np.zeros((0, 16, 20), dtype=np.float32), r"shape \(0, 16, 20\)"),
        (np.zeros((2, 2, 16, 20), dtype=np.float32), r"shape \(2, 2, 16, 20\)"),
        (np.zeros((16, 20), dtype=np.float64), r"dtype float64 and shape \(16, 20\)"),
        ([[0.0] * 20] * 16, "not a numpy array"),
    ],
    ids=["features", "window", "flat", "empty-batch", "4d", "float64", "list"],
)
def test_bad_input_names_the_shape(rust_regulator, obs, match) -> None:
    """Wrong shapes and dtypes raise RegulatorError (a ValueError) naming them."""
    with pytest.raises(RegulatorError, match=match):
        rust_regulator(obs)
    with pytest.raises(ValueError):
        rust_regulator(obs)


def test_non_finite_input_names_step_and_feature(rust_regulator) -> None:
    """NaN or infinity raises RegulatorError naming its step and feature, single and batched."""
    w = np.zeros((16, 20), dtype=np.float32)
    w[3, 7] = np.nan
    with pytest.raises(RegulatorError, match=r"step 3, feature 7"):
        rust_regulator(w)
    batch = np.zeros((4, 16, 20), dtype=np.float32)
    batch[2, 15, 0] = np.inf
    with pytest.raises(RegulatorError, match=r"step 15, feature 0"):
        rust_regulator(batch)
    # the regulator still works after an error
    assert rust_regulator(np.zeros((16, 20), dtype=np.float32)).shape == (12,)


def test_bad_exports(tmp_path: pathlib.Path) -> None:
    """A missing file, a tampered weights file and a bad manifest field raise RegulatorError."""
    with pytest.raises(RegulatorError, match="cannot read"):
        load_regulator(tmp_path / "absent.json")
    for name in ("model.json", "model.safetensors"):
        shutil.copy(FIXTURES / name, tmp_path / name)
    data = bytearray((tmp_path / "model.safetensors").read_bytes())
    data[-1] ^= 1
    (tmp_path / "model.safetensors").write_bytes(bytes(data))
    with pytest.raises(RegulatorError, match="sha256"):
        load_regulator(tmp_path / "model.json")
    manifest = (FIXTURES / "model.json").read_text().replace('"heads": 4', '"heads": 5', 1)
    (tmp_path / "model.json").write_text(manifest)
    with pytest.raises(RegulatorError, match="heads"):
        load_regulator(tmp_path / "model.json")
