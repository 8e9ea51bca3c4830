"""Export format of the regulator network: round trip, manifest, and parity with Rust."""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import stat

import numpy as np
import pytest
import torch
from quadgain import load_regulator
from safetensors.torch import load_file

from training.export import (
    FORMAT_VERSION,
    export,
    load,
    random_windows,
    randomize_all,
    tensor_names,
)
from training.model import OUTPUT_NAMES, ModelConfig, build_model

ROOT = pathlib.Path(__file__).resolve().parent.parent
FIXTURES = ROOT / "rust" / "nn" / "tests" / "fixtures"
#: Table 2 and a small post-norm GELU variant (the layouts the Rust fixtures cover)
CONFIGS = [ModelConfig(), ModelConfig(window=8, d_model=32, heads=2, layers=2, ffn=64, activation="gelu",
                                      norm_first=False)]
CONFIG_IDS = ["table2", "postnorm-gelu"]


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    """Keep torch at one thread on the shared machines."""
    torch.set_num_threads(1)


def _model(cfg: ModelConfig | None = None, seed: int = 3) -> torch.nn.Module:
    """A model with non-trivial biases, LayerNorms and normalisation."""
    gen = torch.Generator().manual_seed(seed)
    features = (cfg or ModelConfig()).features
    mean = torch.randn(features, generator=gen)
    std = 0.5 + torch.rand(features, generator=gen)
    return randomize_all(build_model(cfg, seed=seed, mean=mean, std=std), seed=seed + 1)


@pytest.mark.parametrize("cfg", CONFIGS, ids=CONFIG_IDS)
def test_round_trip_is_exact(tmp_path: pathlib.Path, cfg: ModelConfig) -> None:
    """Every tensor and the outputs come back bit-identical."""
    model = _model(cfg)
    export(model, tmp_path, "m")
    back = load(tmp_path, "m")
    assert back.cfg == model.cfg
    sd, sd_back = model.state_dict(), back.state_dict()
    assert sd.keys() == sd_back.keys()
    for key in sd:
        assert torch.equal(sd[key], sd_back[key]), key
    x = random_windows(cfg, 32, model.input_mean, model.input_std, seed=9)
    with torch.no_grad():
        assert torch.equal(model(x), back(x))


def test_manifest_contents(tmp_path: pathlib.Path) -> None:
    """The manifest lists the architecture, normalisation, outputs, tensors and checksum."""
    model = _model()
    weights, manifest_path = export(model, tmp_path / "out")
    m = json.loads(manifest_path.read_text())
    assert m["format"] == "quadgain-gain-transformer"
    assert m["format_version"] == FORMAT_VERSION
    arch = m["architecture"]
    assert (arch["window"], arch["d_model"], arch["heads"], arch["d_k"], arch["layers"],
            arch["ffn"], arch["features"], arch["outputs"]) == (16, 64, 4, 16, 3, 256, 20, 12)
    assert arch["activation"] == "relu" and arch["norm_first"] is True
    assert arch["layer_norm_eps"] == 1e-5 and arch["positional_encoding"] == "learned"
    assert m["window"] == 16
    assert m["outputs"] == list(OUTPUT_NAMES) and m["outputs"][0] == "kp_roll"
    assert torch.equal(torch.tensor(m["normalization"]["mean"]), model.input_mean)
    assert torch.equal(torch.tensor(m["normalization"]["std"]), model.input_std)
    assert m["sha256"] == hashlib.sha256(weights.read_bytes()).hexdigest()
    assert m["weights_file"] == weights.name
    stored = load_file(str(weights))
    assert [t["name"] for t in m["tensors"]] == tensor_names(model.cfg)
    assert set(stored) == set(tensor_names(model.cfg))
    for t in m["tensors"]:
        assert t["dtype"] == "F32"
        assert list(stored[t["name"]].shape) == t["shape"], t["name"]
        assert stored[t["name"]].dtype == torch.float32
    assert "input_mean" not in stored


def test_export_files_are_world_readable_and_atomic(tmp_path: pathlib.Path) -> None:
    """Both files get 0o666 less the umask (0o644 under umask 022), not 0o600; no temp left."""
    old = os.umask(0o022)
    try:
        weights, manifest = export(_model(), tmp_path / "out")
    finally:
        os.umask(old)
    assert stat.S_IMODE(weights.stat().st_mode) == 0o644
    assert stat.S_IMODE(manifest.stat().st_mode) == 0o644
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["model.json", "model.safetensors"]
    old = os.umask(0o077)
    try:
        weights, _ = export(_model(), tmp_path / "private")
    finally:
        os.umask(old)
    assert stat.S_IMODE(weights.stat().st_mode) == 0o600, "a stricter umask is respected"


def test_load_rejects_tampered_weights(tmp_path: pathlib.Path) -> None:
    """A changed weights file fails the checksum."""
    weights, _ = export(_model(), tmp_path)
    data = bytearray(weights.read_bytes())
    data[-1] ^= 1
    weights.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="sha256"):
        load(tmp_path)


#: The documented parity bound (DESIGN.md section 8, training/README.md): the fixture's outputs
#: were computed on one machine and are compared on another (AVX2 AMD vs AVX-512 Intel differ in
#: PyTorch's summation order by ~1e-6), so the bound is the documented one, not one CPU's rounding.
PARITY_TOL = 1e-5


def test_committed_fixture_matches_torch() -> None:
    """The committed Rust fixture's outputs are what PyTorch computes for its model."""
    for name, parity in (("model", "parity"), ("alt", "alt_parity")):
        model = load(FIXTURES, name)
        data = load_file(str(FIXTURES / f"{parity}.safetensors"))
        with torch.no_grad():
            got = model(data["inputs"])
        assert torch.allclose(got, data["outputs"], atol=PARITY_TOL, rtol=0), name
    assert load_file(str(FIXTURES / "parity.safetensors"))["inputs"].shape[0] >= 1000


@pytest.mark.parametrize("cfg", CONFIGS, ids=CONFIG_IDS)
def test_rust_matches_torch_on_fresh_windows(tmp_path: pathlib.Path, cfg: ModelConfig) -> None:
    """A fresh export read by the Rust forward pass matches PyTorch to 1e-5, batched or not.

    The export is written here (every bias, LayerNorm and the normalisation random) and read by
    ``quadgain.load_regulator``, the ``quadgain-nn`` forward pass of the built extension: the
    committed fixtures of ``cargo test -p quadgain-nn`` cannot catch a writer that drifted from
    the reader. (This used to ``cargo run --release --example nn_bench``, a release build of
    ``quadgain-nn`` and its dev-dependencies inside pytest; ``benchmarks/run.py nn`` still runs
    that example and reports its parity.)
    """
    model = _model(cfg, seed=21)
    export(model, tmp_path)
    x = random_windows(model.cfg, 300, model.input_mean, model.input_std, seed=22)
    with torch.no_grad():
        want = model(x).double().numpy()
    regulator = load_regulator(tmp_path)
    assert (regulator.window, regulator.features) == (cfg.window, cfg.features)
    batch = regulator(x.numpy())
    single = np.stack([regulator(w) for w in x.numpy()])
    assert batch.shape == single.shape == (300, 12)
    assert np.abs(batch - want).max() <= PARITY_TOL
    assert np.abs(single - want).max() <= PARITY_TOL
    assert np.abs(batch - single).max() <= 1e-6
