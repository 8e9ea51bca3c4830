"""Helpers shared by the benchmark scripts: locating the repo, building and running Rust."""

from __future__ import annotations

import json
import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parent.parent


def cargo_example_json(package: str, example: str, *args: str) -> dict:
    """Build (release) and run a Rust example that prints one JSON object; return it."""
    cmd = ["cargo", "run", "--release", "--quiet", "-p", package, "--example", example, "--", *args]
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return json.loads(out)
