"""Regulator inference latency: pure-Rust ``quadgain-nn`` vs PyTorch, same weights and inputs.

Batch 1, window 16, the Table-2 network, one thread on both sides. A randomly initialised
model is exported with :func:`training.export.export`; PyTorch's outputs on random windows are
passed to the Rust example ``nn_bench``, which reports its latency and the max abs
difference of its alpha from PyTorch's. The same export is then flown by the benchmark binary (cargo profile `perf`)
(``quadgain bench nn --regulator``, built first): the latency of a whole control period
(regulator forward + MPC + 25 PID/SMDOB steps + 50 RK4 physics steps) over a V1_02_medium
flight of the ``hybrid`` controller gives ``control_step_p50_us`` / ``control_step_p99_us``.
The same export also flies the strong-wind flight (``V2_03_difficult`` at ``intensity_scale`` 8,
``--wind-scenario`` / ``--wind-intensity``), where the MPC's constraints bind: its figures are
``wind_control_step_*``, with the MPC's per-tier counts (``*mpc_counters``).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import tempfile
import time

import numpy as np
import torch
from common import PROFILE, ROOT, binary, cargo_example_json
from safetensors.torch import save_file

from training.export import export, random_windows
from training.model import build_model


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Benchmark options.

    Args:
        parser: The sub-parser of ``run.py nn``.
    """
    parser.add_argument("--seed", type=int, default=0, help="model initialisation seed")
    parser.add_argument("--windows", type=int, default=256, help="distinct input windows")
    parser.add_argument("--rust-iters", type=int, default=20000, help="timed Rust calls")
    parser.add_argument("--torch-iters", type=int, default=3000, help="timed PyTorch calls")
    parser.add_argument("--scenario", default="V1_02_medium",
                        help="scenario flown for the control-period latency")
    parser.add_argument("--wind-scenario", default="V2_03_difficult",
                        help="strong-wind scenario flown for the control-period latency")
    parser.add_argument("--wind-intensity", type=float, default=8.0,
                        help="intensity_scale of the strong-wind flight (0: skip it)")
    parser.add_argument("--flight-repeats", type=int, default=2,
                        help="extra identical flights (MPC budget off) for the fastest time per period")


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


def _control_step(manifest: pathlib.Path, scenario: str, intensity: float | None = None, repeats: int = 0) -> dict:
    """Run ``quadgain bench nn`` (the benchmark binary, built first) on an export.

    Args:
        manifest: The export's ``.json`` manifest.
        scenario: Built-in scenario flown by the ``hybrid`` controller.
        intensity: ``intensity_scale`` of the scenario's disturbances (``None``: as defined).
        repeats: Extra flights without the MPC budget (identical), for ``control_step_fastest_*``:
            the fastest time of each period over them, which filters preemptions.

    Returns:
        The binary's JSON figures (``control_step_p50_us``, ``control_step_p99_us``, ...).
    """
    cmd = [str(binary()), "bench", "nn", "--regulator", str(manifest),
           "--scenario", scenario]
    if intensity is not None:
        cmd += ["--intensity-scale", str(intensity)]
    if repeats:
        cmd += ["--repeats", str(repeats)]
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def run(args: argparse.Namespace) -> dict:
    """Run both sides and return the figures.

    Args:
        args: Parsed options (see :func:`add_arguments`).

    Returns:
        ``rust_p50_us``, ``rust_p99_us``, ``torch_p50_us``, ``torch_p99_us``,
        ``speedup_p50`` (torch / rust), ``max_abs_diff``, ``control_step_p50_us``,
        ``control_step_p99_us`` (whole control period in the binary, same export) and context
        figures.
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
        loop = _control_step(manifest, args.scenario, repeats=args.flight_repeats)
        wind = (_control_step(manifest, args.wind_scenario, args.wind_intensity, args.flight_repeats)
                if args.wind_intensity > 0 else None)
    torch_p50 = float(np.percentile(torch_us, 50))
    extra = {}
    if wind is not None:
        extra = {
            "wind_control_step_p50_us": wind["control_step_p50_us"],
            "wind_control_step_p99_us": wind["control_step_p99_us"],
            "wind_control_step_max_us": wind["control_step_max_us"],
            "wind_control_steps": wind["control_steps"],
            "wind_control_step_scenario": f"{args.wind_scenario} x{args.wind_intensity:g}",
            "wind_flight_status": wind.get("flight_status"),
            "wind_mpc_counters": wind.get("mpc_counters"),
            "wind_control_step_fastest_p50_us": wind.get("control_step_fastest_p50_us"),
            "wind_control_step_fastest_p99_us": wind.get("control_step_fastest_p99_us"),
            "wind_control_step_fastest_max_us": wind.get("control_step_fastest_max_us"),
        }
    return {
        "rust_p50_us": rust["rust_p50_us"],
        "rust_p99_us": rust["rust_p99_us"],
        "torch_p50_us": torch_p50,
        "torch_p99_us": float(np.percentile(torch_us, 99)),
        "speedup_p50": torch_p50 / rust["rust_p50_us"],
        "max_abs_diff": rust["max_abs_diff"],
        "rust_simd": rust["simd"],
        "windows": args.windows,
        "control_step_p50_us": loop["control_step_p50_us"],
        "control_step_p99_us": loop["control_step_p99_us"],
        "control_step_max_us": loop["control_step_max_us"],
        "control_steps": loop["control_steps"],
        "control_step_scenario": args.scenario,
        "mpc_counters": loop.get("mpc_counters"),
        "control_step_fastest_p50_us": loop.get("control_step_fastest_p50_us"),
        "control_step_fastest_p99_us": loop.get("control_step_fastest_p99_us"),
        "control_step_fastest_max_us": loop.get("control_step_fastest_max_us"),
        "control_step_fastest_of": args.flight_repeats,
        "cargo_profile": PROFILE,
        **extra,
    }
