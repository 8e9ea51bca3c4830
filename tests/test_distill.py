"""Distillation (``training.distill``, ``quadgain-distill``): the teacher's on-policy windows and
alpha, the dataset's validation, the student's fit and export, the refusals. ``make regulator
--distill`` end to end: tests/test_shipped_regulator.py.
"""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from quadgain import load_regulator  # noqa: E402
from quadgain.env import QuadgainEnv  # noqa: E402

from training import distill  # noqa: E402
from training.cli import distill as distill_cli  # noqa: E402
from training.cli import make_regulator  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
TEACHER = ROOT / "tuned" / "regulator.json"


@pytest.fixture(scope="module")
def quick_data(tmp_path_factory) -> pathlib.Path:
    """The smoke budget's dataset, collected from the shipped export."""
    path = tmp_path_factory.mktemp("distill") / "windows.npz"
    assert distill_cli.main(["collect", "--teacher", str(TEACHER), "--out", str(path), "--quick", "--no-progress"]) == 0
    return path


def test_collect_keeps_the_teachers_own_windows_and_alpha(quick_data) -> None:
    """Every window is one the teacher flew into, and its target is the teacher's alpha for it
    (in its output bounds); the parts are recorded and the run is bit-identical when repeated."""
    d = distill.load(quick_data)
    meta = distill.metadata(d)
    names = [p["name"] for p in meta["parts"]]
    assert names == [p.name for p in distill.PARTS["quick"]]
    assert meta["teacher"]["manifest_sha256"] == distill.teacher_digest(TEACHER)
    teacher = load_regulator(TEACHER)
    # the batched forward pass against the flight's one window at a time: equal here, and within
    # the export's documented bound (1e-5) on any CPU (their kernels may block differently)
    np.testing.assert_allclose(teacher(d["windows"]), d["alpha"], rtol=0, atol=1e-5)
    np.testing.assert_allclose(teacher(d["val_windows"]), d["val_alpha"], rtol=0, atol=1e-5)
    bounds = json.loads(TEACHER.read_text())["output_bounds"]
    assert np.all(d["alpha"] >= np.array(bounds["lo"], dtype=np.float32))
    # the part counts: ceil(periods / every) windows per flight, in part order
    for i, p in enumerate(meta["parts"]):
        part = d["val_part"] if p["validation"] else d["part"]
        assert int((part == i).sum()) == p["windows"] > 0
    # the first window of the first flight is the env's first observation of that reset seed
    env = QuadgainEnv(distribution="train", controller="hybrid")
    obs, _ = env.reset(seed=distill.PARTS["quick"][0].seeds[0])
    np.testing.assert_array_equal(obs, d["windows"][0])
    # the canyon-like part draws the urban canyon's wind on the training paths
    assert meta["parts"][1]["spec"] == distill.CANYON_LIKE
    again = distill.collect(TEACHER, "quick")
    for k in ("windows", "alpha", "part", "val_windows", "val_alpha", "val_part"):
        np.testing.assert_array_equal(again[k], d[k])


def _corrupt(src: pathlib.Path, dst: pathlib.Path, **changes) -> pathlib.Path:
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    for k, v in changes.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = v
    np.savez(dst, **arrays)
    return dst


@pytest.mark.parametrize(("change", "field"), [
    ({"windows": None}, "windows"),
    ({"alpha": np.zeros((3, 12), dtype=np.float32)}, "alpha"),
    ({"val_alpha": "nan"}, "val_alpha"),
    ({"part": "past"}, "part"),
    ({"metadata": np.array(json.dumps({"format": "quadgain-oracle-labels"}))}, "metadata.format"),
    ({"metadata": np.array("{")}, "metadata"),
    ({"windows": "f64"}, "windows"),
])
def test_a_bad_dataset_is_refused_by_field(quick_data, tmp_path, change, field) -> None:
    with np.load(quick_data) as z:
        n, nv = len(z["alpha"]), len(z["val_alpha"])
    if change.get("val_alpha") == "nan":
        change = {"val_alpha": np.full((nv, 12), np.nan, dtype=np.float32)}
    if change.get("part") == "past":
        change = {"part": np.full(n, 99, dtype=np.int64)}
    if change.get("windows") == "f64":
        with np.load(quick_data) as z:
            change = {"windows": z["windows"].astype(np.float64)}
    bad = _corrupt(quick_data, tmp_path / "bad.npz", **change)
    with pytest.raises(distill.DistillDataError) as e:
        distill.load(bad)
    assert e.value.field == field and str(bad) in str(e.value)
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(distill.DistillDataError, match="file"):
        distill.load(tmp_path / "text.npz")


def test_train_fits_the_teacher_and_exports_a_student_rust_flies(quick_data, tmp_path) -> None:
    """The student's validation loss falls below its initial one; the export is the selected
    epoch's network, and rust/nn runs it as PyTorch does (the export parity bound, 1e-5)."""
    from training import export as export_mod

    out = tmp_path / "s0"
    summary = distill.train(distill.DistillConfig(data=quick_data, out=out, transformer_size="16,1,2,32", seed=0,
                                                  epochs=4, batch_size=16, progress=False))
    losses = [h["val_loss"] for h in summary["history"]]
    assert summary["selected"]["val_loss"] == min(losses) < losses[0]
    record = json.loads((out / "distill.json").read_text())
    assert record["data"]["sha256"] == summary["data"]["sha256"] and record["model"]["d_model"] == 16
    reg = load_regulator(out)
    model = export_mod.load(out)
    d = distill.load(quick_data)
    with torch.no_grad():
        torch_alpha = model(torch.from_numpy(d["val_windows"])).numpy()
    np.testing.assert_allclose(reg(d["val_windows"]), torch_alpha, atol=1e-5)
    loss = float(np.mean((torch_alpha - d["val_alpha"]) ** 2))
    assert loss == pytest.approx(summary["selected"]["val_loss"], rel=1e-4)
    with pytest.raises(FileExistsError, match="--overwrite"):
        distill.train(distill.DistillConfig(data=quick_data, out=out, transformer_size="16,1,2,32", progress=False))


def test_the_cli_refuses_bad_arguments(quick_data, tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as e:
        distill_cli.main(["train", "--data", str(quick_data), "--out", str(tmp_path / "x"), "--transformer-size", "30,1,4,32"])
    assert e.value.code == 2 and "--transformer-size" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        distill_cli.main(["collect", "--teacher", str(TEACHER), "--out", str(quick_data)])
    assert e.value.code == 2 and "exists" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        distill_cli.main(["train", "--data", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "y")])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "missing.npz" in err and "file" in err
    with pytest.raises(SystemExit) as e:
        distill_cli.main(["train", "--data", str(quick_data), "--out", str(tmp_path / "z"), "--epochs", "0"])
    assert e.value.code == 2 and "epochs must be at least 1" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        distill_cli.main(["collect", "--teacher", str(tmp_path / "none.json"), "--out", str(tmp_path / "w.npz")])
    assert e.value.code == 2 and "none" in capsys.readouterr().err
    assert not (tmp_path / "w.npz").exists()
    with pytest.raises(SystemExit) as e:
        make_regulator.main(["--quick", "--out", str(tmp_path / "run"), "--distill", "32,3"])
    assert e.value.code == 2 and "--distill" in capsys.readouterr().err


def test_a_student_ships_only_when_one_is_eligible() -> None:
    """``make regulator --distill``'s rule: the students are chosen as the seeds are, and the
    chosen one ships only if it crashes nowhere alpha = 0 flies and keeps every nominal sequence
    within +1 %; otherwise the teacher ships."""
    def flights(**ratios):
        return {"behaviours": {n: {"mean_ratio": r, "median_ratio": r, "worst_ratio": r + 0.01,
                                   "crashes_where_zero_flies": 0, "within_1pct": True} for n, r in ratios.items()}}

    val, nom = flights(distilled_s0=0.97, distilled_s1=0.96), flights(distilled_s0=1.0, distilled_s1=1.0)
    c = make_regulator.choose_student(val, nom, ["distilled_s0", "distilled_s1"], "imitation_s2")
    assert (c["chosen"], c["ships"], c["teacher"]) == ("distilled_s1", True, "imitation_s2")
    nom["behaviours"]["distilled_s1"]["within_1pct"] = False
    c = make_regulator.choose_student(val, nom, ["distilled_s0", "distilled_s1"], "imitation_s2")
    assert (c["chosen"], c["ships"]) == ("distilled_s0", True)
    nom["behaviours"]["distilled_s0"]["crashes_where_zero_flies"] = 1
    c = make_regulator.choose_student(val, nom, ["distilled_s0", "distilled_s1"], "imitation_s2")
    assert c["ships"] is False and c["eligible"] == []

