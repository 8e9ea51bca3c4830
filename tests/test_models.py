"""The small networks of issue 19 (an MLP over the flattened window, a GRU) beside Table 2's:
shapes, seeded determinism, their export format, imitation with them, the Python-loop flight
of pinned distribution episodes, and the comparison / learning-curve command on a tiny set.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from quadgain import _core  # noqa: E402

from training import export_small, fly  # noqa: E402
from training.cli import compare as compare_cli  # noqa: E402
from training.data import dataset, labels  # noqa: E402
from training.model import ARCHITECTURES, SmallConfig, WindowGRU, WindowMLP, build_network  # noqa: E402

TINY_SETTINGS = {"population": 4, "iterations": 2, "elite": 2, "futures": 2, "horizon": 4}


@pytest.mark.parametrize("kind", ARCHITECTURES)
def test_shapes_and_seeded_determinism(kind: str) -> None:
    """(B, W, 20) -> (B, 12) in (-1, 1); the same seed gives the same weights, another seed others."""
    x = torch.randn(7, 16, 20, generator=torch.Generator().manual_seed(1))
    a, b, c = (build_network(kind, 16, seed=s) for s in (3, 3, 4))
    ya = a(x)
    assert ya.shape == (7, 12) and bool(torch.all(ya.abs() < 1))
    assert all(torch.equal(p, q) for p, q in zip(a.state_dict().values(), b.state_dict().values()))
    assert torch.equal(ya, b(x)) and not torch.equal(ya, c(x))
    with pytest.raises(ValueError, match="expected"):
        a(torch.zeros(2, 15, 20))


def test_small_config_is_validated() -> None:
    with pytest.raises(ValueError, match="kind"):
        SmallConfig(kind="lstm")
    with pytest.raises(ValueError, match="one width"):
        SmallConfig(kind="gru", hidden=(32, 64))
    with pytest.raises(ValueError, match="positive"):
        SmallConfig(hidden=(0,))
    m = build_network("mlp", 8, small=SmallConfig(kind="mlp", window=8, hidden=(32,)))
    assert isinstance(m, WindowMLP) and m.fcs[0].weight.shape == (32, 8 * 20)
    g = build_network("gru", 16)
    assert isinstance(g, WindowGRU) and g.gru.hidden_size == 64


@pytest.mark.parametrize("kind", ["mlp", "gru"])
def test_export_round_trip(kind: str, tmp_path) -> None:
    """The small format: bit-identical reload, the manifest's tensor list and checksum."""
    model = build_network(kind, 16, seed=2, mean=torch.linspace(-1, 1, 20), std=torch.linspace(0.5, 2, 20))
    w, m = export_small.export_any(model, tmp_path)
    manifest = json.loads(m.read_text())
    assert manifest["format"] == "quadgain-small-regulator" and manifest["architecture"]["kind"] == kind
    assert [t["name"] for t in manifest["tensors"]] == export_small.tensor_names(model.cfg)
    back = export_small.load_any(tmp_path)
    x = torch.randn(5, 16, 20)
    assert torch.equal(back(x), model(x))
    w.write_bytes(w.read_bytes()[:-1] + b"\0")
    with pytest.raises(ValueError, match="sha256"):
        export_small.load(tmp_path)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """Labels of 6 training and 2 validation episodes of 1.5 s (a cheap oracle)."""
    root = tmp_path_factory.mktemp("tiny")
    spec = json.loads(_core.default_distribution())
    spec["duration_s"] = 1.5
    train = labels.generate("train", list(range(6)), distribution=spec, settings=TINY_SETTINGS, progress=False)
    val = labels.generate("validation", list(range(2)), distribution=spec, settings=TINY_SETTINGS, progress=False)
    return {"train": dataset.save(root / "train.npz", train), "val": dataset.save(root / "val.npz", val), "spec": spec}


def test_python_loop_flies_the_pinned_episodes(tiny) -> None:
    """alpha = 0 in the Python loop flies the same episodes as Rust: the same path, crashes and
    number of periods, and RMSEs within 10 % (the loop samples the error once per period,
    Rust's figure is its own; ratios are compared within one method)."""
    spec, eps = tiny["spec"], [0, 1, 2]
    r = _core.oracle_episodes(json.dumps(spec), "validation", eps, _core.default_oracle_settings(), 1, "zero", None, False)
    z = fly.fly(fly.zero_policy, "validation", eps, spec)
    assert z["scenario"] == list(r["ep_scenario"])
    assert list(z["crashed"]) == [bool(c) for c in r["ep_crashed"]]
    np.testing.assert_allclose(z["rmse_m"], np.asarray(r["ep_rmse_m"]), rtol=0.1)
    again = fly.fly(fly.zero_policy, "validation", eps, spec)
    assert np.array_equal(again["rmse_m"], z["rmse_m"]), "seeded: the same episodes fly bit-identically"
    with pytest.raises(ValueError, match="past"):
        fly.pinned_spec(spec, "validation", 10**9)


def test_compare_command_on_a_tiny_dataset(tiny, tmp_path) -> None:
    """The learning-curve / model-comparison command: 2 models x 2 sizes x 1 seed, rows and
    a summary per (model, size), the transformer also flown in Rust; a rerun keeps the runs."""
    out = tmp_path / "grid"
    argv = ["--train", str(tiny["train"]), "--val", str(tiny["val"]), "--out", str(out), "--models", "transformer,mlp",
            "--sizes", "3,6", "--seeds", "0", "--epochs", "2", "--val-episodes", "0:2", "--threads", "1", "--length", "3"]
    assert compare_cli.main(argv) == 0
    doc = json.loads((out / "results.json").read_text())
    rows = {(r["model"], r["train_episodes"]): r for r in doc["rows"]}
    assert set(rows) == {("transformer", 3), ("transformer", 6), ("mlp", 3), ("mlp", 6)}
    assert rows[("mlp", 3)]["labels"] < rows[("mlp", 6)]["labels"], "nested subsets: 3 episodes are fewer labels"
    for r in rows.values():
        assert np.isfinite(r["mean_ratio"]) and np.isfinite(r["val_loss"]) and r["crashes"] >= 0
    assert "rust_mean_ratio" in rows[("transformer", 6)] and "rust_mean_ratio" not in rows[("mlp", 6)]
    # the Python loop and the Rust evaluation fly the same episodes at the same length
    t = rows[("transformer", 6)]
    assert abs(t["rust_mean_ratio"] - t["mean_ratio"]) < 1e-6, t
    assert len(doc["summary"]) == 4 and (out / "results.csv").is_file()
    mtime = (out / "mlp_n3_s0" / "model.safetensors").stat().st_mtime_ns
    assert compare_cli.main(argv) == 0
    assert (out / "mlp_n3_s0" / "model.safetensors").stat().st_mtime_ns == mtime, "a rerun keeps the runs done"


def test_imitation_targets_lie_in_the_certified_box(tiny, tmp_path) -> None:
    """With box_targets imitation fits the oracle's alpha projected into the certified box (what
    flies; the raw labels are not projected); what any network outputs is projected in flight
    (the env's info["alpha"] is the applied alpha)."""
    from quadgain.env import QuadgainEnv

    from training import imitate

    env = QuadgainEnv(distribution={"split": "train", "spec": tiny["spec"]})
    lo, hi = env.alpha_bounds()
    assert np.array_equal(imitate.certified_box(tiny["spec"])[0], lo)
    assert np.all(lo <= 0) and np.all(hi >= 0) and np.any(hi - lo < 2), "a box inside [-1, 1], holding 0"
    imitate.run(imitate.ImitationConfig(train=tiny["train"], val=tiny["val"], out=tmp_path, epochs=1, model="mlp",
                                        box_targets=True, progress=False))
    targets = json.loads((tmp_path / "imitation.json").read_text())["targets"]
    raw = dataset.load(tiny["train"])["alpha_star"]
    outside = int(np.any((raw < lo) | (raw > hi), axis=1).sum())
    assert targets["box_targets"] and targets["labels_projected"]["train"] == outside
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.ones(12))
    np.testing.assert_array_equal(np.asarray(info["alpha"]), np.minimum(1.0, hi))


def test_small_models_refuse_dagger(tiny, tmp_path) -> None:
    from training import imitate

    with pytest.raises(ValueError, match="DAgger"):
        imitate.run(imitate.ImitationConfig(train=tiny["train"], out=tmp_path, model="mlp", dagger_rounds=1))
    with pytest.raises(dataset.DatasetError, match="episodes"):
        imitate.run(imitate.ImitationConfig(train=tiny["train"], out=tmp_path, model="mlp", train_episodes=99))


def test_imitation_trains_a_transformer_of_another_size(tiny, tmp_path) -> None:
    """``--transformer-size`` trains and exports that transformer (Rust reads it: the export's
    parity over sizes is tests/test_nn_export.py's); bad sizes fail by name, before any data."""
    from quadgain import load_regulator

    from training import imitate
    from training.model import parse_transformer_size

    imitate.run(imitate.ImitationConfig(train=tiny["train"], val=tiny["val"], out=tmp_path, epochs=1,
                                        transformer_size="32,2,4,64", progress=False))
    arch = json.loads((tmp_path / "model.json").read_text())["architecture"]
    assert (arch["d_model"], arch["layers"], arch["heads"], arch["ffn"]) == (32, 2, 4, 64)
    reg = load_regulator(tmp_path)
    alpha = reg(np.zeros((reg.window, reg.features), dtype=np.float32))
    assert alpha.shape == (12,) and np.all(np.abs(alpha) <= 1)
    assert parse_transformer_size("32,3,4,128").d_model == 32
    for bad, match in [("32,3,4", "four integers"), ("32,3,x,128", "four integers"), ("30,3,4,128", "divisible")]:
        with pytest.raises(ValueError, match=match):
            parse_transformer_size(bad)
    with pytest.raises(ValueError, match="transformer-size"):
        imitate.run(imitate.ImitationConfig(train=tiny["train"], out=tmp_path / "m", model="mlp",
                                            transformer_size="32,2,4,64"))


def test_make_regulator_refuses_a_bad_transformer_size(tmp_path, capsys) -> None:
    """``quadgain-make-regulator --transformer-size`` is checked before any stage runs."""
    from training.cli import make_regulator

    with pytest.raises(SystemExit) as e:
        make_regulator.main(["--quick", "--out", str(tmp_path / "run"), "--transformer-size", "32,3,5,128"])
    assert e.value.code == 2 and "--transformer-size" in capsys.readouterr().err
    assert not (tmp_path / "run").exists(), "nothing was written"
