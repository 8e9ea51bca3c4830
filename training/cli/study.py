"""``quadgain-study``: the evaluation study's flights in one process or on Ray, and its report.

Commands::

    quadgain-study --out runs/study --quick                          # one process
    quadgain-study --out runs/study --quick --ray                    # local Ray
    quadgain-study --out runs/study --spec study.json --ray auto --flights-per-task 8
    quadgain-study --out runs/study --quick --regulator runs/imit    # another regulator

Without ``--regulator`` the adaptive controllers fly the shipped regulator (as
``quadgain evaluate`` does). With ``--ray`` each task flies ``--flights-per-task`` jobs on one
thread; finished tasks' rows go to ``--shards`` (default ``OUT/shards/``) at once, so an
interrupted study resumes where it stopped (same arguments). The report (tables, ``rows.json``,
``rows.jsonl``) is the single-process one either way (:mod:`training.study`).
"""

from __future__ import annotations

import argparse
import json
import pathlib

from training import study
from training.cli.args import add_ray_arguments, ray_run


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(prog="quadgain-study", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, help="report folder (rows.json, tables)")
    parser.add_argument("--spec", help="study spec JSON file (default: the built-in study)")
    parser.add_argument("--quick", action="store_true", help="the quick preset (without --spec)")
    parser.add_argument("--regulator", help="export of the regulator flown by the adaptive controllers "
                        "(default: the shipped one)")
    parser.add_argument("--threads", type=int, default=2, help="Rust threads (single process)")
    parser.add_argument("--no-progress", action="store_true")
    ray = add_ray_arguments(parser, work="fly", per_task_flag="--flights-per-task", items="flights",
                            shards="OUT/shards/")
    ray.add_argument("--overwrite", action="store_true", help="(--ray) replace a shard folder of other settings")
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out)
    run = ray_run(args, out / "shards", args.overwrite)  # a missing Ray is named before any work
    if args.spec and args.quick:
        parser.error("--spec and --quick are exclusive")
    jobs = study.plan(study.read_spec(args.spec) if args.spec else None, args.quick)
    rows = study.fly(jobs, args.regulator, args.threads, run, progress=not args.no_progress)
    study.write_report(rows, out, [p for p in (args.spec, args.regulator) if p])
    summary = {"flights": len(rows), "regulator": args.regulator or "shipped", "out": str(out)}
    if run is not None and run.stats is not None:
        summary["ray"] = run.stats.summary()
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
