"""Scale-out on Ray: batch work split into Ray tasks whose results stream into resumable shards.

This module is quadgain's only contact with Ray's task API (RL on Ray is
:mod:`training.distributed.rllib_ppo`). It does not distribute anything itself: Ray schedules the tasks,
retries the lost ones and moves the bytes. What it adds is the bookkeeping that makes a long run
safe to interrupt:

* the work is a list of **shards** (a batch of label episodes, or of study flights), each with a
  stable key; a Ray task computes one shard and **returns its bytes** to the driver;
* the driver writes each finished shard to ``<shards dir>/<key>.<ext>`` atomically
  (:func:`training.files.atomic_write`) as soon as it arrives, so the workers need no shared
  filesystem and a killed run keeps everything already written;
* ``<shards dir>/run.json`` records the fingerprint of the run (everything the results depend
  on); a rerun with the same arguments skips the shards already present and valid, a rerun with
  other arguments is refused (:class:`ShardStoreMismatchError`, naming the fields) instead of
  mixing two runs;
* a task whose worker dies (crash, OOM kill, lost node) is retried by Ray (``max_retries``); a
  task that *raises* is retried only for :data:`RETRYABLE_EXCEPTIONS` (I/O), since every other
  error (a bad spec, a bad regulator) would fail the same way again.

Results do not depend on the number of workers or on the split: every shard's content is a
function of its own items (episode indices, flight jobs) and the run's settings, and the final
output is assembled in the order of the items.

Ray is optional (``pip install 'quadgain[ray]'``): it is imported only by :func:`require_ray`,
called on the ``--ray`` code paths.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import pathlib
import pickle
import tempfile
import time
from collections.abc import Callable, Sequence
from typing import Any

from training.files import FileFieldError, atomic_write

#: Name / version of ``run.json`` in a shard folder.
STORE_FORMAT = "quadgain-ray-shards"
STORE_VERSION = 1
#: Exceptions raised inside a task that Ray retries (a worker that dies is always retried).
#: Everything else (``ConfigError``, ``ValueError``, ...) is deterministic: retrying it would only
#: fail again, so it fails the run at once (shards already written are kept).
RETRYABLE_EXCEPTIONS: tuple[type[BaseException], ...] = (OSError,)
#: Default retries of a task whose worker died or that raised a retryable exception.
DEFAULT_MAX_RETRIES = 3


class RayNotInstalledError(ImportError):
    """``--ray`` was given but Ray is not installed; names the extra to install."""


class ShardStoreMismatchError(FileFieldError):
    """A shard folder belongs to a run with other settings (names the folder and the fields)."""


def require_ray() -> Any:
    """Import and return ``ray``, or raise :class:`RayNotInstalledError` naming the extra."""
    try:
        import ray
    except ImportError as e:
        raise RayNotInstalledError(
            "--ray needs Ray, which is not installed: pip install 'quadgain[ray]' "
            "(or pip install 'ray[default]>=2.9')"
        ) from e
    return ray


def init_ray(address: str | None = None, num_cpus: int | None = None) -> Any:
    """Connect to the Ray cluster at ``address``, or start a local one (``address`` None).

    An already initialised Ray (a test fixture, a notebook) is used as it is. The job ships
    this checkout's ``training`` package to the workers (``runtime_env.py_modules``); the
    ``quadgain`` package (the compiled core) must be installed on every node.

    Args:
        address: ``"auto"``, ``"ray://host:10001"``, ``"host:6379"``, or None for a local
            instance.
        num_cpus: CPUs of a local instance (default: all); ignored when connecting.

    Returns:
        The ``ray`` module.
    """
    ray = require_ray()
    if ray.is_initialized():
        return ray
    training_dir = str(pathlib.Path(__file__).resolve().parents[1])  # the `training` package
    kwargs: dict[str, Any] = {
        "include_dashboard": False,
        "log_to_driver": True,
        "runtime_env": {"py_modules": [training_dir], "excludes": ["__pycache__", "*.pyc"]},
    }
    if address:
        ray.init(address=address, **kwargs)
    else:
        ray.init(num_cpus=num_cpus, **kwargs)
    return ray


def fingerprint(config: dict) -> str:
    """SHA-256 of a run's configuration as canonical JSON."""
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()


@dataclasses.dataclass(frozen=True)
class Shard:
    """One unit of work: a key (file stem) and the items the task processes, in order."""

    key: str
    items: tuple


def split_items(items: Sequence, per_shard: int, key: Callable[[Sequence], str]) -> list[Shard]:
    """Cut ``items`` into consecutive shards of ``per_shard`` items; ``key(chunk)`` names each."""
    if per_shard < 1:
        raise ValueError(f"items per task must be >= 1, got {per_shard}")
    out = []
    for lo in range(0, len(items), per_shard):
        chunk = tuple(items[lo : lo + per_shard])
        out.append(Shard(key(chunk), chunk))
    keys = [s.key for s in out]
    if len(set(keys)) != len(keys):
        raise ValueError("two shards have the same key: the items repeat")
    return out


class ShardStore:
    """A folder of finished shards of one run: ``run.json`` plus ``<key><suffix>`` files.

    Args:
        root: The folder (created).
        config: What the results depend on; its :func:`fingerprint` is kept in ``run.json``.
        suffix: File suffix of a shard (``.npz``, ``.json``).
        validate: ``validate(path, shard) -> bool``: whether a present file is a finished,
            matching shard (a file that fails is recomputed).
        overwrite: Replace a folder of another run instead of refusing it (a folder of the
            same run is always resumed).
    """

    def __init__(
        self,
        root: str | os.PathLike[str],
        config: dict,
        suffix: str,
        validate: Callable[[pathlib.Path, Shard], bool],
        overwrite: bool = False,
    ) -> None:
        """Open (or create) the folder and check that it belongs to this run."""
        self.root = pathlib.Path(root)
        self.suffix = suffix
        self.validate = validate
        self.fingerprint = fingerprint(config)
        meta_path = self.root / "run.json"
        record = {"format": STORE_FORMAT, "format_version": STORE_VERSION, "fingerprint": self.fingerprint,
                  "config": json.loads(json.dumps(config, sort_keys=True, default=str))}
        old = None
        if meta_path.exists():
            try:
                old = json.loads(meta_path.read_text())
            except (OSError, json.JSONDecodeError) as e:
                if not overwrite:
                    raise ShardStoreMismatchError(meta_path, "file", f"unreadable ({e}); pass --overwrite") from None
        if old is not None and old.get("fingerprint") == self.fingerprint and old.get("format") == STORE_FORMAT \
                and old.get("format_version") == STORE_VERSION:
            return  # the same run: resume
        if old is not None and not overwrite:
            if old.get("format") != STORE_FORMAT or old.get("format_version") != STORE_VERSION:
                raise ShardStoreMismatchError(meta_path, "format", "not a quadgain shard folder of this version")
            a, b = old.get("config", {}), record["config"]
            diff = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
            raise ShardStoreMismatchError(
                meta_path, "config", f"shards of a run with other {', '.join(diff) or 'settings'}; "
                "rerun with the same arguments to resume, or pass --overwrite")
        if old is not None:  # --overwrite: another run's shards go (files of no run are left alone)
            for p in self.root.glob(f"*{suffix}"):
                p.unlink()
        atomic_write(meta_path, lambda f: f.write((json.dumps(record, indent=2, sort_keys=True) + "\n").encode()))

    def path(self, shard: Shard) -> pathlib.Path:
        """Where ``shard``'s file lives."""
        return self.root / f"{shard.key}{self.suffix}"

    def done(self, shard: Shard) -> bool:
        """Whether ``shard`` is present and valid."""
        p = self.path(shard)
        return p.exists() and self.validate(p, shard)

    def write(self, shard: Shard, data: bytes) -> pathlib.Path:
        """Write a finished shard atomically."""
        return atomic_write(self.path(shard), lambda f: f.write(data))


@dataclasses.dataclass
class RayRun:
    """How to run a job on Ray (the ``--ray`` options of the CLIs).

    | Field | Default | Meaning |
    |---|---|---|
    | ``address`` | None | Ray address; None starts Ray locally (or uses an initialised one) |
    | ``shards`` | None | shard folder (the CLIs default it beside ``--out``) |
    | ``per_task`` | 4 | items (episodes, flights) per Ray task |
    | ``workers`` | None | most tasks in flight (default: the cluster's CPUs) |
    | ``max_retries`` | 3 | retries of a task whose worker died, or that raised an ``OSError`` |
    | ``overwrite`` | False | replace a shard folder of another run instead of refusing it |
    | ``task_wrapper`` | None | ``task_wrapper(task)`` is sent instead of each task (fault injection: the tests' ``CrashOnce``) |

    After a run, ``stats`` holds its :class:`RunStats`.
    """

    address: str | None = None
    shards: str | os.PathLike[str] | None = None
    per_task: int = 4
    workers: int | None = None
    max_retries: int = DEFAULT_MAX_RETRIES
    overwrite: bool = False
    task_wrapper: Callable[[Callable[..., bytes]], Callable[..., bytes]] | None = None
    stats: RunStats | None = None

    def ray(self) -> Any:
        """The connected ``ray`` module (:func:`init_ray`)."""
        return init_ray(self.address)

    def wrap(self, task: Callable[..., bytes]) -> Callable[..., bytes]:
        """``task``, or ``task_wrapper(task)`` when a wrapper is set (it must pickle for Ray)."""
        return task if self.task_wrapper is None else self.task_wrapper(task)


@dataclasses.dataclass
class RunStats:
    """What a run did: shards computed / skipped, bytes sent to and received from tasks, time."""

    shards_total: int = 0
    shards_computed: int = 0
    shards_skipped: int = 0
    bytes_in: list[int] = dataclasses.field(default_factory=list)
    bytes_out: list[int] = dataclasses.field(default_factory=list)
    wall_s: float = 0.0

    def summary(self) -> dict:
        """Medians and totals of the bytes per task (JSON-ready)."""
        med = lambda v: sorted(v)[len(v) // 2] if v else None  # noqa: E731
        return {
            "shards_total": self.shards_total,
            "shards_computed": self.shards_computed,
            "shards_skipped": self.shards_skipped,
            "bytes_in_per_task_median": med(self.bytes_in),
            "bytes_out_per_task_median": med(self.bytes_out),
            "bytes_in_total": sum(self.bytes_in),
            "bytes_out_total": sum(self.bytes_out),
            "wall_s": round(self.wall_s, 3),
        }


def run_shards(
    shards: Sequence[Shard],
    task: Callable[..., bytes],
    task_args: Callable[[Shard], tuple],
    store: ShardStore,
    *,
    address: str | None = None,
    workers: int | None = None,
    max_retries: int = DEFAULT_MAX_RETRIES,
    progress: Callable[[Shard], None] | None = None,
) -> RunStats:
    """Compute the missing shards as Ray tasks; write each one as soon as it is back.

    Args:
        shards: The whole run's shards (those already in ``store`` are skipped).
        task: ``task(*task_args(shard)) -> bytes`` (the shard file's content), run in a Ray
            worker: a module-level function (pickled by reference) or a picklable callable.
        task_args: The task's arguments for a shard (what is sent; keep it small: large shared
            inputs go through ``ray.put`` once).
        store: Where finished shards go.
        address: Ray address (None: start locally, or use an initialised Ray).
        workers: At most this many tasks in flight (default: the cluster's CPUs).
        max_retries: Retries of a task whose worker died or that raised
            :data:`RETRYABLE_EXCEPTIONS`.
        progress: Called with each shard once it is on disk (or skipped).

    Returns:
        :class:`RunStats`.

    Raises:
        The task's own exception (for example ``quadgain.ConfigError``) if a task fails
        for good; the shards written before it are kept.
    """
    t0 = time.perf_counter()
    stats = RunStats(shards_total=len(shards))
    todo = []
    for s in shards:
        if store.done(s):
            stats.shards_skipped += 1
            if progress:
                progress(s)
        else:
            todo.append(s)
    if todo:
        ray = init_ray(address)
        remote = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=list(RETRYABLE_EXCEPTIONS))(_execute)
        limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        queue = list(reversed(todo))
        pending: dict[Any, Shard] = {}
        try:
            while queue or pending:
                while queue and len(pending) < limit:
                    s = queue.pop()
                    args = (task, *task_args(s))
                    stats.bytes_in.append(_pickled_size(args, ray.ObjectRef))
                    pending[remote.options(name=f"quadgain:{s.key}").remote(*args)] = s
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    s = pending.pop(ref)
                    try:
                        data = ray.get(ref)
                    except ray.exceptions.RayTaskError as e:
                        # the task's own exception (ConfigError, ...), the remote traceback chained
                        cause = getattr(e, "cause", None)
                        if isinstance(cause, BaseException):
                            raise cause from e
                        raise e.as_instanceof_cause() from None
                    store.write(s, data)
                    stats.bytes_out.append(len(data))
                    stats.shards_computed += 1
                    if progress:
                        progress(s)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    stats.wall_s = time.perf_counter() - t0
    return stats


def _pickled_size(args: tuple, ref_type: type) -> int:
    """Bytes of ``args`` pickled, an object reference counted as its id (what a task ships)."""

    class _Pickler(pickle.Pickler):
        def persistent_id(self, obj: Any) -> str | None:
            return obj.hex() if isinstance(obj, ref_type) else None

    buf = io.BytesIO()
    _Pickler(buf, protocol=5).dump(args)
    return buf.tell()


def _execute(task: Callable[..., bytes], *args: Any) -> bytes:
    """The Ray task body: run ``task(*args)`` (one remote function serves every kind of work)."""
    return task(*args)


# ------------------------------------------------------------------------- regulator exports


def pack_export(path: str | os.PathLike[str] | None) -> dict[str, bytes] | None:
    """The files of a regulator export (manifest + weights) as ``{name: bytes}``, or None.

    A task cannot assume the driver's filesystem (other nodes): the export travels as bytes
    (through ``ray.put``, once per node) and :func:`unpack_export` writes it where the task runs.
    """
    if path is None:
        return None
    p = pathlib.Path(path)
    manifest = p / "model.json" if p.is_dir() else p.with_suffix(".json")
    meta = json.loads(manifest.read_text())
    weights = manifest.parent / meta.get("weights_file", manifest.with_suffix(".safetensors").name)
    return {manifest.name: manifest.read_bytes(), weights.name: weights.read_bytes()}


def unpack_export(files: dict[str, bytes] | None) -> str | None:
    """Write :func:`pack_export`'s files into a per-content temporary folder; its manifest path."""
    if files is None:
        return None
    digest = hashlib.sha256(b"".join(k.encode() + v for k, v in sorted(files.items()))).hexdigest()[:16]
    folder = pathlib.Path(tempfile.gettempdir()) / f"quadgain-export-{digest}"
    for name, data in files.items():
        if not (folder / name).exists():
            atomic_write(folder / name, lambda f, d=data: f.write(d))
    manifest = next(n for n in files if n.endswith(".json"))
    return str(folder / manifest)
