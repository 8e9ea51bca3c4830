"""Oracle labels for imitation: fly episodes of the training distribution, label them in Rust.

The labels come from ``quadgain._core.oracle_episodes`` (Rust: ``rust/env/src/oracle.rs``, a
receding-horizon CEM over ``alpha`` scored on reseeded noise futures, regularised towards 0;
episodes from ``rust/env/src/distribution.rs``). :func:`generate` drives it in chunks of
episodes with a progress bar, in one process or as Ray tasks, and returns the arrays of the
dataset format (:mod:`training.data.dataset`); the command line is ``quadgain-label``
(:mod:`training.cli.label`).

On Ray (``generate(..., ray=RayRun(...))``) the episodes are cut into tasks of
``RayRun.per_task`` episodes (one Rust thread each); each finished task's labels are written to
the shard folder at once, and a rerun with the same arguments labels only what is missing. The
arrays are the same as without Ray.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import pathlib
import sys
import zipfile
from typing import Any

import numpy as np
from quadgain import _core
from tqdm import tqdm

from training.data.dataset import FORMAT_NAME, FORMAT_VERSION, from_chunks
from training.distributed.shards import (
    RayRun,
    Shard,
    ShardStore,
    pack_export,
    run_shards,
    split_items,
    unpack_export,
)


def regulator_manifest(path: str | os.PathLike[str]) -> str:
    """An export's manifest path: ``DIR`` -> ``DIR/model.json``; files and stems unchanged."""
    p = pathlib.Path(path)
    return str(p / "model.json") if p.is_dir() else str(p)


def generate(
    split: str,
    episodes: list[int],
    *,
    distribution: dict | None = None,
    settings: dict | None = None,
    threads: int = 2,
    behaviour: str = "oracle",
    regulator: str | os.PathLike[str] | None = None,
    chunk: int | None = None,
    progress: bool = True,
    ray: RayRun | None = None,
) -> dict[str, np.ndarray]:
    """Fly and label ``episodes`` of ``split``; returns the dataset arrays (with ``metadata``).

    Args:
        split: ``train``, ``validation``, ``test`` or ``nominal``.
        episodes: Episode indices of the split.
        distribution: Distribution spec (default: ``_core.default_distribution()``).
        settings: Oracle settings, merged over the defaults.
        threads: Rust threads (the labels do not depend on it).
        behaviour: ``oracle`` (expert), ``zero`` or ``learner`` (DAgger, needs ``regulator``).
        regulator: Export directory / manifest of the learner.
        chunk: Episodes per Rust call (progress granularity); default ``2 * threads``.
        progress: Show a tqdm bar.
        ray: Run on Ray instead (:class:`training.distributed.shards.RayRun`: address, shard folder,
            episodes per task, ...); the arrays are identical to the single-process run's.

    Returns:
        The arrays of the dataset format (module docs).
    """
    spec = distribution if distribution is not None else json.loads(_core.default_distribution())
    full = json.loads(_core.default_oracle_settings())
    full.update(settings or {})
    bar = tqdm(total=len(episodes), desc=f"label {split}", unit="ep", disable=not progress, leave=False)
    if ray is not None:
        parts = _ray_parts(split, episodes, spec, full, behaviour, regulator, ray, bar)
    else:
        chunk = chunk or 2 * threads
        parts = []
        for lo in range(0, len(episodes), chunk):
            idx = episodes[lo : lo + chunk]
            parts.append(label_chunk(json.dumps(spec), split, idx, json.dumps(full), threads, behaviour,
                                     None if regulator is None else regulator_manifest(regulator)))
            bar.update(len(idx))
    bar.close()
    out = from_chunks(parts)
    meta = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "split": split,
        "episodes": list(episodes),
        "behaviour": behaviour,
        "regulator": None if regulator is None else str(regulator),
        "window": int(out["windows"].shape[1]),
        "distribution": spec,
        "oracle": full,
        "command": sys.argv,
    }
    out["metadata"] = np.array(json.dumps(meta, sort_keys=True))
    return out


def label_chunk(
    spec_json: str, split: str, indices: list[int], settings_json: str, threads: int, behaviour: str,
    regulator_manifest_path: str | None,
) -> dict:
    """One Rust call: label ``indices`` (the raw arrays of ``_core.oracle_episodes``)."""
    return _core.oracle_episodes(spec_json, split, list(indices), settings_json, threads, behaviour,
                                 regulator_manifest_path, True)


# ------------------------------------------------------------------------------ on Ray


#: Key of the shard record inside a shard file.
SHARD_KEY = "shard"


def label_shard_task(
    spec_json: str, split: str, indices: tuple[int, ...], settings_json: str, behaviour: str,
    regulator_files: dict[str, bytes] | None, run_fingerprint: str,
) -> bytes:
    """The Ray task: label one shard of episodes on one thread; the shard file's bytes.

    The file is an ``.npz`` of :func:`label_chunk`'s raw arrays plus ``shard`` (JSON: the run's
    fingerprint and the episode indices), so a rerun can tell a finished shard of this run.
    """
    raw = label_chunk(spec_json, split, list(indices), settings_json, 1, behaviour, unpack_export(regulator_files))
    arrays = {k: np.asarray(v) for k, v in raw.items()}
    arrays[SHARD_KEY] = np.array(json.dumps({"fingerprint": run_fingerprint, "episodes": list(indices)}))
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _read_shard(path: pathlib.Path) -> dict[str, np.ndarray]:
    with open(path, "rb") as f, np.load(f, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _shard_valid(path: pathlib.Path, shard: Shard, run_fingerprint: str) -> bool:
    """Whether ``path`` is a complete shard of this run for ``shard``'s episodes."""
    try:
        arrays = _read_shard(path)
        record = json.loads(str(arrays[SHARD_KEY]))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, json.JSONDecodeError):
        return False
    required = {"windows", "alpha_star", "episode", "period", "ep_index", "ep_seed"}
    return (
        record.get("fingerprint") == run_fingerprint
        and record.get("episodes") == list(shard.items)
        and required <= arrays.keys()
        and arrays["ep_index"].tolist() == list(shard.items)
    )


def _shard_key(indices: tuple[int, ...]) -> str:
    digest = hashlib.sha256(json.dumps(list(indices)).encode()).hexdigest()[:8]
    return f"ep{indices[0]:07d}-{indices[-1]:07d}-n{len(indices)}-{digest}"


def _ray_parts(
    split: str, episodes: list[int], spec: dict, full: dict, behaviour: str,
    regulator: str | os.PathLike[str] | None, run: RayRun, bar: tqdm,
) -> list[dict]:
    """Label on Ray in shards of ``run.per_task`` episodes; the shards' raw arrays in order."""
    regulator_files = pack_export(regulator)
    config = {
        "kind": "labels", "split": split, "distribution": spec, "oracle": full, "behaviour": behaviour,
        "regulator_sha256": None if regulator_files is None
        else hashlib.sha256(b"".join(v for _, v in sorted(regulator_files.items()))).hexdigest(),
    }
    if run.shards is None:
        raise ValueError("labelling on Ray needs a shard folder (RayRun.shards)")
    store = ShardStore(run.shards, config, ".npz", lambda p, s: _shard_valid(p, s, store.fingerprint),
                       overwrite=run.overwrite)
    shards = split_items(list(episodes), run.per_task, _shard_key)
    spec_json, settings_json = json.dumps(spec), json.dumps(full)
    shared: dict[str, Any] = {}

    def args(s: Shard) -> tuple:
        if "regulator" not in shared:  # one copy in the object store, not one per task
            shared["regulator"] = None if regulator_files is None else run.ray().put(regulator_files)
        return (spec_json, split, s.items, settings_json, behaviour, shared["regulator"], store.fingerprint)

    run.stats = run_shards(
        shards, run.wrap(label_shard_task), args, store, address=run.address, workers=run.workers,
        max_retries=run.max_retries, progress=lambda s: bar.update(len(s.items)),
    )
    parts = []
    for s in shards:
        arrays = _read_shard(store.path(s))
        arrays.pop(SHARD_KEY)
        parts.append(arrays)
    return parts
