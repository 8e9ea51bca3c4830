"""`quadgain evaluate` in a tiny configuration, then `python -m training.figures` on its output.

Checks the tables' rows and columns, the JSON rows, the traces, and that every figure is a
valid, non-empty PNG of the size ``figures.expected_sizes()`` gives. The hybrid flies the
committed test export (``rust/nn/tests/fixtures/model.json``, random weights): this checks the
plumbing (the gain-factor figure needs a learned hybrid), not the regulator's quality.
"""

from __future__ import annotations

import json
import pathlib
import struct
import subprocess
import sys

import pytest
from conftest import ROOT

FIXTURE = ROOT / "rust" / "nn" / "tests" / "fixtures" / "model.json"
CONTROLLERS = ["cascade-pid", "mpc-pid", "hybrid-fixed", "hybrid", "hybrid-no-smdob"]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

pytest.importorskip("matplotlib")

from training import figures  # noqa: E402


@pytest.fixture(scope="module")
def study(quadgain_binary, tmp_path_factory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("study")
    spec = {
        "controllers": CONTROLLERS,
        "euroc": {"scenarios": ["V1_02_medium"], "seeds": 1},
        "sweep": {"scenario": "V1_02_medium", "intensities": [0.0, 4.0], "seeds": 1},
        "monte_carlo": {"scenarios": ["V1_02_medium", "MH_01_easy"], "flights": 3, "duration_s": 10.0},
        "urban_canyon": {"scenario": "urban_canyon", "seeds": 2},
        "step": {"scenario": "step", "seeds": 1},
    }
    spec_file = out / "tiny.json"
    spec_file.write_text(json.dumps(spec))
    subprocess.run(
        [str(quadgain_binary), "evaluate", "--spec", str(spec_file), "--out", str(out / "run"),
         "--regulator", str(FIXTURE), "--threads", "2"],
        check=True, capture_output=True, text=True, timeout=600,
    )
    # as `make demo` runs it: from the checkout (numpy and matplotlib only)
    subprocess.run([sys.executable, "-m", "training.figures", str(out / "run")], cwd=ROOT, check=True, timeout=300)
    return out / "run"


def _table(md: str, first_header: str) -> tuple[list[str], list[list[str]]]:
    """The header and body rows of the first Markdown table whose first column is ``first_header``."""

    def cells(line: str) -> list[str]:
        return [c.strip() for c in line.strip().strip("|").split("|")]

    for block in md.split("\n\n"):
        lines = [ln for ln in block.strip().splitlines() if ln.strip()]
        if len(lines) >= 2 and all(ln.startswith("|") for ln in lines) and cells(lines[0])[0] == first_header:
            assert set(lines[1]) <= set("|-"), f"no separator under the header: {lines[1]!r}"
            return cells(lines[0]), [cells(ln) for ln in lines[2:]]
    raise AssertionError(f"no table with first column {first_header!r} in:\n{md}")


def _tables(md: str) -> list[tuple[list[str], list[list[str]]]]:
    """Every Markdown table of ``md`` as (header, body rows)."""

    def cells(line: str) -> list[str]:
        return [c.strip() for c in line.strip().strip("|").split("|")]

    out = []
    for block in md.split("\n\n"):
        lines = [ln for ln in block.strip().splitlines() if ln.strip()]
        if len(lines) >= 2 and all(ln.startswith("|") for ln in lines):
            out.append((cells(lines[0]), [cells(ln) for ln in lines[2:]]))
    return out


def test_rows_json(study):
    rows = json.loads((study / "rows.json").read_text())
    # 5 controllers x (1 scenario x 1 seed + 2 intensities + 3 draws + 2 seeds + 1 step)
    assert len(rows) == 5 * (1 + 2 + 3 + 2 + 1)
    assert len({r["id"] for r in rows}) == len(rows)
    assert {r["part"] for r in rows} == {"euroc", "sweep", "monte_carlo", "urban_canyon", "step"}
    for r in rows:
        assert r["controller"] in CONTROLLERS
        assert r["rmse_m"] >= 0.0
        assert r["success"] == (r["crash"] is None), "a failure names its reason"
        if r["part"] == "monte_carlo":
            p = r["perturbation"]
            assert all(0.75 <= p[k] <= 1.25 for k in ("mass_scale", "inertia_scale", "kf_scale", "km_scale"))
            assert r["scenario"] == ("V1_02_medium", "MH_01_easy")[r["draw"] % 2], "draw d flies scenarios[d mod 2]"
            assert r["torque_effectiveness"] == pytest.approx(p["kf_scale"] / p["inertia_scale"], rel=1e-12)
            assert r["thrust_effectiveness"] == pytest.approx(p["kf_scale"] / p["mass_scale"], rel=1e-12)
        else:
            assert r["torque_effectiveness"] is None
        if r["part"] == "sweep":
            assert r["intensity"] in (0.0, 4.0)
    hybrid = [r for r in rows if r["controller"] == "hybrid"]
    assert hybrid and all(r["regulator"] != "zero" for r in hybrid)


def test_tables_rows_and_columns(study):
    header, body = _table((study / "summary.md").read_text(), "controller")
    assert header == ["controller", "RMSE [m]", "RMSE / mpc-pid", "sweep limit, >= 95 % [x]",
                      "Monte Carlo success (Wilson 95 %)", "urban canyon success", "settling [s]", "DRR"]
    assert [r[0] for r in body] == CONTROLLERS
    assert all(len(r) == len(header) for r in body)
    header, body = _table((study / "sweep.md").read_text(), "x")
    assert header == ["x"] + CONTROLLERS
    assert [r[0] for r in body] == ["0", "4"]
    header, body = _table((study / "monte_carlo.md").read_text(), "controller")
    assert header[:2] == ["controller", "success (rate, Wilson 95 %)"] and len(header) == 8
    assert [r[0] for r in body] == CONTROLLERS
    assert all(r[1].startswith(("0/3", "1/3", "2/3", "3/3")) for r in body)
    md = (study / "monte_carlo.md").read_text()
    for first_cells, width in [(["controller", "failures", "tilt", "floor", "lost track", "non-finite", "geofence"], 7),
                               (["controller", "< 0.8", "0.8-0.9", "0.9-1.1", "1.1-1.25", ">= 1.25"], 6),
                               (["controller", "successes", "max [rad/s]", "p95 [rad/s]", "above 1.0 rad/s"], 5),
                               (["controller", "V1_02_medium", "MH_01_easy"], 3)]:
        tables = [t for t in _tables(md) if t[0] == first_cells]
        assert tables, f"no table {first_cells} in monte_carlo.md"
        for head, rows_ in tables:
            assert [r[0] for r in rows_] == CONTROLLERS and all(len(r) == width for r in rows_)
    paired = [t for t in _tables(md) if t[0][:2] == ["controller", "pairs"]]
    assert paired and [r[0] for r in paired[0][1]] == [c for c in CONTROLLERS if c != "hybrid-fixed"]
    assert all(r[1] == "3" for r in paired[0][1]), "3 draws paired with hybrid-fixed"
    assert "`hybrid` failed where `hybrid-fixed` flew (" in md
    header, body = _table((study / "sweep.md").read_text(), "controller")
    assert header[1].startswith("limit, >= 95 %") and [r[0] for r in body] == CONTROLLERS
    header, body = _table((study / "urban_canyon.md").read_text(), "controller")
    assert [r[0] for r in body] == CONTROLLERS
    header, body = _table((study / "step.md").read_text(), "controller")
    assert header[1:4] == ["rise [s]", "settling [s]", "overshoot [%]"]
    assert [r[0] for r in body] == CONTROLLERS
    header, body = _table((study / "euroc.md").read_text(), "scenario")
    assert [(r[0], r[1]) for r in body] == [("V1_02_medium", c) for c in CONTROLLERS]
    md = (study / "metrics.md").read_text()
    header, body = _table(md, "ablation")
    assert [r[0] for r in body] == ["hybrid-fixed", "hybrid-no-smdob"]
    assert "paper" in header


def test_traces(study):
    index = json.loads((study / "traces" / "index.json").read_text())
    assert {(t["part"], t["controller"]) for t in index} == {(p, c) for p in ("euroc", "step") for c in CONTROLLERS}
    for t in index:
        f = study / "traces" / t["file"]
        head = f.read_text().splitlines()[0].split(",")
        assert head[:4] == ["t", "p_x", "p_y", "p_z"] and "alpha_11" in head


def _png_size(path: pathlib.Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, f"{path.name}: not a PNG"
    assert data[12:16] == b"IHDR", f"{path.name}: no IHDR chunk first"
    return struct.unpack(">II", data[16:24])


def test_every_figure_is_a_png_of_the_expected_size(study):
    expected = figures.expected_sizes()
    written = sorted(p.name for p in (study / "figures").glob("*.png"))
    assert written == sorted(expected), f"figures: {written}"
    for name, (w, h) in expected.items():
        path = study / "figures" / name
        assert path.stat().st_size > 5000, f"{name}: {path.stat().st_size} bytes"
        assert _png_size(path) == (w, h), name


def test_figures_bins_equal_the_reports(study):
    """``figures.effectiveness_bin`` bins the rows as the Rust report's region tables do."""
    assert [figures.effectiveness_bin(x) for x in (0.79, 0.8, 0.9, 1.1, 1.2499, 1.25)] == [0, 1, 2, 3, 3, 4]
    assert figures.effectiveness_labels() == ["< 0.8", "0.8-0.9", "0.9-1.1", "1.1-1.25", ">= 1.25"]
    rows = [r for r in json.loads((study / "rows.json").read_text()) if r["part"] == "monte_carlo"]
    md = (study / "monte_carlo.md").read_text()
    region_tables = [t for t in _tables(md) if t[0][1:] == figures.effectiveness_labels()]
    assert len(region_tables) == 2, "torque and thrust effectiveness"
    for (_, body), key in zip(region_tables, ("torque_effectiveness", "thrust_effectiveness"), strict=True):
        for cells in body:
            ours = [[0, 0] for _ in range(5)]
            for r in rows:
                if r["controller"] == cells[0]:
                    b = figures.effectiveness_bin(r[key])
                    ours[b][0] += not r["success"]
                    ours[b][1] += 1
            assert cells[1:] == [f"{f}/{n}" for f, n in ours], (key, cells)
