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


def write_text_atomic(path: str | os.PathLike[str], text: str) -> pathlib.Path:
    """:func:`atomic_write` of UTF-8 ``text``: a reader sees the old file or the whole new one."""
    return atomic_write(path, lambda f: f.write(text.encode("utf-8")))
