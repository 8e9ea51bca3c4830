"""Closed-loop real-time factor of every controller (one core), from the benchmark binary (cargo profile `perf`).

``python benchmarks/run.py loop --json`` -> ``{"rtf": {controller: simulated s per wall s}, ...}``
(medians over ``--repeats`` flights of ``--scenario``). The adaptive controllers fly the
regulator given by ``--regulator`` (default: the committed random-weight parity fixture,
which costs the same as a trained network of the same shape).
"""

from __future__ import annotations

import json
import subprocess

from common import PROFILE, ROOT, binary

FIXTURE = ROOT / "rust/nn/tests/fixtures/model.json"


def add_arguments(parser):
    """Benchmark options."""
    parser.add_argument("--scenario", default="V1_02_medium")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--regulator", default=str(FIXTURE))


def run(args) -> dict:
    """Build the binary (profile :data:`common.PROFILE`) and run ``quadgain bench loop``."""
    cmd = [
        str(binary()),
        "bench",
        "loop",
        "--scenario",
        args.scenario,
        "--repeats",
        str(args.repeats),
        "--regulator",
        args.regulator,
    ]
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True, env={"RAYON_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"}).stdout
    return {**json.loads(out), "cargo_profile": PROFILE}
