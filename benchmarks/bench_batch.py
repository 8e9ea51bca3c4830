"""Regulator forward pass per window: one batched call for N windows against N single calls.

``python benchmarks/run.py batch --json``: the Rust forward pass behind
``quadgain.load_regulator`` on random windows, medians of ``--repeats`` timings of ``--calls``
calls each, microseconds per window. Both paths in the same run, so the ratio is the figure
(``batched_over_single``); it answers whether batching windows across envs makes a learned
regulator cheaper to evaluate (benchmarks/RESULTS.md, issue 12).
"""

from __future__ import annotations

import time

import numpy as np

import quadgain


def add_arguments(parser) -> None:
    """``--regulator`` (default: the shipped one), ``--sizes``, ``--calls``, ``--repeats``."""
    parser.add_argument("--regulator", default=None, help="export to time (default: the shipped regulator)")
    parser.add_argument("--sizes", default="1,8,32,64", help="windows per batched call, comma list")
    parser.add_argument("--calls", type=int, default=20, help="calls per timing")
    parser.add_argument("--repeats", type=int, default=7, help="timings per figure (the median is reported)")


def run(args) -> dict:
    """Median microseconds per window, batched and single, per batch size."""
    reg = quadgain.load_regulator(args.regulator)
    rng = np.random.default_rng(0)
    out: dict = {"regulator": "shipped" if args.regulator is None else str(args.regulator)}
    for n in (int(x) for x in args.sizes.split(",")):
        windows = rng.normal(size=(n, reg.window, reg.features)).astype(np.float32)
        batched, single = [], []
        for _ in range(args.repeats):
            t = time.perf_counter()
            for _ in range(args.calls):
                reg(windows)
            batched.append((time.perf_counter() - t) / args.calls / n * 1e6)
            t = time.perf_counter()
            for _ in range(args.calls):
                for w in windows:
                    reg(w)
            single.append((time.perf_counter() - t) / args.calls / n * 1e6)
        b, s = float(np.median(batched)), float(np.median(single))
        out[f"n{n}"] = {"batched_us_per_window": round(b, 1), "single_us_per_window": round(s, 1),
                        "batched_over_single": round(b / s, 3)}
    return out
