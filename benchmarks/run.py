#!/usr/bin/env python3
"""The one entry point of every quadgain benchmark.

Usage::

    python benchmarks/run.py <name> [--json]
    python benchmarks/run.py --list

Run as a script: Python puts this folder first on the import path, so the benchmarks import
each other (``common``) by name, and the project's packages (``quadgain``, ``training``) come
from the install (``make install`` / ``maturin develop``).

Each benchmark lives in ``benchmarks/bench_<name>.py`` and defines ``run(args) -> dict``
(a flat JSON object of figures) and optionally ``add_arguments(parser)``. Figures are
medians unless a key says otherwise; ratios are always against a reference measured in
the same run.
"""

from __future__ import annotations

import argparse
import importlib
import json
import pathlib

HERE = pathlib.Path(__file__).resolve().parent


def available() -> list[str]:
    """Names of the benchmarks found beside this script."""
    return sorted(p.stem.removeprefix("bench_") for p in HERE.glob("bench_*.py"))


def main(argv: list[str] | None = None) -> int:
    """Run one benchmark (or all) and print its figures."""
    names = available()
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("name", nargs="?", choices=names, help="benchmark to run")
    parser.add_argument("--json", action="store_true", help="print one JSON object of figures")
    parser.add_argument("--list", action="store_true", help="list the benchmarks and exit")
    parser.add_argument("--all", action="store_true", help="run every benchmark")
    known, rest = parser.parse_known_args(argv)
    if known.list:
        print("\n".join(names))
        return 0
    if not known.all and known.name is None:
        parser.error(f"name a benchmark: one of {', '.join(names)}")
    results = {}
    for name in names if known.all else [known.name]:
        module = importlib.import_module(f"bench_{name}")
        sub = argparse.ArgumentParser(prog=f"run.py {name}")
        if hasattr(module, "add_arguments"):
            module.add_arguments(sub)
        args = sub.parse_args(rest)
        results[name] = module.run(args)
    out = results if known.all else results[known.name]
    if known.json:
        print(json.dumps(out, indent=2, sort_keys=True))
    else:
        for name, figures in results.items():
            print(f"== {name}")
            for key, value in figures.items():
                print(f"  {key}: {value}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
