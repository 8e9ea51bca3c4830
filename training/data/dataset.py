"""The oracle-label dataset: its ``.npz`` format, validated reading, atomic writing, merging.

A dataset is written by :func:`training.data.labels.generate` (``quadgain-label``) and read by
imitation (:mod:`training.imitate`) and the report (:mod:`training.data.report`).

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

import hashlib
import json
import os
import pathlib

import numpy as np

from training.files import FileFieldError, atomic_write, check_rows, read_npz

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


def from_chunks(parts: list[dict]) -> dict[str, np.ndarray]:
    """Join the raw arrays of ``_core.oracle_episodes`` calls (in episode order).

    Returns the per-label arrays of the format without ``metadata``: ``episode`` re-based,
    the per-label episode columns added.
    """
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
    arrays, meta = read_npz(path, DatasetError, FORMAT_NAME, FORMAT_VERSION)
    for key in ("distribution", "oracle", "window", "split"):
        if key not in meta:
            raise DatasetError(path, f"metadata.{key}", "missing")
    spec = [(key, tuple(meta["window"] if d == "W" else d for d in trailing), kind)
            for key, (trailing, kind) in LABEL_ARRAYS.items()]
    n = check_rows(path, arrays, spec, DatasetError)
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


def content_digest(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 of a dataset's label and episode arrays (name, dtype, shape, bytes; sorted by name).

    The ``.npz`` file itself is not reproducible byte for byte (its zip entries carry the write
    time), and ``metadata`` records the command line; this digest covers what the labels are,
    so two machines that label the same episodes with the same settings give the same digest
    (the labels are bit-identical across machines and thread counts).
    """
    h = hashlib.sha256()
    for k in sorted(list(LABEL_ARRAYS) + list(EPISODE_ARRAYS)):
        a = np.ascontiguousarray(arrays[k])
        if a.dtype.kind == "U":
            a = np.char.encode(a, "utf-8")
        h.update(f"{k}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def fingerprint(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file (datasets are recorded by it in checkpoints)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
