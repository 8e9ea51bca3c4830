"""``pareto.png``: the committed Pareto sweep (``tuned/pareto.json``, ``quadgain tune --pareto``)
as ``training/figures.py`` reads it, its refusals of malformed files, and the drawing.

No flights here: the sweep is committed and ``make demo`` only draws it.
"""

from __future__ import annotations

import copy
import importlib.util
import json
import pathlib
import struct

import pytest

from conftest import ROOT

pytest.importorskip("matplotlib")

STUDY_CONTROLLERS = ["cascade-pid", "mpc-pid", "hybrid-fixed", "hybrid", "hybrid-no-smdob", "hybrid-no-hinf", "se3", "indi", "l1-se3"]


def _figures():
    spec = importlib.util.spec_from_file_location("pareto_figures", ROOT / "training" / "figures.py")
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


def _point(w: float, rmse: float, chat: float) -> dict:
    ev = {"rmse_m_median": rmse, "rmse_m_mean": rmse, "chattering_median": chat, "chattering_mean": chat, "successes": 15, "flights": 15}
    return {"effort_weight": w, "tuning_score": rmse, "tuning": {"rmse_m": rmse, "chattering": chat, "crashes": 0, "flights": 12},
            "evaluation": ev, "theta": [0.0] * 9}


def _synthetic() -> dict:
    weights = [0.0, 0.01, 0.02]
    fronts = [
        {"controller": c, "gains_of": c, "regulator": "zero", "knee_effort_weight": 0.01,
         "points": [_point(w, 0.02 + 0.01 * i + w, 10.0 / (1 + 100 * w) + i) for w in weights]}
        for i, c in enumerate(["mpc-pid", "se3"])
    ]
    return {"schema": 1, "command": "synthetic", "effort_weights": weights,
            "rule": {"description": "", "knees": [0.01, 0.01], "chosen_effort_weight": 0.01},
            "evaluation": {"scenarios": ["V1_02_medium"], "seeds": 1}, "fronts": fronts}


def _png_size(path: pathlib.Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", head[16:24])


def test_the_committed_sweep_reads_and_agrees_with_the_shipped_gains():
    """Every controller of the study has a front; the rule's weight is the gains file's."""
    figures = _figures()
    data = figures.read_pareto(figures.PARETO_FILE)
    assert [f["controller"] for f in data["fronts"]] == STUDY_CONTROLLERS
    chosen = data["rule"]["chosen_effort_weight"]
    assert chosen in data["effort_weights"]
    gains = json.loads((ROOT / "tuned" / "gains.json").read_text())
    assert gains["report"]["objective"]["effort_weight"] == chosen
    assert gains["report"]["objective"]["tuning_set"] == data["tuning_set"]
    for f in data["fronts"]:
        for p in f["points"]:
            assert p["evaluation"]["flights"] == len(data["evaluation"]["scenarios"]) * data["evaluation"]["seeds"]
            assert p["evaluation"]["chattering_median"] > 0 and p["evaluation"]["rmse_m_median"] > 0


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(schema=2), "schema 2"),
        (lambda d: d.pop("fronts"), "fronts is missing"),
        (lambda d: d["fronts"][1]["points"][0]["evaluation"].pop("chattering_median"), "fronts[1].points[0].evaluation.chattering_median"),
        (lambda d: d["fronts"][0]["points"].reverse(), "fronts[0].points do not follow"),
        (lambda d: d["rule"].update(chosen_effort_weight=0.5), "chosen_effort_weight 0.5"),
        (lambda d: d["evaluation"].update(seeds="3"), "evaluation.seeds has the wrong type"),
    ],
)
def test_a_malformed_sweep_is_refused_by_name(tmp_path, edit, message):
    figures = _figures()
    d = copy.deepcopy(_synthetic())
    edit(d)
    path = tmp_path / "pareto.json"
    path.write_text(json.dumps(d))
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
        figures.read_pareto(path)


def test_pareto_png_is_drawn_at_its_size_from_a_study_folder(tmp_path):
    """A study whose EuRoC part is the sweep's flights gives the shipped points; the size is fixed."""
    figures = _figures()
    pareto = tmp_path / "pareto.json"
    pareto.write_text(json.dumps(_synthetic()))
    rows = [{"part": "euroc", "controller": c, "scenario": "V1_02_medium", "rmse_m": 0.03, "chattering": 3.0}
            for c in ["mpc-pid", "se3"]]
    study = tmp_path / "study"
    (study / "figures").mkdir(parents=True)
    (study / "rows.json").write_text(json.dumps(rows))
    s = figures.Study(study)
    path = figures.fig_pareto(s, study / "figures", pareto)
    assert path is not None and path.name == "pareto.png"
    assert _png_size(path) == figures.expected_sizes()["pareto.png"]
    assert figures.fig_pareto(s, study / "figures", tmp_path / "absent.json") is None
