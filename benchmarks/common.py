"""Helpers shared by the benchmark scripts: locating the repo, building and running Rust."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parent.parent

# The cargo profile every Rust figure is measured with: `perf` (fat LTO, one codegen unit; see
# Cargo.toml). QUADGAIN_BENCH_PROFILE=release measures what `make demo` and `make test` build.
PROFILE = os.environ.get("QUADGAIN_BENCH_PROFILE", "perf")


def binary() -> pathlib.Path:
    """Build (or bring up to date) the ``quadgain`` binary in :data:`PROFILE`; return its path."""
    subprocess.run(["cargo", "build", "--profile", PROFILE, "--quiet", "-p", "quadgain-deploy"], cwd=ROOT, check=True)
    return ROOT / "target" / PROFILE / "quadgain"


def cargo_example_json(package: str, example: str, *args: str) -> dict:
    """Build (in :data:`PROFILE`) and run a Rust example that prints one JSON object; return it."""
    cmd = ["cargo", "run", "--profile", PROFILE, "--quiet", "-p", package, "--example", example, "--", *args]
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return json.loads(out)
