"""The evaluation study (Monte Carlo flights, sweeps, ...) from Python, on one machine or on Ray.

The study itself is Rust (``quadgain_env::study``; ``quadgain evaluate`` is its CLI). Through
``quadgain._core`` it is three functions: ``study_plan`` (the study's flights as JSON jobs, each
with a stable ``id`` and a ``part``), ``fly_study_jobs`` (one JSON row per job, a row depending
only on its job) and ``write_study_report`` (tables and ``rows.json`` from rows). :func:`fly`
flies a plan either in one process (``threads``) or as Ray tasks (``ray``); the command line
is ``quadgain-study`` (:mod:`training.cli.study`), which writes the same report either way.

On Ray each task flies ``RayRun.per_task`` jobs on one thread and returns their rows; the
driver writes each task's rows to the shard folder as soon as they are back, so an interrupted
study resumes where it stopped (same arguments). The rows are assembled in plan order:
identical to the single-process run's, except the MPC solve-time fields
(:data:`TIMING_FIELDS`), which measure the machine that flew.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import re
from typing import Any

from quadgain import _core
from tqdm import tqdm

from training.distributed.shards import (
    RayRun,
    Shard,
    ShardStore,
    pack_export,
    run_shards,
    split_items,
    unpack_export,
)
from training.files import atomic_write, read_bounded

#: Largest study spec file read (as the Rust CLI: ``MAX_SPEC_FILE_BYTES``).
MAX_SPEC_FILE_BYTES = 1 << 20
#: Row fields that are wall-clock measurements of the flying machine, not results of the job:
#: they differ between any two runs and are left out when rows are compared.
TIMING_FIELDS = ("mpc_p50_us", "mpc_p99_us", "mpc_max_us")


def plan(spec: dict | None = None, quick: bool = False) -> list[str]:
    """The study's jobs (JSON strings, plan order) for ``spec`` (default: built-in / quick)."""
    return list(_core.study_plan(None if spec is None else json.dumps(spec), quick))


def comparable(row: str | dict) -> dict:
    """A row without :data:`TIMING_FIELDS` (what must be identical between runs)."""
    r = json.loads(row) if isinstance(row, str) else dict(row)
    return {k: v for k, v in r.items() if k not in TIMING_FIELDS}


def job_id(job: str) -> str:
    """The ``id`` of a JSON job."""
    return str(json.loads(job)["id"])


def fly(
    jobs: list[str],
    regulator: str | os.PathLike[str] | None = None,
    threads: int = 2,
    ray: RayRun | None = None,
    progress: bool = True,
) -> list[str]:
    """Fly ``jobs``; one JSON row per job, in job order.

    Args:
        jobs: JSON jobs from :func:`plan`.
        regulator: Export of the regulator for the adaptive controllers.
        threads: Rust threads of the single-process run.
        ray: Fly on Ray instead (shards, tasks, retries:
            :class:`training.distributed.shards.RayRun`).
        progress: Show a tqdm bar.

    Returns:
        The rows.
    """
    if ray is None:
        return list(_core.fly_study_jobs(list(jobs), None if regulator is None else str(regulator), threads))
    ids = [job_id(j) for j in jobs]
    if len(set(ids)) != len(ids):
        raise ValueError("the jobs' ids repeat: a study plan has unique ids")
    by_id = dict(zip(ids, jobs, strict=True))
    files = pack_export(regulator)
    config = {
        "kind": "study", "jobs_sha256": hashlib.sha256("\n".join(jobs).encode()).hexdigest(),
        "regulator_sha256": None if files is None
        else hashlib.sha256(b"".join(v for _, v in sorted(files.items()))).hexdigest(),
    }
    if ray.shards is None:
        raise ValueError("flying on Ray needs a shard folder (RayRun.shards)")
    store = ShardStore(ray.shards, config, ".json", lambda p, s: _shard_rows(p, s, store.fingerprint) is not None,
                       overwrite=ray.overwrite)
    shards = split_items(ids, ray.per_task, _shard_key)
    shared: dict[str, Any] = {}

    def args(s: Shard) -> tuple:
        if "regulator" not in shared:
            shared["regulator"] = None if files is None else ray.ray().put(files)
        return ([by_id[i] for i in s.items], shared["regulator"], store.fingerprint)

    bar = tqdm(total=len(jobs), desc="study", unit="flight", disable=not progress, leave=False)
    ray.stats = run_shards(shards, ray.wrap(study_shard_task), args, store, address=ray.address, workers=ray.workers,
                           max_retries=ray.max_retries, progress=lambda s: bar.update(len(s.items)))
    bar.close()
    rows: list[str] = []
    for s in shards:
        got = _shard_rows(store.path(s), s, store.fingerprint)
        if got is None:
            raise RuntimeError(f"{store.path(s)}: shard vanished or changed during the run")
        rows.extend(got)
    return rows


def study_shard_task(jobs: list[str], regulator_files: dict[str, bytes] | None, run_fingerprint: str) -> bytes:
    """The Ray task: fly one shard of jobs on one thread; the shard file (JSON) as bytes."""
    rows = list(_core.fly_study_jobs(jobs, unpack_export(regulator_files), 1))
    record = {"fingerprint": run_fingerprint, "ids": [job_id(j) for j in jobs], "rows": rows}
    return (json.dumps(record) + "\n").encode()


def _shard_rows(path: pathlib.Path, shard: Shard, run_fingerprint: str) -> list[str] | None:
    """The rows of a finished shard of this run, or None if the file is not one."""
    try:
        record = json.loads(path.read_text())
        rows = record["rows"]
        ok = (record["fingerprint"] == run_fingerprint and record["ids"] == list(shard.items)
              and [str(json.loads(r)["id"]) for r in rows] == list(shard.items))
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return rows if ok else None


def _shard_key(ids: tuple[str, ...]) -> str:
    digest = hashlib.sha256("\n".join(ids).encode()).hexdigest()[:10]
    first = re.sub(r"[^A-Za-z0-9_.-]+", "_", ids[0])[:48]
    return f"{first}-n{len(ids)}-{digest}"


def read_spec(path: str | os.PathLike[str]) -> dict:
    """A study spec JSON file, read bounded (:data:`MAX_SPEC_FILE_BYTES`)."""
    return json.loads(read_bounded(path, MAX_SPEC_FILE_BYTES))


def write_report(rows: list[str], out: str | os.PathLike[str], inputs: list[str]) -> pathlib.Path:
    """The study's tables and ``rows.json`` (``_core.write_study_report``), plus ``rows.jsonl``.

    Args:
        rows: The flown rows, in plan order.
        out: The report folder (created).
        inputs: Files the study read (spec, regulator), recorded in the report.

    Returns:
        The folder.
    """
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _core.write_study_report(rows, str(out), inputs)
    atomic_write(out / "rows.jsonl", lambda f: f.write("".join(r + "\n" for r in rows).encode()))
    return out
