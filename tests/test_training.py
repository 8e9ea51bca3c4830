"""The training pipeline end to end on a tiny budget: labels, imitation + DAgger, export, Rust.

Also: ``--resume`` reproduces an uninterrupted run's losses exactly, and corrupted or
mismatched datasets and checkpoints raise named errors without overwriting anything.
"""

from __future__ import annotations

import json
import pathlib
import shutil

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import quadgain  # noqa: E402
from quadgain import _core  # noqa: E402

from training import export, imitate  # noqa: E402
from training.cli import imitate as imitate_cli  # noqa: E402
from training.cli import label as label_cli  # noqa: E402
from training.data import dataset, labels, report  # noqa: E402

#: a cheap oracle: the defaults' structure with a smaller search
TINY_SETTINGS = {"population": 4, "iterations": 2, "elite": 2, "futures": 2, "horizon": 4}


def tiny_spec(duration_s: float = 2.0) -> dict:
    """The default distribution with short episodes."""
    spec = json.loads(_core.default_distribution())
    spec["duration_s"] = duration_s
    return spec


@pytest.fixture(scope="module")
def datasets(tmp_path_factory) -> dict[str, pathlib.Path]:
    """A few hundred training labels and a validation set, written by the CLI's functions."""
    root = tmp_path_factory.mktemp("labels")
    spec = tiny_spec()
    train = labels.generate("train", list(range(30)), distribution=spec, settings=TINY_SETTINGS, progress=False)
    val = labels.generate("validation", list(range(6)), distribution=spec, settings=TINY_SETTINGS, progress=False)
    return {"train": dataset.save(root / "train.npz", train), "val": dataset.save(root / "val.npz", val)}


def imitate_args(datasets, out, *extra: str) -> list[str]:
    return ["--train", str(datasets["train"]), "--val", str(datasets["val"]), "--out", str(out),
            "--batch-size", "64", "--no-progress", "--threads", "2", *extra]


def test_dataset_contents(datasets):
    d = dataset.load(datasets["train"])
    n = len(d["alpha_star"])
    assert n >= 200, n
    assert d["windows"].shape == (n, 16, 20) and d["windows"].dtype == np.float32
    assert np.all(d["cost_star"] <= d["cost_zero"]), "alpha = 0 is always a candidate"
    assert np.all(np.abs(d["alpha_star"]) <= 1)
    meta = dataset.metadata(d)
    assert meta["oracle"]["population"] == 4 and meta["distribution"]["duration_s"] == 2.0
    assert set(d["seed"]) <= set(range(meta["distribution"]["train"]["seeds"][0], meta["distribution"]["train"]["seeds"][1]))
    rep = report.report(d, dataset.load(datasets["val"]))
    assert -1e9 < rep["ridge_probe"]["r2"] <= 1 and rep["labels"] == n


def test_labels_do_not_depend_on_threads():
    spec = json.dumps(tiny_spec(1.0))
    settings = json.dumps({**json.loads(_core.default_oracle_settings()), **TINY_SETTINGS})
    a = _core.oracle_episodes(spec, "train", [0, 1, 2], settings, 1)
    b = _core.oracle_episodes(spec, "train", [0, 1, 2], settings, 2)
    for key in ("windows", "alpha_star", "cost_star", "cost_zero", "ep_rmse_m"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_end_to_end(datasets, tmp_path):
    out = tmp_path / "run"
    assert imitate_cli.main(imitate_args(datasets, out, "--epochs", "1", "--dagger-rounds", "1",
                                     "--dagger-episodes", "3")) == 0
    log = (out / "log.csv").read_text().splitlines()
    assert log[0] == "round,epoch,train_loss,val_loss,labels" and len(log) == 3, log
    assert (out / "dagger1.npz").exists() and (out / "round0" / "model.json").exists()
    dagger = dataset.load(out / "dagger1.npz")
    assert dataset.metadata(dagger)["behaviour"] == "learner" and len(dagger["alpha_star"]) > 0
    # the export carries the train-only normalisation and flies in Rust
    manifest = json.loads((out / "model.json").read_text())
    mean, _ = imitate.fit_normalisation(dataset.load(datasets["train"])["windows"], 1e-3)
    np.testing.assert_allclose(manifest["normalization"]["mean"], mean, rtol=0, atol=1e-7)
    reg = quadgain.load_regulator(out / "model.json")
    windows = dataset.load(datasets["val"])["windows"][:8]
    with torch.no_grad():
        expected = export.load(out)(torch.from_numpy(windows)).numpy()
    np.testing.assert_allclose(reg(windows), expected, atol=1e-5)
    flown = _core.oracle_episodes(json.dumps(tiny_spec(1.0)), "nominal", [2], _core.default_oracle_settings(), 1,
                                  "learner", str(out / "model.json"), False)
    assert flown["ep_periods"][0] == 20 and np.isfinite(flown["ep_rmse_m"][0])


def test_resume_gives_identical_losses(datasets, tmp_path):
    full, part = tmp_path / "full", tmp_path / "part"
    imitate_cli.main(imitate_args(datasets, full, "--epochs", "3"))
    imitate_cli.main(imitate_args(datasets, part, "--epochs", "3", "--stop-after", "1"))
    imitate_cli.main(imitate_args(datasets, part, "--epochs", "3", "--resume"))
    assert (full / "log.csv").read_text() == (part / "log.csv").read_text()
    assert (full / "model.safetensors").read_bytes() == (part / "model.safetensors").read_bytes()


def test_damaged_or_mismatched_checkpoint_overwrites_nothing(datasets, tmp_path):
    out = tmp_path / "run"
    imitate_cli.main(imitate_args(datasets, out, "--epochs", "2", "--stop-after", "1"))
    saved = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(imitate.CheckpointMismatchError, match="lr"):
        imitate_cli.main(imitate_args(datasets, out, "--epochs", "2", "--resume", "--lr", "0.01"))
    with pytest.raises(FileExistsError):
        imitate_cli.main(imitate_args(datasets, out, "--epochs", "2"))
    (out / "checkpoint.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(imitate.CheckpointError, match="checkpoint.pt: file"):
        imitate_cli.main(imitate_args(datasets, out, "--epochs", "2", "--resume"))
    assert (out / "log.csv").read_bytes() == saved["log.csv"]
    assert sorted(p.name for p in out.iterdir()) == sorted(saved)


def test_damaged_or_mismatched_dataset_overwrites_nothing(datasets, tmp_path):
    broken = tmp_path / "broken.npz"
    broken.write_bytes(datasets["train"].read_bytes()[:1000])
    with pytest.raises(dataset.DatasetError, match="broken.npz: file"):
        dataset.load(broken)
    before = broken.read_bytes()
    with pytest.raises(dataset.DatasetError):
        label_cli.main(["--split", "train", "--episodes", "0:1", "--out", str(broken), "--append", "--no-progress"])
    assert broken.read_bytes() == before
    # a dataset with a field of the wrong shape is named
    arrays = dict(dataset.load(datasets["val"]))
    arrays["alpha_star"] = arrays["alpha_star"][:, :11]
    bad = dataset.save(tmp_path / "bad.npz", arrays)
    with pytest.raises(dataset.DatasetError, match="alpha_star: has shape"):
        dataset.load(bad)
    # appending labels of another distribution is refused and leaves the file as it was
    target = tmp_path / "val.npz"
    shutil.copy(datasets["val"], target)
    other = tiny_spec(1.0)
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(other))
    before = target.read_bytes()
    with pytest.raises(dataset.DatasetMismatchError, match="metadata.distribution"):
        label_cli.main(["--split", "validation", "--episodes", "6:7", "--out", str(target), "--append",
                    "--distribution", str(spec_file), "--settings", json.dumps(TINY_SETTINGS), "--no-progress"])
    assert target.read_bytes() == before
    with pytest.raises(label_cli.OutputExistsError):
        label_cli.main(["--split", "validation", "--episodes", "0:1", "--out", str(target), "--no-progress"])
    # a model of another window does not train on it
    with pytest.raises(dataset.DatasetMismatchError):
        dataset.check_compatible(dataset.load(datasets["train"]), {**arrays, "metadata": np.array(json.dumps(
            {**dataset.metadata(arrays), "window": 8}))}, "x.npz")
