"""Labels per second and flights per second on Ray (1 and 2 workers) vs one process.

``python benchmarks/run.py ray --json`` starts a local Ray instance with ``--cpus`` CPUs and
times, in the same run:

* **labels**: :func:`training.data.labels.generate` on ``--episodes`` training episodes
  of ``--duration`` s with the default oracle settings, in one process (1 and 2 Rust threads)
  and on Ray with ``--episodes-per-task`` per task and at most 1 and 2 tasks in flight
  ("workers"); figures are labels (oracle decisions) per second;
* **flights**: :func:`training.study.fly` on the first ``--flights`` Monte Carlo
  jobs of the quick study plan (all controllers but ``hybrid``, which needs a regulator), in one process (1 and 2 threads) and on Ray
  (``--flights-per-task``), in flights per second.

Every Ray run writes its shards to a fresh folder (nothing is skipped). ``identical_to_single_process``
compares every Ray result with the single-process one: all label arrays bit for bit, all row
fields but the MPC solve times (``study.TIMING_FIELDS``). ``bytes_in_per_task`` /
``bytes_out_per_task`` are what one task is sent (its pickled arguments) and returns (its shard
file), medians. Rates are medians of ``--repeats``; Ray's start-up (``ray.init``) is outside the
timings, the workers' first import of quadgain is inside them.
"""

from __future__ import annotations

import json
import pathlib
import statistics
import tempfile
import time

import numpy as np
from quadgain import _core

from training import study
from training.data import labels
from training.distributed.shards import RayRun, init_ray


def add_arguments(parser):
    """Benchmark options."""
    parser.add_argument("--episodes", type=int, default=8, help="training episodes labelled per run")
    parser.add_argument("--duration", type=float, default=3.0, help="episode length, s")
    parser.add_argument("--episodes-per-task", type=int, default=2)
    parser.add_argument("--flights", type=int, default=16, help="Monte Carlo flights per run")
    parser.add_argument("--flights-per-task", type=int, default=2)
    parser.add_argument("--cpus", type=int, default=2, help="CPUs of the local Ray instance")
    parser.add_argument("--repeats", type=int, default=3)


def _timed(fn, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def run(args) -> dict:
    """Time single-process and Ray runs of labels and flights."""
    spec = json.loads(_core.default_distribution())
    spec["duration_s"] = args.duration
    episodes = list(range(args.episodes))
    jobs = [j for j in study.plan(quick=True)  # no regulator here: hybrid (the learned alpha) is left out
            if json.loads(j)["part"] == "monte_carlo" and json.loads(j)["controller"] != "hybrid"][: args.flights]
    ray = init_ray(None, num_cpus=args.cpus)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bench-ray-"))
    out: dict = {"cpus": args.cpus, "episodes": args.episodes, "duration_s": args.duration,
                 "episodes_per_task": args.episodes_per_task, "flights": len(jobs),
                 "flights_per_task": args.flights_per_task, "repeats": args.repeats, "ray_version": ray.__version__}
    counter = iter(range(10**6))

    def labels_ray(workers: int) -> tuple[dict, RayRun]:
        run = RayRun(shards=tmp / f"labels-{next(counter)}", per_task=args.episodes_per_task, workers=workers)
        return labels.generate("train", episodes, distribution=spec, progress=False, ray=run), run

    def flights_ray(workers: int) -> tuple[list, RayRun]:
        run = RayRun(shards=tmp / f"flights-{next(counter)}", per_task=args.flights_per_task, workers=workers)
        return study.fly(jobs, ray=run, progress=False), run

    identical = True
    reference = None
    n_labels = 0
    for threads in (1, 2):
        t, got = _timed(lambda threads=threads: labels.generate("train", episodes, distribution=spec, threads=threads,
                                               progress=False), args.repeats)
        n_labels = len(got["alpha_star"])
        out[f"labels_per_s_single_process_{threads}_threads"] = round(n_labels / t, 2)
        reference = got if reference is None else reference
    for workers in (1, 2):
        t, (got, run) = _timed(lambda workers=workers: labels_ray(workers), args.repeats)
        out[f"labels_per_s_ray_{workers}_workers"] = round(n_labels / t, 2)
        same = all(np.array_equal(reference[k], got[k]) and reference[k].dtype == got[k].dtype for k in reference)
        identical &= same and sorted(reference) == sorted(got)
        stats = run.stats.summary()
        out["labels_bytes_in_per_task"] = stats["bytes_in_per_task_median"]
        out["labels_bytes_out_per_task"] = stats["bytes_out_per_task_median"]
    out["labels_per_run"] = n_labels

    rows_ref = None
    for threads in (1, 2):
        t, rows = _timed(lambda threads=threads: study.fly(jobs, threads=threads), args.repeats)
        out[f"flights_per_s_single_process_{threads}_threads"] = round(len(jobs) / t, 3)
        rows_ref = rows if rows_ref is None else rows_ref
    for workers in (1, 2):
        t, (rows, run) = _timed(lambda workers=workers: flights_ray(workers), args.repeats)
        out[f"flights_per_s_ray_{workers}_workers"] = round(len(jobs) / t, 3)
        identical &= [study.comparable(r) for r in rows] == [study.comparable(r) for r in rows_ref]
        stats = run.stats.summary()
        out["flights_bytes_in_per_task"] = stats["bytes_in_per_task_median"]
        out["flights_bytes_out_per_task"] = stats["bytes_out_per_task_median"]
    out["identical_to_single_process"] = bool(identical)
    ray.shutdown()
    return out
