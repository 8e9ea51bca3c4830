"""Regulator inference latency: pure-Rust ``quadgain-nn`` vs PyTorch, same weights and inputs.

Batch 1, window 16, the Table-2 network, one thread on both sides. A randomly initialised
model is exported with ``training/export.py``; PyTorch's outputs on random windows are
passed to the Rust example ``nn_bench``, which reports its latency and the max abs
difference of its alpha from PyTorch's.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import tempfile
import time

import numpy as np
import torch
from common import ROOT, cargo_example_json
from safetensors.torch import save_file

sys.path.insert(0, str(ROOT))
from training.export import export, random_windows  # noqa: E402
from training.model import build_model  # noqa: E402


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Benchmark options.

    Args:
        parser: The sub-parser of ``run.py nn``.
    """
    parser.add_argument("--seed", type=int, default=0, help="model initialisation seed")
    parser.add_argument("--windows", type=int, default=256, help="distinct input windows")
    parser.add_argument("--rust-iters", type=int, default=20000, help="timed Rust calls")
    parser.add_argument("--torch-iters", type=int, default=3000, help="timed PyTorch calls")


def _torch_latency(model: torch.nn.Module, x: torch.Tensor, iters: int) -> np.ndarray:
    """Per-call latency of ``model`` at batch 1, in microseconds.

    Args:
        model: The PyTorch model (eval mode).
        x: ``(N, W, F)`` windows, used round-robin.
        iters: Number of timed calls (after a warm-up of ``min(iters, 200)``).

    Returns:
        The latencies.
    """
    n = x.shape[0]
    out = np.empty(iters)
    with torch.inference_mode():
        for i in range(min(iters, 200)):
            model(x[i % n : i % n + 1])
        for i in range(iters):
            w = x[i % n : i % n + 1]
            t0 = time.perf_counter_ns()
            model(w)
            out[i] = (time.perf_counter_ns() - t0) / 1e3
    return out


def run(args: argparse.Namespace) -> dict:
    """Run both sides and return the figures.

    Args:
        args: Parsed options (see :func:`add_arguments`).

    Returns:
        ``rust_p50_us``, ``rust_p99_us``, ``torch_p50_us``, ``torch_p99_us``,
        ``speedup_p50`` (torch / rust), ``max_abs_diff`` and context figures.
    """
    torch.set_num_threads(1)
    model = build_model(seed=args.seed)
    x = random_windows(model.cfg, args.windows, model.input_mean, model.input_std, args.seed + 1)
    with torch.inference_mode():
        y = model(x).contiguous()
    torch_us = _torch_latency(model, x, args.torch_iters)
    with tempfile.TemporaryDirectory() as tmp:
        d = pathlib.Path(tmp)
        weights, manifest = export(model, d, "model")
        save_file({"inputs": x, "outputs": y}, str(d / "inputs.safetensors"))
        rust = cargo_example_json(
            "quadgain-nn", "nn_bench", str(weights), str(manifest),
            str(d / "inputs.safetensors"), str(args.rust_iters),
        )
    torch_p50 = float(np.percentile(torch_us, 50))
    return {
        "rust_p50_us": rust["rust_p50_us"],
        "rust_p99_us": rust["rust_p99_us"],
        "torch_p50_us": torch_p50,
        "torch_p99_us": float(np.percentile(torch_us, 99)),
        "speedup_p50": torch_p50 / rust["rust_p50_us"],
        "max_abs_diff": rust["max_abs_diff"],
        "rust_simd": rust["simd"],
        "windows": args.windows,
    }
