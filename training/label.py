"""Oracle labels for imitation: fly episodes of the training distribution, label them in Rust.

The labels come from ``quadgain._core.oracle_episodes`` (Rust: ``rust/env/src/oracle.rs``, a
receding-horizon CEM over ``alpha`` scored on reseeded noise futures, regularised towards 0;
episodes from ``rust/env/src/distribution.rs``). This script drives it in chunks of episodes
with a progress bar and writes one ``.npz`` dataset (format below), atomically.

Commands::

    python training/label.py --split train --episodes 0:48 --out data/train.npz --threads 2
    python training/label.py --split validation --episodes 0:16 --out data/val.npz
    python training/label.py --report data/train.npz --heldout data/val.npz \
        --consistency data/train_seed1.npz            # consistency + ridge-probe R^2, JSON
    python training/label.py --split train --episodes 0:4096 --out data/big.npz --ray            # local Ray
    python training/label.py --split train --episodes 0:4096 --out data/big.npz --ray auto       # a cluster

With ``--ray`` the episodes are cut into Ray tasks of ``--episodes-per-task`` (one Rust thread
each); each finished task's labels are written to ``--shards`` (default ``OUT.shards/``) at once,
and a rerun with the same arguments labels only what is missing. The dataset is the same as
without ``--ray`` (same arrays; ``metadata.command`` records the command line as always).

The report's ``ridge_probe_heldout_episodes`` fits on the first three quarters of the
dataset's episodes and scores the last quarter (same paths, unseen seeds); ``ridge_probe``
scores ``--heldout`` (the validation split: unseen paths and seeds).

Dataset (``format = "quadgain-oracle-labels"``, ``format_version = 1``); per label ``i``:

| key | shape, dtype | meaning |
| --- | --- | --- |
| ``windows`` | ``(N, W, 20)`` f32 | regulator input at the decision (oldest period first) |
| ``alpha_star`` | ``(N, 12)`` f64 | the oracle's label |
| ``alpha_prev`` | ``(N, 12)`` f64 | ``alpha`` applied in the period before |
| ``cost_star``, ``cost_zero`` | ``(N,)`` f64 | regularised lookahead cost of ``alpha*`` and of 0 (same futures) |
| ``mse_star``, ``mse_zero`` | ``(N,)`` f64 | their lookahead position MSE, m^2 |
| ``episode``, ``period`` | ``(N,)`` i64 | row of the episode tables, outer period of the decision |
| ``scenario_id``, ``seed`` | ``(N,)`` i64 | path index in the split, episode master seed |
| ``perturbation`` | ``(N, 4)`` f64 | mass, inertia, k_f, k_m factors |
| ``wind_scale``, ``fault_efficiency`` | ``(N,)`` f64 | disturbance factor, faulty motor's efficiency (1 = none) |
| ``ep_*`` | ``(E, ...)`` | per episode: index, seed, scenario_id, scenario (name), scenario_json, perturbation, wind_scale, fault_efficiency, rmse_m, crashed, periods |
| ``metadata`` | 0-d str | JSON: format, version, split, episodes, behaviour, regulator, distribution spec, oracle settings, command |
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import pathlib
import sys
import zipfile
from typing import Any

import numpy as np
from tqdm import tqdm

from quadgain import _core

if __package__ in (None, ""):
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))

from training.distributed import (  # noqa: E402
    RayRun,
    Shard,
    ShardStore,
    pack_export,
    require_ray,
    run_shards,
    split_items,
    unpack_export,
)
from training.files import FileFieldError, atomic_write  # noqa: E402

FORMAT_NAME = "quadgain-oracle-labels"
FORMAT_VERSION = 1
FEATURES = 20
OUTPUTS = 12

#: per-label arrays: name -> (trailing shape (W stands for the window), dtype kind)
LABEL_ARRAYS: dict[str, tuple[tuple[str | int, ...], str]] = {
    "windows": (("W", FEATURES), "f"),
    "alpha_star": ((OUTPUTS,), "f"),
    "alpha_prev": ((OUTPUTS,), "f"),
    "cost_star": ((), "f"),
    "cost_zero": ((), "f"),
    "mse_star": ((), "f"),
    "mse_zero": ((), "f"),
    "episode": ((), "iu"),
    "period": ((), "iu"),
    "scenario_id": ((), "iu"),
    "seed": ((), "iu"),
    "perturbation": ((4,), "f"),
    "wind_scale": ((), "f"),
    "fault_efficiency": ((), "f"),
}
#: per-episode arrays
EPISODE_ARRAYS = (
    "ep_index", "ep_seed", "ep_scenario_id", "ep_scenario", "ep_scenario_json", "ep_perturbation", "ep_wind_scale",
    "ep_fault_efficiency", "ep_rmse_m", "ep_crashed", "ep_periods",
)


class DatasetError(FileFieldError):
    """A dataset file is unreadable, of another format, or has a missing / malformed field."""


class DatasetMismatchError(DatasetError):
    """Two datasets (or a dataset and a model) do not fit together: window, spec, settings."""


class OutputExistsError(FileExistsError):
    """``--out`` exists and neither ``--append`` nor ``--overwrite`` was given."""


def parse_range(text: str) -> list[int]:
    """``"a:b"`` -> ``[a, b)``; ``"a,b,c"`` -> the list."""
    if ":" in text:
        lo, hi = (int(x) for x in text.split(":"))
        if hi <= lo or lo < 0:
            raise argparse.ArgumentTypeError(f"empty or negative range {text!r}")
        return list(range(lo, hi))
    return [int(x) for x in text.split(",")]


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
        ray: Run on Ray instead (:class:`training.distributed.RayRun`: address, shard folder,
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
    out = _concat(parts)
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


def _concat(parts: list[dict]) -> dict[str, np.ndarray]:
    """Join chunk outputs; re-base ``episode`` and add the per-label episode columns."""
    out: dict[str, list] = {}
    offset = 0
    for p in parts:
        p = dict(p)
        p["episode"] = np.asarray(p["episode"]) + offset
        offset += len(p["ep_seed"])
        for k, v in p.items():
            out.setdefault(k, []).append(np.asarray(v))
    arrays = {k: np.concatenate(v) for k, v in out.items()}
    e = arrays["episode"]
    arrays["scenario_id"] = arrays["ep_scenario_id"][e]
    arrays["seed"] = arrays["ep_seed"][e]
    arrays["perturbation"] = arrays["ep_perturbation"][e].reshape(-1, 4)
    arrays["wind_scale"] = arrays["ep_wind_scale"][e]
    arrays["fault_efficiency"] = arrays["ep_fault_efficiency"][e]
    arrays["ep_scenario"] = arrays["ep_scenario"].astype(str)
    arrays["ep_scenario_json"] = arrays["ep_scenario_json"].astype(str)
    return arrays


def save(path: str | os.PathLike[str], arrays: dict[str, np.ndarray]) -> pathlib.Path:
    """Write ``arrays`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    return atomic_write(path, lambda f: np.savez(f, **arrays))


def load(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read and validate a dataset.

    Raises:
        DatasetError: Unreadable file, another format or version, a missing field, a wrong
            shape or dtype, or non-finite values (naming the file and field).
    """
    path = pathlib.Path(path)
    try:
        with open(path, "rb") as f, np.load(f, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise DatasetError(path, "file", f"not a readable .npz dataset ({e})") from None
    if "metadata" not in arrays:
        raise DatasetError(path, "metadata", "missing")
    try:
        meta = json.loads(str(arrays["metadata"]))
    except json.JSONDecodeError as e:
        raise DatasetError(path, "metadata", f"not JSON ({e})") from None
    if meta.get("format") != FORMAT_NAME:
        raise DatasetError(path, "metadata.format", f"is {meta.get('format')!r}, expected {FORMAT_NAME!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise DatasetError(path, "metadata.format_version", f"is {meta.get('format_version')!r}, expected {FORMAT_VERSION}")
    for key in ("distribution", "oracle", "window", "split"):
        if key not in meta:
            raise DatasetError(path, f"metadata.{key}", "missing")
    n = None
    for key, (trailing, kind) in LABEL_ARRAYS.items():
        if key not in arrays:
            raise DatasetError(path, key, "missing")
        a = arrays[key]
        expect = tuple(meta["window"] if d == "W" else d for d in trailing)
        n = a.shape[0] if n is None and a.ndim >= 1 else n
        if a.ndim != 1 + len(expect) or a.shape[0] != n or a.shape[1:] != expect:
            raise DatasetError(path, key, f"has shape {a.shape}, expected ({n}, {', '.join(map(str, expect))})")
        if a.dtype.kind not in kind:
            raise DatasetError(path, key, f"has dtype {a.dtype}, expected kind {kind!r}")
        if kind == "f" and not np.all(np.isfinite(a)):
            raise DatasetError(path, key, "has non-finite values")
    for key in EPISODE_ARRAYS:
        if key not in arrays:
            raise DatasetError(path, key, "missing")
    if n and (arrays["episode"].min() < 0 or arrays["episode"].max() >= len(arrays["ep_seed"])):
        raise DatasetError(path, "episode", "refers past the episode tables")
    arrays["metadata"] = np.array(json.dumps(meta, sort_keys=True))
    return arrays


def metadata(arrays: dict[str, np.ndarray]) -> dict:
    """The dataset's metadata as a dict."""
    return json.loads(str(arrays["metadata"]))


def check_compatible(a: dict, b: dict, path: str | os.PathLike[str]) -> None:
    """Raise :class:`DatasetMismatchError` unless two datasets can be aggregated.

    They must share the window and the distribution spec; oracle settings may differ only in
    the search seed.
    """
    ma, mb = metadata(a), metadata(b)
    if ma["window"] != mb["window"]:
        raise DatasetMismatchError(path, "metadata.window", f"{mb['window']} != {ma['window']}")
    if ma["distribution"] != mb["distribution"]:
        raise DatasetMismatchError(path, "metadata.distribution", "another distribution spec")
    oa = {k: v for k, v in ma["oracle"].items() if k != "seed"}
    ob = {k: v for k, v in mb["oracle"].items() if k != "seed"}
    if oa != ob:
        diff = sorted(k for k in oa.keys() | ob.keys() if oa.get(k) != ob.get(k))
        raise DatasetMismatchError(path, "metadata.oracle", f"other oracle settings: {', '.join(diff)}")


def merge(datasets: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Concatenate compatible datasets (episode rows re-based); metadata lists the parts."""
    first = datasets[0]
    parts = []
    offset = 0
    for d in datasets:
        d = dict(d)
        d["episode"] = d["episode"] + offset
        offset += len(d["ep_seed"])
        parts.append(d)
    out = {k: np.concatenate([p[k] for p in parts]) for k in list(LABEL_ARRAYS) + list(EPISODE_ARRAYS)}
    meta = metadata(first)
    meta["parts"] = [{k: metadata(d)[k] for k in ("split", "episodes", "behaviour", "regulator")} for d in datasets]
    out["metadata"] = np.array(json.dumps(meta, sort_keys=True))
    return out


def fingerprint(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file (datasets are recorded by it in checkpoints)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# ---------------------------------------------------------------------------- report


def probe_inputs(windows: np.ndarray) -> np.ndarray:
    """Linear-probe inputs: the last token, the window mean and the last-minus-first token."""
    return np.concatenate([windows[:, -1], windows.mean(axis=1), windows[:, -1] - windows[:, 0]], axis=1).astype(np.float64)


def ridge_r2(train: dict, heldout: dict, lam: float = 1.0) -> dict:
    """Fit a ridge probe features -> alpha* on ``train``; R^2 on ``heldout``.

    Returns:
        ``{"r2": pooled R^2 over the 12 outputs, "r2_per_output": [...]}`` (pooled = 1 - total
        SSE / total SST, each output around its own held-out mean).
    """
    x, y = probe_inputs(train["windows"]), train["alpha_star"]
    mu, sd = x.mean(0), x.std(0) + 1e-6
    xs = np.hstack([(x - mu) / sd, np.ones((len(x), 1))])
    reg = lam * np.eye(xs.shape[1])
    reg[-1, -1] = 0.0
    w = np.linalg.solve(xs.T @ xs + reg, xs.T @ y)
    xh = np.hstack([(probe_inputs(heldout["windows"]) - mu) / sd, np.ones((len(heldout["windows"]), 1))])
    yh = heldout["alpha_star"]
    sse = ((xh @ w - yh) ** 2).sum(0)
    sst = ((yh - yh.mean(0)) ** 2).sum(0)
    per = np.where(sst > 0, 1 - sse / np.maximum(sst, 1e-300), 0.0)
    return {"r2": float(1 - sse.sum() / max(sst.sum(), 1e-300)), "r2_per_output": [round(float(v), 3) for v in per]}


def consistency(a: dict, b: dict) -> dict:
    """Correlation of ``alpha*`` between two labellings of the same episodes (search seeds).

    Only the expert's *first* decision of each episode sees the same state in both runs
    (afterwards each run flies its own labels), so the comparison uses the decisions with
    identical windows.
    """
    same = {}
    for i, (e, p) in enumerate(zip(a["ep_seed"][a["episode"]], a["period"])):
        same[(int(e), int(p))] = i
    pairs = []
    for j, (e, p) in enumerate(zip(b["ep_seed"][b["episode"]], b["period"])):
        i = same.get((int(e), int(p)))
        if i is not None and np.array_equal(a["windows"][i], b["windows"][j]):
            pairs.append((i, j))
    if len(pairs) < 2:
        return {"pairs": len(pairs), "corr": None}
    ia, ib = (np.array(x) for x in zip(*pairs))
    ya, yb = a["alpha_star"][ia], b["alpha_star"][ib]
    per = [float(np.corrcoef(ya[:, k], yb[:, k])[0, 1]) if ya[:, k].std() > 0 and yb[:, k].std() > 0 else None
           for k in range(OUTPUTS)]
    return {
        "pairs": len(pairs),
        "corr": float(np.corrcoef(ya.ravel(), yb.ravel())[0, 1]),
        "corr_per_output": [None if c is None else round(c, 3) for c in per],
    }


def report(train: dict, heldout: dict | None = None, other: dict | None = None) -> dict:
    """Summary figures of a dataset: size, gain of alpha* over 0, spread, probe, consistency."""
    a = train["alpha_star"]
    out = {
        "labels": int(len(a)),
        "episodes": int(len(train["ep_seed"])),
        "lookahead_mse_ratio": float(train["mse_star"].mean() / max(train["mse_zero"].mean(), 1e-300)),
        "mean_abs_alpha_per_output": [round(float(v), 3) for v in np.abs(a).mean(0)],
        "std_alpha_per_output": [round(float(v), 3) for v in a.std(0)],
        "zero_labels_fraction": float(np.mean(np.all(a == 0, axis=1))),
        "expert_rmse_m_mean": float(train["ep_rmse_m"].mean()),
    }
    n_ep = len(train["ep_seed"])
    if n_ep >= 4:
        # held-out *episodes* of the same dataset (same paths, unseen seeds): the last quarter
        cut = n_ep - n_ep // 4
        first = train["episode"] < cut
        pick = lambda mask: {k: v[mask] for k, v in train.items() if k in LABEL_ARRAYS}  # noqa: E731
        out["ridge_probe_heldout_episodes"] = ridge_r2(pick(first), pick(~first))
    if heldout is not None:
        out["ridge_probe"] = ridge_r2(train, heldout)
    if other is not None:
        out["consistency"] = consistency(train, other)
    return out


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="train", help="train, validation, test or nominal")
    parser.add_argument("--episodes", type=parse_range, default=parse_range("0:8"), help="'a:b' or 'i,j,k'")
    parser.add_argument("--out", help="output .npz")
    parser.add_argument("--distribution", help="distribution spec JSON file (default: the built-in spec)")
    parser.add_argument("--settings", default="{}", help="oracle settings: JSON text or a .json file (over the defaults)")
    parser.add_argument("--seed", type=int, help="search seed (overrides settings.seed)")
    parser.add_argument("--threads", type=int, default=2, help="Rust threads (single process; a Ray task uses one)")
    parser.add_argument("--behaviour", default="oracle", choices=["oracle", "zero", "learner"])
    parser.add_argument("--regulator", help="learner export (behaviour learner)")
    parser.add_argument("--append", action="store_true", help="add to an existing compatible --out")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    parser.add_argument("--no-progress", action="store_true")
    ray = parser.add_argument_group("Ray (pip install 'quadgain[ray]')")
    ray.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                     help="label on Ray: connect to ADDRESS ('auto', 'ray://host:10001'), or start Ray locally "
                     "without one; identical labels, resumable")
    ray.add_argument("--shards", metavar="DIR", help="(--ray) finished shards (default: OUT.shards/); a rerun skips them")
    ray.add_argument("--episodes-per-task", type=int, default=4, help="(--ray) episodes per Ray task")
    ray.add_argument("--workers", type=int, help="(--ray) most tasks in flight (default: the cluster's CPUs)")
    ray.add_argument("--max-retries", type=int, default=3, help="(--ray) retries of a task whose worker died")
    parser.add_argument("--report", metavar="NPZ", help="print figures of a dataset instead of labelling")
    parser.add_argument("--heldout", metavar="NPZ", help="(--report) held-out dataset for the ridge probe")
    parser.add_argument("--consistency", metavar="NPZ", help="(--report) the same episodes, another search seed")
    args = parser.parse_args(argv)

    if args.report:
        train = load(args.report)
        heldout = load(args.heldout) if args.heldout else None
        other = load(args.consistency) if args.consistency else None
        print(json.dumps(report(train, heldout, other), indent=2))
        return 0
    if not args.out:
        parser.error("--out is required when labelling")
    if args.ray is not None:
        require_ray()  # a missing extra is named before any work
    out = pathlib.Path(args.out)
    existing = None
    if out.exists():
        if args.append:
            existing = load(out)  # a corrupted file raises here, before any work
        elif not args.overwrite:
            raise OutputExistsError(f"{out} exists: pass --append or --overwrite")
    settings = json.loads(pathlib.Path(args.settings).read_text()) if args.settings.endswith(".json") else json.loads(args.settings)
    if args.seed is not None:
        settings["seed"] = args.seed
    spec = json.loads(pathlib.Path(args.distribution).read_text()) if args.distribution else None
    run = None
    if args.ray is not None:
        run = RayRun(address=args.ray or None, shards=args.shards or f"{out}.shards", per_task=args.episodes_per_task,
                     workers=args.workers, max_retries=args.max_retries, overwrite=args.overwrite)
    arrays = generate(
        args.split, args.episodes, distribution=spec, settings=settings, threads=args.threads,
        behaviour=args.behaviour, regulator=args.regulator, progress=not args.no_progress, ray=run,
    )
    if existing is not None:
        check_compatible(existing, arrays, out)
        arrays = merge([existing, arrays])
    save(out, arrays)
    print(json.dumps(report(arrays)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
