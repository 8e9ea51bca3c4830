"""File helpers shared by the training scripts: errors that name a file's field, atomic writes."""

from __future__ import annotations

import os
import pathlib
import tempfile
from collections.abc import Callable
from typing import BinaryIO


class FileFieldError(ValueError):
    """A file is unreadable or one of its fields is wrong; names the file and the field."""

    def __init__(self, path: str | os.PathLike[str], field: str, message: str) -> None:
        """Name the file and the field at fault."""
        self.path = str(path)
        self.field = field
        super().__init__(f"{path}: {field}: {message}")


def atomic_write(path: str | os.PathLike[str], write: Callable[[BinaryIO], None]) -> pathlib.Path:
    """Write ``path`` through ``write(file)`` on a temporary file in the same folder, then rename.

    A failure (or an interruption) leaves any previous ``path`` untouched.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        pathlib.Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_bounded(path: str | os.PathLike[str], limit: int) -> str:
    """Read at most ``limit`` bytes of UTF-8 text from ``path`` (an unbounded file such as
    ``/dev/zero`` stops there); more is a :class:`FileFieldError`."""
    with open(path, "rb") as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise FileFieldError(path, "size", f"larger than {limit} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise FileFieldError(path, "encoding", f"not UTF-8 text: {e}") from e


def read_npz(path: str | os.PathLike[str], error: type[FileFieldError], format_name: str,
             format_version: int) -> tuple[dict, dict]:
    """Read an ``.npz`` of arrays whose 0-d ``metadata`` entry is JSON naming its format and version.

    Returns:
        ``(arrays, metadata)``: every array by name (``metadata`` included), and the metadata.

    Raises:
        FileFieldError: ``error`` (a subclass) for an unreadable file, a missing or non-JSON
            ``metadata``, another ``metadata.format`` or ``metadata.format_version``.
    """
    import json
    import zipfile

    import numpy as np

    try:
        with open(path, "rb") as f, np.load(f, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise error(path, "file", f"not a readable .npz dataset ({e})") from None
    if "metadata" not in arrays:
        raise error(path, "metadata", "missing")
    try:
        meta = json.loads(str(arrays["metadata"]))
    except json.JSONDecodeError as e:
        raise error(path, "metadata", f"not JSON ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != format_name:
        got = meta.get("format") if isinstance(meta, dict) else meta
        raise error(path, "metadata.format", f"is {got!r}, expected {format_name!r}")
    if meta.get("format_version") != format_version:
        raise error(path, "metadata.format_version", f"is {meta.get('format_version')!r}, expected {format_version}")
    return arrays, meta


def check_rows(path: str | os.PathLike[str], arrays: dict, spec, error: type[FileFieldError]) -> int | None:
    """Check per-row arrays: each ``(name, trailing shape, dtype kinds)`` of ``spec`` is present,
    has the same row count as the first, that trailing shape and a dtype of those kinds, and
    (floats) only finite values. Returns the row count (``None`` for an empty ``spec``).

    Raises:
        FileFieldError: ``error`` naming the first array at fault.
    """
    import numpy as np

    n = None
    for name, trailing, kind in spec:
        if name not in arrays:
            raise error(path, name, "missing")
        a = arrays[name]
        n = a.shape[0] if n is None and a.ndim >= 1 else n
        if a.ndim != 1 + len(trailing) or a.shape[0] != n or a.shape[1:] != tuple(trailing):
            raise error(path, name, f"has shape {a.shape}, expected ({n}, {', '.join(map(str, trailing))})")
        if a.dtype.kind not in kind:
            raise error(path, name, f"has dtype {a.dtype}, expected kind {kind!r}")
        if kind == "f" and not np.all(np.isfinite(a)):
            raise error(path, name, "has non-finite values")
    return n


def write_text_atomic(path: str | os.PathLike[str], text: str) -> pathlib.Path:
    """:func:`atomic_write` of UTF-8 ``text``: a reader sees the old file or the whole new one."""
    return atomic_write(path, lambda f: f.write(text.encode("utf-8")))
