"""MPC solve time: the Rust MPC's `solve` versus the Python `clarabel` package on the same QPs.

The Rust example `mpc_bench` flies (or replays) a closed loop, times every `Mpc::solve` and
records each QP (constant `P`, `A(psi) = a_const + cos(psi) a_cos + sin(psi) a_sin`, per-step
`q`, `b`) with the MPC's solution `z`. This script then solves the same QPs with Python
Clarabel in the same run, with the same settings, through Clarabel's data-update path
(`solver.update(q=..., b=..., A=...)` then `solver.solve()`, as the Rust MPC does), and compares.

QP source: ``--source flight`` (default: the real closed loop, ``FlightLoop`` with
``hybrid-fixed``, ``eval::config_for``, alpha = 0, on the built-in ``V1_02_medium``, seeds
``scenario.seed + i`` until ``--steps`` MPC steps are recorded; each step's MPC inputs and the
MPC's memory from before the step are replayed in a fresh ``Mpc``, restoring the memory before
each timed solve, so the timed QPs are exactly the flight's: ``replay_max_qp_diff`` = 0),
``--source synthetic`` (lemniscate flight on the nonlinear translational model) or
``--source replay --replay INPUTS.json`` (recorded MPC inputs; format in
``rust/control/examples/mpc_bench.rs``). ``--record FILE`` skips the Rust run and reuses a QP
recording. Python Clarabel solves every recorded QP (``python_samples``).

QP sources flown by default (``--source flight --sources nominal,wind8,regulator``; each one
recorded, timed and solved by Python Clarabel, figures under ``sources.<name>``):

- ``nominal``: ``V1_02_medium``, ``hybrid-fixed`` (the earlier default source);
- ``wind8``: ``V2_03_difficult`` with ``intensity_scale`` 8, ``hybrid-fixed`` (strong wind: the
  constraints bind in about 80 % of the steps);
- ``regulator``: ``V1_02_medium``, ``hybrid`` flown by the random-weight fixture regulator
  ``rust/nn/tests/fixtures/model.json`` (the rougher gains of an untrained network).

Per source: ``p50_us``, ``p99_us``, ``max_us`` (whole step), ``tiers`` (count, share, p50, p99,
max and iterations per tier: ``fast_path``, ``active_set``, ``solved`` = Clarabel,
``budget_exceeded``, ...), ``kkt_failures`` (accepted active-set solutions failing an
independent re-check; must be 0), ``vs_clarabel_*`` (tiers 1-2 against the forced Rust Clarabel
replay: max ``|z - z_c|`` and relative objective difference ``|J - J_c| / (1 + |J_c|)``) and the
same against Python Clarabel (``max_solution_diff_tiers``, ``max_rel_objective_diff_tiers``).
``--repeats K`` times each recorded step K times and keeps the fastest (filters preemptions on
a loaded machine; the results are the same).

Keys: ``p50_us``, ``p99_us``, ``max_us`` (Rust `solve`, whole step), ``fast_path_rate``,
``python_clarabel_p50_us`` (Python `solve()` wall time), ``speedup_p50`` (Python p50 / Rust p50),
``max_solution_diff`` (max |z_python - z_rust|, infinity norm over all QPs), plus details:
``rust_clarabel_forced_*`` is the same QPs with the fast paths off (Rust Clarabel on every QP;
for ``flight`` a second replay in the same Rust run, otherwise a second run with ``--force-clarabel``).
"""

from __future__ import annotations

import json
import os
import pathlib
import tempfile
import time

import numpy as np

from common import cargo_example_json


def add_arguments(parser) -> None:
    """Options of the MPC benchmark."""
    parser.add_argument("--source", choices=["flight", "synthetic", "replay"], default="flight")
    parser.add_argument("--scenario", default="V1_02_medium", help="built-in scenario flown (flight)")
    parser.add_argument("--controller", default="hybrid-fixed", help="controller flown (flight)")
    parser.add_argument("--replay", help="recorded MPC inputs (JSON) for --source replay")
    parser.add_argument("--steps", type=int, default=5000, help="MPC solves")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--omega", type=float, default=1.0, help="lemniscate rate, rad/s (synthetic)")
    parser.add_argument("--record", help="existing QP recording to reuse (skips the Rust run)")
    parser.add_argument("--keep-record", help="write the QP recording here and keep it (one source)")
    parser.add_argument("--sources", default="nominal,wind8,regulator",
                        help=f"flight sources, comma separated, of: {', '.join(SOURCES)} (--source flight)")
    parser.add_argument("--repeats", type=int, default=1, help="timings per recorded step, fastest kept")


#: The flight QP sources: extra ``mpc_bench`` arguments.
SOURCES = {
    "nominal": ["--scenario", "V1_02_medium", "--controller", "hybrid-fixed"],
    "wind8": ["--scenario", "V2_03_difficult", "--controller", "hybrid-fixed", "--intensity-scale", "8"],
    "regulator": ["--scenario", "V1_02_medium", "--controller", "hybrid",
                  "--regulator", "rust/nn/tests/fixtures/model.json"],
}


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if values else float("nan")


def _solve_python(record: dict) -> dict:
    import clarabel
    from scipy import sparse

    s = record["structure"]
    n, m = s["n"], s["m"]
    p = s["p"]
    P = sparse.csc_matrix((p["nzval"], p["rowval"], p["colptr"]), shape=(n, n))
    a_const, a_cos, a_sin = (np.asarray(s[k]) for k in ("a_const", "a_cos", "a_sin"))
    settings = clarabel.DefaultSettings()
    for key, value in record["settings"].items():
        setattr(settings, key, value)
    cones = [clarabel.NonnegativeConeT(s["nonnegative_cone"])]

    solver = None
    times, iterations, diffs, diffs_clarabel, diffs_tiers, rel_j_tiers = [], [], [], [], [], []
    statuses: dict[str, int] = {}
    for step in record["steps"]:
        c, sn = np.cos(step["yaw"]), np.sin(step["yaw"])
        a_nz = a_const + c * a_cos + sn * a_sin
        q, b = step["q"], step["b"]
        if solver is None:
            A = sparse.csc_matrix((a_nz, s["a_rowval"], s["a_colptr"]), shape=(m, n))
            solver = clarabel.DefaultSolver(P, np.asarray(q), A, np.asarray(b), cones, settings)
        else:
            solver.update(q=list(q), b=list(b), A=a_nz.tolist())
        t0 = time.perf_counter()
        sol = solver.solve()
        times.append((time.perf_counter() - t0) * 1e6)
        iterations.append(sol.iterations)
        statuses[str(sol.status)] = statuses.get(str(sol.status), 0) + 1
        x, z = np.asarray(sol.x), np.asarray(step["z"])
        diff = float(np.max(np.abs(x - z)))
        diffs.append(diff)
        if step["status"] in ("FastPath", "ActiveSet"):
            if str(sol.status) == "Solved":
                diffs_tiers.append(diff)
                qv = np.asarray(q)
                j_py = 0.5 * x @ (P @ x + P.T @ x - P.diagonal() * x) + qv @ x
                j_rs = 0.5 * z @ (P @ z + P.T @ z - P.diagonal() * z) + qv @ z
                rel_j_tiers.append(abs(j_rs - j_py) / (1.0 + abs(j_py)))
        elif step["status"] in ("Solved", "AlmostSolved"):
            diffs_clarabel.append(diff)
    return {
        "python_clarabel_p50_us": _percentile(times, 50),
        "python_clarabel_p99_us": _percentile(times, 99),
        "python_clarabel_mean_iterations": float(np.mean(iterations)),
        "python_statuses": statuses,
        "max_solution_diff": max(diffs),
        "max_solution_diff_clarabel_steps": max(diffs_clarabel) if diffs_clarabel else 0.0,
        "p99_solution_diff": _percentile(diffs, 99),
        "max_solution_diff_tiers": max(diffs_tiers) if diffs_tiers else 0.0,
        "max_rel_objective_diff_tiers": max(rel_j_tiers) if rel_j_tiers else 0.0,
        "python_samples": len(times),
    }


def _run_one(args, extra: list[str], keep: str | None) -> dict:
    """Record and time one QP source in Rust, then solve its QPs with Python Clarabel."""
    rust: dict = {}
    tmp = None
    if args.record:
        path = pathlib.Path(args.record)
    else:
        if keep:
            path = pathlib.Path(keep).resolve()
        else:
            tmp = tempfile.NamedTemporaryFile(prefix="mpc_qps_", suffix=".json", delete=False)
            tmp.close()
            path = pathlib.Path(tmp.name)
        common_args = ["--source", args.source, *extra, "--steps", str(args.steps), "--seed", str(args.seed),
                       "--repeats", str(args.repeats)]
        rust = cargo_example_json("quadgain-control", "mpc_bench", *common_args, "--record", str(path))
        # the same QPs with the fast paths off: Rust Clarabel on every QP (same engine as Python)
        if "clarabel_forced_p50_us" in rust:
            for key in ("p50_us", "p99_us", "max_us", "mean_iterations", "max_z_diff"):
                rust[f"rust_clarabel_forced_{key}"] = rust.pop(f"clarabel_forced_{key}")
        else:
            forced = cargo_example_json("quadgain-control", "mpc_bench", *common_args, "--force-clarabel")
            for key in ("p50_us", "p99_us", "max_us"):
                rust[f"rust_clarabel_forced_{key}"] = forced[key]
            rust["rust_clarabel_forced_mean_iterations"] = forced["clarabel_mean_iterations"]
    try:
        record = json.loads(path.read_text())
    finally:
        if tmp is not None:
            os.unlink(path)
    py = _solve_python(record)
    out = {f"rust_{k}" if k in ("source", "record") else k: v for k, v in rust.items()}
    out.pop("rust_record", None)
    out.update(py)
    if "p50_us" in out:
        out["speedup_p50"] = py["python_clarabel_p50_us"] / out["p50_us"]
        forced_p50 = out.get("rust_clarabel_forced_p50_us")
        if forced_p50:
            out["speedup_p50_clarabel_forced"] = py["python_clarabel_p50_us"] / forced_p50
    out["qps"] = len(record["steps"])
    return out


def run(args) -> dict:
    """Record, time and compare each QP source; the first source's figures also at top level."""
    if args.source == "flight" and not args.record:
        names = [n.strip() for n in args.sources.split(",") if n.strip()]
        unknown = [n for n in names if n not in SOURCES]
        if unknown or not names:
            raise SystemExit(f"--sources: unknown {unknown}, choose from {', '.join(SOURCES)}")
        sources = {n: _run_one(args, SOURCES[n], args.keep_record if len(names) == 1 else None) for n in names}
    else:
        if args.source == "replay":
            extra = ["--replay", str(pathlib.Path(args.replay).resolve())]
        elif args.source == "flight":
            extra = ["--scenario", args.scenario, "--controller", args.controller]
        else:
            extra = ["--omega", str(args.omega)]
        sources = {args.source: _run_one(args, extra, args.keep_record)}
    first = next(iter(sources.values()))
    out = {k: v for k, v in first.items() if not isinstance(v, dict)}
    out["sources"] = sources
    out["cpu_load_1min"] = os.getloadavg()[0]
    out["cpu_count"] = os.cpu_count()
    return out
