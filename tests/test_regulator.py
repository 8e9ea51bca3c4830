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


def test_output_bounds_clamp_alpha_after_the_tanh(tmp_path: pathlib.Path, torch_model: torch.nn.Module,
                                                  rust_regulator: quadgain.RustRegulator) -> None:
    """A bounded copy of an export (``training.export.with_output_bounds``) flies the clamp of
    the network's alpha; the source export is left as it was."""
    from training.export import with_output_bounds

    lo = [0.0, 0.0] + [-1.0] * 10
    hi = [1.0] * 8 + [0.01] + [1.0] * 3
    before = MANIFEST.read_bytes()
    manifest = with_output_bounds(FIXTURES, tmp_path / "bounded", {"lo": lo, "hi": hi, "why": "test"})
    assert MANIFEST.read_bytes() == before, "the source export is untouched"
    bounded = load_regulator(manifest)
    windows = random_windows(torch_model.cfg, 256, torch_model.input_mean, torch_model.input_std, seed=3).numpy()
    raw, got = rust_regulator(windows), bounded(windows)
    # the bounds act in f32, as the forward pass computes
    lo, hi = (np.array(b, dtype=np.float32).astype(np.float64) for b in (lo, hi))
    np.testing.assert_array_equal(got, np.clip(raw, lo, hi))
    assert (raw[:, :2] < 0).any() and (got[:, :2] >= 0).all(), "the floor binds on some windows"
    # one window at a time (the single-window forward pass) clamps the same way
    for w in windows[:8]:
        np.testing.assert_array_equal(bounded(w), np.clip(rust_regulator(w), lo, hi))
    with pytest.raises(ValueError, match="own folder"):
        with_output_bounds(FIXTURES, FIXTURES, {"lo": lo, "hi": hi})


@pytest.mark.parametrize(("bounds", "match"), [
    ([0.0] * 12, "must be an object"),
    ({"lo": [0.0] * 11, "hi": [1.0] * 12}, r"output_bounds.lo must be a list of 12"),
    ({"lo": [-1.0] * 12, "hi": [1.0] * 11 + [1.5]}, r"output_bounds.hi\[11\]"),
    ({"lo": [-1.0] * 3 + [0.5] + [-1.0] * 8, "hi": [1.0] * 3 + [0.2] + [1.0] * 8}, r"lo\[3\] = 0.5 > .*kp_thrust"),
])
def test_bad_output_bounds_are_named(tmp_path: pathlib.Path, bounds, match) -> None:
    from training.export import with_output_bounds

    with pytest.raises(ValueError, match=match):
        with_output_bounds(FIXTURES, tmp_path / "b", bounds)


def test_rust_refuses_bad_bounds_in_a_manifest(tmp_path: pathlib.Path) -> None:
    import json

    m = json.loads(MANIFEST.read_text())
    m["output_bounds"] = {"lo": [-1.0] * 12, "hi": [1.0] * 5 + [2.0] + [1.0] * 6}
    shutil.copy(FIXTURES / "model.safetensors", tmp_path / "model.safetensors")
    (tmp_path / "model.json").write_text(json.dumps(m))
    with pytest.raises(RegulatorError, match=r"output_bounds.hi\[5\]"):
        load_regulator(tmp_path / "model.json")
