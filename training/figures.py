"""Figures of a study folder written by ``quadgain evaluate --out DIR``.

Usage::

    quadgain-figures DIR                      # writes DIR/figures/*.png
    python -m training.figures DIR            # the same, in a checkout without installing
    python training/figures.py DIR            # the same

Needs only numpy, matplotlib and the standard library (no torch, no ``quadgain`` import, no other
module of this package), so ``make demo`` installs just those two. Reads ``DIR/rows.json`` (one row per flight) and
``DIR/traces/`` (``index.json`` and ``quadgain fly --log`` CSV files), and writes:

| file | what |
|---|---|
| ``path3d.png`` | 3D path against the reference, one panel per controller (the scenario table's last scenario; a 3 x 3 grid: the study's nine controllers) |
| ``position_error.png`` | position error over time, one curve per controller (same flights) |
| ``gains.png`` | the 12 gain-adjustment factors over time of the learned ``hybrid`` (only when it flew) |
| ``robustness.png`` | RMSE and success rate against disturbance intensity, one curve per controller |
| ``monte_carlo.png`` | RMSE box plots of the parameter Monte Carlo, success rate per controller |
| ``monte_carlo_regions.png`` | Monte Carlo failure rate per bin of torque effectiveness k_f/J and of thrust effectiveness k_f/m, per controller |
| ``step.png`` | position-step responses |
| ``bars_rmse.png`` | RMSE per controller, ours against the paper's (Fig. 4) |
| ``bars_step.png`` | rise and settling times (Fig. 5) |
| ``bars_drr.png`` | disturbance rejection ratio (Fig. 6) |
| ``ablation.png`` | the ablations' RMSE and attitude oscillation against the reference hybrid (Fig. 7) |
| ``urban_canyon.png`` | urban-canyon success rate with Wilson 95 % intervals (Fig. 8) |

Every figure is drawn at ``STYLE["figsize"]`` (or a panel multiple of it) and ``STYLE["dpi"]``
with matplotlib's constrained layout, which keeps labels inside the canvas, so each PNG has
an exact, known pixel size (:func:`expected_sizes`; the test checks it). Axes carry units,
every multi-series plot has a legend, and colours are fixed per controller.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

#: One style for every figure.
STYLE: dict[str, object] = {
    "figsize": (8.0, 4.8),
    "dpi": 100,
    "font.size": 10,
    "colors": ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"],
    "reference": "#000000",
    "paper": "#bbbbbb",
    "linewidth": 1.4,
    "linestyles": ["-", "--", "-", ":", "-.", "--", "-", ":", "-.", "--"],
    "markers": ["o", "s", "^", "v", "D", "P", "X", "*", "h", "<"],
    "error_window_s": 1.0,
}

#: The paper's figures (its AirSim setup): RMSE, m (Fig. 4); rise and settling, s (Fig. 5);
#: DRR (Fig. 6; MPC + fixed PID from the +17.3 %); urban-canyon success (Fig. 8).
PAPER = {
    "rmse_m": {"cascade-pid": 8.42, "mpc-pid": 5.87, "hybrid": 3.92},
    "rise_s": {"mpc-pid": 1.92, "hybrid": 1.42},
    "settling_s": {"mpc-pid": 3.15, "hybrid": 2.47},
    "drr": {"mpc-pid": 0.92 / 1.173, "hybrid": 0.92},
    "urban_success": {"hybrid": 0.985},
    "ablation_rmse": {"hybrid-fixed": 1.49},
    "ablation_osc": {"hybrid-no-smdob": 3.07},
}

#: Bin edges of the effectiveness ratios (as ``EFFECTIVENESS_EDGES`` in
#: rust/env/src/study/analysis.rs; bins are ``[lo, hi)``).
EFFECTIVENESS_EDGES = (0.8, 0.9, 1.1, 1.25)

#: The sweep limit's success threshold (``SWEEP_LIMIT_PCT`` there).
SWEEP_LIMIT = 0.95

#: Files and panel grids (columns, rows) of each figure.
FIGURES: dict[str, tuple[int, int]] = {
    "path3d.png": (3, 3),
    "position_error.png": (1, 1),
    "gains.png": (1, 3),
    "robustness.png": (2, 1),
    "monte_carlo.png": (2, 1),
    "monte_carlo_regions.png": (2, 1),
    "step.png": (1, 1),
    "bars_rmse.png": (1, 1),
    "bars_step.png": (2, 1),
    "bars_drr.png": (1, 1),
    "ablation.png": (2, 1),
    "urban_canyon.png": (1, 1),
}

PANEL = (4.0, 3.2)  # inches per panel of a grid figure


def _figsize(name: str) -> tuple[float, float]:
    cols, rows = FIGURES[name]
    if (cols, rows) == (1, 1):
        return STYLE["figsize"]  # type: ignore[return-value]
    if name == "gains.png":
        return (STYLE["figsize"][0], 2.4 * rows)  # type: ignore[index]
    return (PANEL[0] * cols, PANEL[1] * rows)


def expected_sizes() -> dict[str, tuple[int, int]]:
    """Pixel ``(width, height)`` of each figure file."""
    dpi = int(STYLE["dpi"])  # type: ignore[arg-type]
    return {n: (round(w * dpi), round(h * dpi)) for n, (w, h) in ((n, _figsize(n)) for n in FIGURES)}


def _new(name: str, **kw: object):
    cols, rows = FIGURES[name]
    fig, axes = plt.subplots(rows, cols, figsize=_figsize(name), dpi=STYLE["dpi"], layout="constrained", **kw)
    return fig, axes


def _save(fig, out: pathlib.Path, name: str) -> pathlib.Path:
    path = out / name
    fig.savefig(path, dpi=STYLE["dpi"])
    plt.close(fig)
    return path


def _color(controllers: list[str], c: str) -> str:
    colors = STYLE["colors"]
    return colors[controllers.index(c) % len(colors)]  # type: ignore[index,arg-type]


def _line(controllers: list[str], c: str) -> dict[str, object]:
    """Colour, line style and marker of controller ``c`` (distinct even where curves coincide)."""
    i = controllers.index(c)
    ls, mk = STYLE["linestyles"], STYLE["markers"]
    return {"color": _color(controllers, c), "ls": ls[i % len(ls)], "marker": mk[i % len(mk)], "lw": STYLE["linewidth"]}  # type: ignore[index,arg-type]


def _plain_log(ax) -> None:
    """Log y axis with plain-number tick labels."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    ax.set_yscale("log")
    fmt = FuncFormatter(lambda y, _: f"{y:g}")
    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(fmt)
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda y, _: ""))


def _median(v: list[float]) -> float:
    v = [x for x in v if x is not None and math.isfinite(x)]
    return float(np.median(v)) if v else float("nan")


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of ``k`` successes in ``n`` trials."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def read_trace(path: pathlib.Path, columns: list[str]) -> dict[str, np.ndarray]:
    """The named float columns of a ``fly --log`` CSV."""
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        idx = [header.index(c) for c in columns]
        data = [[float(row[i]) for i in idx] for row in reader]
    arr = np.asarray(data, dtype=float).reshape(-1, len(columns))
    return {c: arr[:, i] for i, c in enumerate(columns)}


class Study:
    """The rows and traces of one study folder."""

    def __init__(self, folder: pathlib.Path) -> None:
        """Load ``folder/rows.json`` and ``folder/traces/index.json`` (if present)."""
        self.folder = folder
        self.rows = json.loads((folder / "rows.json").read_text())
        self.controllers: list[str] = []
        for r in self.rows:
            if r["controller"] not in self.controllers:
                self.controllers.append(r["controller"])
        index = folder / "traces" / "index.json"
        self.traces = json.loads(index.read_text()) if index.exists() else []

    def part(self, part: str, controller: str | None = None) -> list[dict]:
        """Rows of ``part`` (and ``controller``)."""
        return [r for r in self.rows if r["part"] == part and (controller is None or r["controller"] == controller)]

    def trace(self, part: str, controller: str) -> pathlib.Path | None:
        """The trace file of ``part`` flown by ``controller``, if any."""
        for t in self.traces:
            if t.get("part") == part and t.get("controller") == controller:
                return self.folder / "traces" / t["file"]
        return None


def fig_path3d(s: Study, out: pathlib.Path) -> pathlib.Path | None:
    """3D path against the reference, one panel per controller."""
    cols = ["p_x", "p_y", "p_z", "p_ref_x", "p_ref_y", "p_ref_z"]
    traced = [(c, s.trace("euroc", c)) for c in s.controllers]
    traced = [(c, p) for c, p in traced if p is not None]
    if not traced:
        return None
    ncols, nrows = FIGURES["path3d.png"]
    fig = plt.figure(figsize=_figsize("path3d.png"), dpi=STYLE["dpi"], layout="constrained")
    scenario = next(t["scenario"] for t in s.traces if t.get("part") == "euroc")
    if len(traced) > ncols * nrows:
        raise ValueError(f"path3d.png has {ncols * nrows} panels for {len(traced)} traced controllers: widen FIGURES['path3d.png']")
    for i, (c, p) in enumerate(traced):
        d = read_trace(p, cols)
        ax = fig.add_subplot(nrows, ncols, i + 1, projection="3d")
        ax.plot(d["p_ref_x"], d["p_ref_y"], d["p_ref_z"], color=STYLE["reference"], lw=1.0, ls="--", label="reference")
        ax.plot(d["p_x"], d["p_y"], d["p_z"], color=_color(s.controllers, c), lw=STYLE["linewidth"], label=c)
        ax.set_title(c, fontsize=STYLE["font.size"])
        ax.set_xlabel("x [m]", labelpad=-2)
        ax.set_ylabel("y [m]", labelpad=-2)
        ax.set_zlabel("z [m]", labelpad=-2)
        ax.tick_params(labelsize=7, pad=0)
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"Flown path against the reference ({scenario}, seed index 0)")
    return _save(fig, out, "path3d.png")


def fig_position_error(s: Study, out: pathlib.Path) -> pathlib.Path | None:
    """Position error norm over time per controller."""
    cols = ["t", "p_x", "p_y", "p_z", "p_ref_x", "p_ref_y", "p_ref_z"]
    fig, ax = _new("position_error.png")
    drawn = False
    scenario = ""
    for c in s.controllers:
        p = s.trace("euroc", c)
        if p is None:
            continue
        d = read_trace(p, cols)
        err2 = sum((d[f"p_{a}"] - d[f"p_ref_{a}"]) ** 2 for a in "xyz")
        dt = float(np.median(np.diff(d["t"]))) if len(d["t"]) > 1 else 1.0
        n = max(1, round(float(STYLE["error_window_s"]) / dt))  # type: ignore[arg-type]
        rms = np.sqrt(np.convolve(err2, np.ones(n) / n, mode="same"))
        style = _line(s.controllers, c)
        style.pop("marker")
        ax.plot(d["t"], 100 * rms, label=c, **style)
        drawn = True
        scenario = next(t["scenario"] for t in s.traces if t.get("part") == "euroc")
    if not drawn:
        plt.close(fig)
        return None
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"position error, {STYLE['error_window_s']:g} s moving RMS [cm]")
    ax.set_title(f"Position error over time ({scenario}, seed index 0)")
    ax.grid(alpha=0.3)
    ax.legend(ncol=2, fontsize=8)
    return _save(fig, out, "position_error.png")


def fig_gains(s: Study, out: pathlib.Path) -> pathlib.Path | None:
    """The 12 gain factors of the learned hybrid over time (Kp, Ki, Kd rows; 4 channels each)."""
    p = s.trace("euroc", "hybrid")
    if p is None:
        return None
    d = read_trace(p, ["t"] + [f"alpha_{i}" for i in range(12)])
    fig, axes = _new("gains.png", sharex=True)
    channels = ["roll", "pitch", "yaw", "thrust"]
    for row, (gain, scale) in enumerate([("K_p", 0.6), ("K_i", 0.7), ("K_d", 0.4)]):
        ax = axes[row]
        for ch in range(4):
            a = d[f"alpha_{4 * row + ch}"]
            ax.plot(d["t"], 1 + scale * a, color=STYLE["colors"][ch], lw=1.0, label=channels[ch])  # type: ignore[index]
        ax.set_ylabel(f"${gain} / {gain}^0$ [-]")
        ax.set_ylim(1 - scale - 0.05, 1 + scale + 0.05)
        ax.grid(alpha=0.3)
        ax.legend(ncol=4, fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time [s]")
    trace_id = next((t["id"] for t in s.traces if t.get("part") == "euroc" and t.get("controller") == "hybrid"), "")
    regulator = next((r["regulator"] for r in s.rows if r["id"] == trace_id), "?")
    axes[0].set_title(f"Gain factors of the learned hybrid ({regulator}), $K = K^0 (1 + c\\,\\alpha)$")
    return _save(fig, out, "gains.png")


def fig_robustness(s: Study, out: pathlib.Path) -> pathlib.Path | None:
    """RMSE (successful flights) and success rate against intensity."""
    rows = s.part("sweep")
    if not rows:
        return None
    xs = sorted({r["intensity"] for r in rows})
    fig, (a1, a2) = _new("robustness.png")
    for c in s.controllers:
        med, rate = [], []
        for x in xs:
            rs = [r for r in rows if r["controller"] == c and r["intensity"] == x]
            ok = [r["rmse_m"] for r in rs if r["success"]]
            med.append(_median(ok) * 100 if ok else float("nan"))
            rate.append(100 * len(ok) / max(1, len(rs)))
        a1.plot(xs, med, ms=4, label=c, **_line(s.controllers, c))
        a2.plot(xs, rate, ms=4, label=c, **_line(s.controllers, c))
    scenario = rows[0]["scenario"]
    _plain_log(a1)
    a1.set_xlabel("disturbance intensity [x preset]")
    a1.set_ylabel("RMSE of successful flights [cm]")
    a1.set_title(f"Tracking error ({scenario})")
    a2.set_xlabel("disturbance intensity [x preset]")
    a2.set_ylabel("success rate [%]")
    a2.axhline(100 * SWEEP_LIMIT, color=STYLE["reference"], ls=":", lw=1.0, label=f"{100 * SWEEP_LIMIT:g} % (the limit's threshold)")
    a2.set_ylim(-5, 105)
    a2.set_title("Success (no crash, no geofence breach)")
    for a in (a1, a2):
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=7)
    return _save(fig, out, "robustness.png")


def fig_monte_carlo(s: Study, out: pathlib.Path) -> pathlib.Path | None:
    """RMSE box plots and success rates of the parameter Monte Carlo."""
    rows = s.part("monte_carlo")
    if not rows:
        return None
    cs = [c for c in s.controllers if s.part("monte_carlo", c)]
    fig, (a1, a2) = _new("monte_carlo.png")
    data = [[100 * r["rmse_m"] for r in s.part("monte_carlo", c)] for c in cs]
    bp = a1.boxplot(data, patch_artist=True, showfliers=True, flierprops={"markersize": 3})
    for patch, c in zip(bp["boxes"], cs, strict=True):
        patch.set_facecolor(_color(s.controllers, c))
        patch.set_alpha(0.6)
    a1.set_xticks(range(1, len(cs) + 1), cs, rotation=30, ha="right")
    _plain_log(a1)
    a1.set_ylabel("RMSE [cm]")
    n_scen = len({r["scenario"] for r in rows})
    a1.set_title(f"RMSE over {len(data[0])} draws on {n_scen} scenario(s), mass/inertia/k_f/k_m drawn", fontsize=9)
    a1.grid(alpha=0.3, axis="y", which="both")
    _success_bars(a2, s, "monte_carlo", cs)
    a2.set_title("Success rate (Wilson 95 %)")
    return _save(fig, out, "monte_carlo.png")


def effectiveness_bin(x: float) -> int:
    """The bin of an effectiveness ratio (0 to 4), as the Rust report's."""
    return next((i for i, e in enumerate(EFFECTIVENESS_EDGES) if x < e), len(EFFECTIVENESS_EDGES))


def effectiveness_labels() -> list[str]:
    """The bins' labels: ``< 0.8``, ``0.8-0.9``, ..., ``>= 1.25``."""
    e = EFFECTIVENESS_EDGES
    return [f"< {e[0]:g}"] + [f"{a:g}-{b:g}" for a, b in zip(e, e[1:])] + [f">= {e[-1]:g}"]


def fig_monte_carlo_regions(s: Study, out: pathlib.Path) -> pathlib.Path | None:
    """Monte Carlo failure rate per effectiveness bin (k_f/J, k_f/m), one bar group per bin."""
    rows = [r for r in s.part("monte_carlo") if r.get("torque_effectiveness") is not None]
    if not rows:
        return None
    cs = [c for c in s.controllers if any(r["controller"] == c for r in rows)]
    labels = effectiveness_labels()
    fig, axes = _new("monte_carlo_regions.png")
    width = 0.8 / max(1, len(cs))
    for ax, key, title, symbol in [(axes[0], "torque_effectiveness", "torque effectiveness", "$c = k_f / J$"),
                                   (axes[1], "thrust_effectiveness", "thrust effectiveness", "$k_f / m$")]:
        draws = [0] * len(labels)
        for r in rows:
            if r["controller"] == cs[0]:
                draws[effectiveness_bin(r[key])] += 1
        for i, c in enumerate(cs):
            fail, n = [0] * len(labels), [0] * len(labels)
            for r in rows:
                if r["controller"] == c:
                    b = effectiveness_bin(r[key])
                    n[b] += 1
                    fail[b] += not r["success"]
            rate = [100 * f / k if k else float("nan") for f, k in zip(fail, n)]
            x = np.arange(len(labels)) - 0.4 + width * (i + 0.5)
            ax.bar(x, rate, width, color=_color(s.controllers, c), label=c)
        ax.set_xticks(range(len(labels)), [f"{lab}\n({d} draws)" for lab, d in zip(labels, draws)], fontsize=8)
        ax.set_xlabel(f"{symbol} / model's [-]")
        ax.set_ylabel("failed flights [%]")
        ax.set_title(f"Monte Carlo failures by {title} {symbol}", fontsize=9)
        ax.set_ylim(0, 130)
        ax.set_yticks(range(0, 101, 20))
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=6, ncol=4, loc="upper center")
    return _save(fig, out, "monte_carlo_regions.png")


def _success_bars(ax, s: Study, part: str, cs: list[str], paper: dict[str, float] | None = None) -> None:
    rates, lo, hi = [], [], []
    for c in cs:
        rs = s.part(part, c)
        k, n = sum(r["success"] for r in rs), len(rs)
        w = wilson(k, n)
        rates.append(100 * k / max(1, n))
        lo.append(max(0.0, 100 * k / max(1, n) - 100 * w[0]))
        hi.append(max(0.0, 100 * w[1] - 100 * k / max(1, n)))
    x = np.arange(len(cs))
    ax.bar(x, rates, yerr=[lo, hi], capsize=3, color=[_color(s.controllers, c) for c in cs])
    for c, v in (paper or {}).items():
        ax.axhline(100 * v, color=STYLE["reference"], ls="--", lw=1.0, label=f"paper, {c}: {100 * v:g} %")
    if paper:
        ax.legend(fontsize=7, loc="lower right")
    ax.set_xticks(x, cs, rotation=30, ha="right")
    ax.set_ylabel("success rate [%]")
    ax.set_ylim(0, 105)
    ax.grid(alpha=0.3, axis="y")


def fig_step(s: Study, out: pathlib.Path) -> pathlib.Path | None:
    """Position-step responses (x against time)."""
    fig, ax = _new("step.png")
    drawn = False
    for c in s.controllers:
        p = s.trace("step", c)
        if p is None:
            continue
        d = read_trace(p, ["t", "p_x", "p_ref_x"])
        if not drawn:
            ax.plot(d["t"], d["p_ref_x"], color=STYLE["reference"], ls="--", lw=1.0, label="reference")
        style = _line(s.controllers, c)
        style.pop("marker")
        ax.plot(d["t"], d["p_x"], label=c, **style)
        drawn = True
    if not drawn:
        plt.close(fig)
        return None
    ax.set_xlabel("time [s]")
    ax.set_ylabel("x position [m]")
    ax.set_title("Position step response (3 m along x)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, out, "step.png")


def _paired_bars(ax, cs: list[str], ours: list[float], paper: dict[str, float], s: Study, unit: str) -> None:
    x = np.arange(len(cs))
    w = 0.4
    from matplotlib.patches import Patch

    ax.bar(x - w / 2, ours, w, color=[_color(s.controllers, c) for c in cs])
    pv = [paper.get(c, float("nan")) for c in cs]
    ax.bar(x + w / 2, pv, w, color=STYLE["paper"], edgecolor="#666666")
    ax.set_xticks(x, cs, rotation=30, ha="right")
    ax.set_ylabel(unit)
    ax.grid(alpha=0.3, axis="y")
    handles = [
        Patch(facecolor="#ffffff", edgecolor="#333333", label="ours (left, colour per controller)"),
        Patch(facecolor=STYLE["paper"], edgecolor="#666666", label="paper (right, where given)"),
    ]
    top = np.nanmax(np.asarray(list(ours) + pv, dtype=float)) if any(np.isfinite(list(ours) + pv)) else 1.0
    ax.set_ylim(0, 1.35 * top)
    ax.legend(handles=handles, fontsize=7, loc="upper right")


def fig_bars_rmse(s: Study, out: pathlib.Path) -> pathlib.Path | None:
    """RMSE relative to mpc-pid, ours against the paper's (Fig. 4)."""
    rows = s.part("euroc")
    if not rows or not s.part("euroc", "mpc-pid"):
        return None
    cs = [c for c in s.controllers if s.part("euroc", c)]
    base = _median([r["rmse_m"] for r in s.part("euroc", "mpc-pid")])
    ours = [_median([r["rmse_m"] for r in s.part("euroc", c)]) / base for c in cs]
    paper = {c: v / PAPER["rmse_m"]["mpc-pid"] for c, v in PAPER["rmse_m"].items()}
    fig, ax = _new("bars_rmse.png")
    _paired_bars(ax, cs, ours, paper, s, "RMSE / RMSE of mpc-pid [-]")
    ax.set_title(f"Position RMSE / MPC + fixed PID (median of {len(rows) // len(cs)} EuRoC flights each; Fig. 4)")
    return _save(fig, out, "bars_rmse.png")


def fig_bars_step(s: Study, out: pathlib.Path) -> pathlib.Path | None:
    """Rise and settling times, ours against the paper's (Fig. 5)."""
    if not s.part("step"):
        return None
    cs = [c for c in s.controllers if s.part("step", c)]
    fig, (a1, a2) = _new("bars_step.png")
    for ax, key, pkey, title in [(a1, "rise_time_s", "rise_s", "Rise time (10-90 %)"), (a2, "settling_time_s", "settling_s", "Settling time (5 % band)")]:
        ours = [_median([r[key] for r in s.part("step", c) if r[key] is not None]) for c in cs]
        _paired_bars(ax, cs, ours, PAPER[pkey], s, "time [s]")
        ax.set_title(title + " (Fig. 5)")
    return _save(fig, out, "bars_step.png")


def fig_bars_drr(s: Study, out: pathlib.Path) -> pathlib.Path | None:
    """Disturbance rejection ratio, ours against the paper's (Fig. 6)."""
    if not s.part("euroc"):
        return None
    cs = [c for c in s.controllers if s.part("euroc", c)]
    ours = [_median([r["drr"] for r in s.part("euroc", c) if r["drr"] is not None]) for c in cs]
    fig, ax = _new("bars_drr.png")
    _paired_bars(ax, cs, ours, PAPER["drr"], s, "DRR [-]")
    ax.set_ylim(0, 1.05)
    ax.set_title("Disturbance rejection ratio (median of the EuRoC flights; Fig. 6)")
    return _save(fig, out, "bars_drr.png")


def fig_ablation(s: Study, out: pathlib.Path) -> pathlib.Path | None:
    """The ablations against the reference hybrid (Fig. 7)."""
    ref = "hybrid" if s.part("euroc", "hybrid") else "hybrid-fixed"
    abl = [c for c in ["hybrid-fixed", "hybrid-no-smdob", "hybrid-no-hinf"] if c != ref and s.part("euroc", c)]
    if not s.part("euroc", ref) or not abl:
        return None
    fig, (a1, a2) = _new("ablation.png")
    for ax, key, pkey, label, title in [
        (a1, "rmse_m", "ablation_rmse", "RMSE", "RMSE"),
        (a2, "attitude_osc", "ablation_osc", "att. oscillation", "Attitude oscillation"),
    ]:
        base = _median([r[key] for r in s.part("euroc", ref)])
        ours = [_median([r[key] for r in s.part("euroc", c)]) / base for c in abl]
        _paired_bars(ax, abl, ours, PAPER[pkey], s, f"{label} / {ref} [-]")
        ax.axhline(1.0, color=STYLE["reference"], lw=0.8, ls=":")
        ax.set_title(f"{title} / {ref} (Fig. 7)")
    return _save(fig, out, "ablation.png")


def fig_urban(s: Study, out: pathlib.Path) -> pathlib.Path | None:
    """Urban-canyon success rates with Wilson intervals (Fig. 8)."""
    rows = s.part("urban_canyon")
    if not rows:
        return None
    cs = [c for c in s.controllers if s.part("urban_canyon", c)]
    fig, ax = _new("urban_canyon.png")
    _success_bars(ax, s, "urban_canyon", cs, PAPER["urban_success"])
    ax.set_title(f"Urban canyon: success over {len(s.part('urban_canyon', cs[0]))} seeds (Wilson 95 %; Fig. 8)")
    return _save(fig, out, "urban_canyon.png")


ALL = [
    fig_path3d,
    fig_position_error,
    fig_gains,
    fig_robustness,
    fig_monte_carlo,
    fig_monte_carlo_regions,
    fig_step,
    fig_bars_rmse,
    fig_bars_step,
    fig_bars_drr,
    fig_ablation,
    fig_urban,
]


def draw_all(folder: pathlib.Path) -> list[pathlib.Path]:
    """Draw every figure the study's rows and traces allow into ``folder/figures``."""
    plt.rcParams.update({"font.size": STYLE["font.size"]})
    s = Study(folder)
    out = folder / "figures"
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for f in ALL:
        p = f(s, out)
        if p is not None:
            written.append(p)
    return written


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(prog="quadgain-figures", description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", type=pathlib.Path, help="the --out folder of quadgain evaluate")
    args = ap.parse_args(argv)
    if not (args.folder / "rows.json").exists():
        print(f"error: {args.folder / 'rows.json'} not found: run `quadgain evaluate --out {args.folder}` first", file=sys.stderr)
        return 2
    written = draw_all(args.folder)
    missing = sorted(set(FIGURES) - {p.name for p in written})
    for p in written:
        print(p)
    if missing:
        print(f"note: not drawn (the study has no data for them): {', '.join(missing)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
