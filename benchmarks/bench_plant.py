"""Plant benchmark: median cost of one RK4 plant step, one World step with the
V2_03_difficult disturbances, and of one simulated second (1 kHz physics).

Wraps the Rust example ``rust/sim/examples/plant_bench.rs`` (built in release mode).
"""

from __future__ import annotations

import argparse

from common import cargo_example_json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of this benchmark."""
    parser.add_argument("--batches", type=int, default=31, help="timed batches of 10k steps (median reported)")


def run(args: argparse.Namespace) -> dict:
    """Run the example and return its figures (ns per step, us per simulated second)."""
    return cargo_example_json("quadgain-sim", "plant_bench", "--batches", str(args.batches))
