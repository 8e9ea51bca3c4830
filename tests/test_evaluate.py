"""The honest evaluation (issue 19): paired figures against alpha = 0, full length, the test split
flown only by the final stage, nested label sets with content digests.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadgain import _core

from training import evaluate as ev
from training.cli import evaluate as eval_cli
from training.cli import make_regulator
from training.data import dataset, labels

TINY_SETTINGS = {"population": 4, "iterations": 2, "elite": 2, "futures": 2, "horizon": 4}


def run(rmse, crashed, scenario=None):
    n = len(rmse)
    return {"rmse": np.asarray(rmse, float), "crashed": np.asarray(crashed, bool), "periods": np.full(n, 10),
            "scenario": scenario or [f"s{i}" for i in range(n)]}


def test_paired_figures_and_shares():
    zero = run([1.0, 2.0, 4.0, 1.0], [False, False, True, False])
    oracle = run([0.8, 1.6, 2.0, 0.9], [False] * 4)
    reg = run([0.9, 2.2, 2.0, 0.3], [False, True, False, True])
    out = ev.compare(zero, {"oracle": oracle, "reg": reg}, [0, 1, 2, 3], "validation")
    o, r = out["oracle"], out["reg"]
    np.testing.assert_allclose(o["mean_ratio"], np.mean([0.8, 0.8, 0.5, 0.9]))
    np.testing.assert_allclose(o["median_ratio"], 0.8)
    np.testing.assert_allclose(r["median_ratio"], np.median([0.9, 1.1, 0.5, 0.3]))
    np.testing.assert_allclose(r["share_of_oracle_reduction"], (1 - r["mean_ratio"]) / (1 - o["mean_ratio"]))
    np.testing.assert_allclose(r["share_of_oracle_reduction_median"], (1 - r["median_ratio"]) / (1 - o["median_ratio"]))
    # crashed twice, both where alpha = 0 flew
    assert (r["crashes"], r["crashes_where_zero_flies"]) == (2, 2)
    assert r["crashed_episodes"] == ["s1#1", "s3#3"]
    assert (o["crashes"], o["crashes_where_zero_flies"]) == (0, 0)
    assert "within_1pct" not in r
    nominal = ev.compare(run([1.0, 2.0], [False] * 2), {"reg": run([1.009, 1.9], [False] * 2)}, [0, 1], "nominal")
    assert nominal["reg"]["within_1pct"] is True
    nominal = ev.compare(run([1.0, 2.0], [False] * 2), {"reg": run([1.011, 1.9], [False] * 2)}, [0, 1], "nominal")
    assert nominal["reg"]["within_1pct"] is False


def test_full_length_flies_synthetic_60_s_and_euroc_whole():
    spec = json.loads(_core.default_distribution())
    full = ev.at_length(spec, "full")
    assert (full["duration_s"], full["euroc_whole_path"]) == (60.0, True)
    assert ev.at_length(full, 12) == {**spec, "duration_s": 12.0}
    with pytest.raises(ValueError, match="length"):
        ev.at_length(spec, -1)
    # the Rust side: the nominal EuRoC sequence whole, at 20 Hz
    settings = json.dumps({**json.loads(_core.default_oracle_settings()), **TINY_SETTINGS})
    r = _core.oracle_episodes(json.dumps(ev.at_length(spec, "full")), "nominal", [2], settings, 2, "zero", None, False)
    assert r["ep_scenario"][0] == "V1_02_medium" and r["ep_periods"][0] > 60 * 20, r["ep_periods"]
    # whole = the path as flown (the trimmed recording, 80.6 s): it ends with the path, where a
    # fixed length flies on (hovering at the path's end)
    longer = _core.oracle_episodes(json.dumps(ev.at_length(spec, 100)), "nominal", [2], settings, 2, "zero", None, False)
    assert longer["ep_periods"][0] == 2000 > r["ep_periods"][0]
    r = _core.oracle_episodes(json.dumps(ev.at_length(spec, 3)), "nominal", [2], settings, 2, "zero", None, False)
    assert r["ep_periods"][0] == 60
    # the nominal set holds no test path; nominal_test is the test path
    r = _core.oracle_episodes(json.dumps(ev.at_length(spec, 1)), "nominal_test", [0], settings, 1, "zero", None, False)
    assert list(r["ep_scenario"]) == ["V2_03_difficult"]
    assert "V2_03_difficult" not in spec["nominal"]


def test_the_test_split_is_refused_outside_the_final_stage(capsys):
    for argv in (["--split", "test", "--episodes", "1032:1034"], ["--split", "nominal_test", "--episodes", "0:1"]):
        with pytest.raises(SystemExit):
            eval_cli.main([*argv, "--no-oracle"])
        assert "--final-test" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        eval_cli.main(["--split", "test", "--episodes", "0:2", "--final-test", "--no-oracle"])
    assert "retired" in capsys.readouterr().err
    # 1000:1032 were flown by the issue-19 regulator before its deployment box
    with pytest.raises(SystemExit):
        eval_cli.main(["--split", "test", "--episodes", "1030:1034", "--final-test", "--no-oracle"])
    assert "retired" in capsys.readouterr().err


def test_nested_label_sets_equal_one_run():
    assert make_regulator.train_parts(48, (1, 3, 10)) == [(0, 48), (48, 96), (96, 144), *((a, a + 48) for a in range(144, 480, 48))]
    assert make_regulator.train_parts(48, (3,), chunk=144) == [(0, 144)]
    assert make_regulator.train_parts(2, (1, 3), chunk=3) == [(0, 2), (2, 5), (5, 6)]
    spec = json.loads(_core.default_distribution())
    spec["duration_s"] = 1.0
    whole = labels.generate("train", list(range(5)), distribution=spec, settings=TINY_SETTINGS, progress=False)
    a = labels.generate("train", [0, 1, 2], distribution=spec, settings=TINY_SETTINGS, progress=False, threads=1)
    b = labels.generate("train", [3, 4], distribution=spec, settings=TINY_SETTINGS, progress=False)
    joined = dataset.merge([a, b])
    assert dataset.content_digest(joined) == dataset.content_digest(whole)
    assert dataset.content_digest(a) != dataset.content_digest(whole)


def test_labels_of_another_loop_are_not_resumed(tmp_path):
    pipe = make_regulator.Pipeline(tmp_path, progress=False)
    labels = tmp_path / "labels"
    now = make_regulator.check_label_inputs(pipe, labels, fresh=False)
    assert json.loads((labels / "inputs.json").read_text()) == now
    assert make_regulator.check_label_inputs(pipe, labels, fresh=False) == now  # same loop: resumes
    # labels made with other gains (another loop fingerprint) are refused, or removed with --fresh-labels
    (labels / "inputs.json").write_text(json.dumps({**now, "loop_sha256": "0" * 64}))
    (labels / "train_part_0_48.npz").write_bytes(b"old")
    pipe.log["labels_train_0_48"] = {"command": "x", "wall_s": 1.0}
    with pytest.raises(SystemExit, match="loop_sha256"):
        make_regulator.check_label_inputs(pipe, labels, fresh=False)
    assert (labels / "train_part_0_48.npz").exists()
    make_regulator.check_label_inputs(pipe, labels, fresh=True)
    assert not (labels / "train_part_0_48.npz").exists() and "labels_train_0_48" not in pipe.log
    assert json.loads((labels / "inputs.json").read_text()) == now


def test_the_shipped_seed_is_chosen_on_validation_within_the_bounds():
    def entry(mean, median=1.0, crashes=0, worst=1.0, within=True):
        return {"mean_ratio": mean, "median_ratio": median, "crashes_where_zero_flies": crashes,
                "worst_ratio": worst, "within_1pct": within}

    names = ["imitation_s0", "imitation_s1", "imitation_s2"]
    validation = {"behaviours": {"imitation_s0": entry(0.98), "imitation_s1": entry(0.95, crashes=1),
                                 "imitation_s2": entry(0.97)}}
    nominal = {"behaviours": {n: entry(1.0) for n in names}}
    # the best mean (s1) crashed where alpha = 0 flew: the best eligible one ships
    c = make_regulator.choose(validation, nominal, names)
    assert c["chosen"] == "imitation_s2" and c["eligible"] == ["imitation_s0", "imitation_s2"]
    # a nominal sequence beyond +1 % rules a seed out too
    nominal["behaviours"]["imitation_s2"] = entry(1.0, worst=1.02, within=False)
    assert make_regulator.choose(validation, nominal, names)["chosen"] == "imitation_s0"
    # none eligible: the best mean over all, and the record says none was
    for n in names:
        nominal["behaviours"][n] = entry(1.0, within=False)
    c = make_regulator.choose(validation, nominal, names)
    assert c["chosen"] == "imitation_s1" and c["eligible"] == []


def test_stages_side_by_side_count_once_in_the_wall_time():
    log = {"labels": {"wall_s": 10.0}, "a": {"wall_s": 5.0, "beside": ["b"]}, "b": {"wall_s": 7.0, "beside": ["a"]},
           "c": {"wall_s": 1.5}}
    assert make_regulator.pipeline_wall(log) == 18.5
