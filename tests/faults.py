"""Fault injection for the Ray tests: a task whose first attempt kills its worker process.

Used as ``RayRun(task_wrapper=functools.partial(CrashOnce, marker=path))``
(:class:`training.distributed.shards.RayRun`). It is pickled by value into the Ray workers
(``ray.cloudpickle.register_pickle_by_value``), which cannot import this test folder.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any


class CrashOnce:
    """Wrap a task so that its first attempt kills its worker process (``os._exit(1)``).

    The first call that finds no ``marker`` file creates it and exits at once, as a worker lost
    to an OOM kill or a node failure would; later attempts (Ray's retry) run ``fn``. The marker
    must be on a filesystem the retry can see (a local cluster).
    """

    def __init__(self, fn: Callable[..., bytes], marker: str | os.PathLike[str]) -> None:
        """Wrap ``fn``; ``marker`` is the file whose absence triggers the crash."""
        self.fn = fn
        self.marker = str(marker)

    def __call__(self, *args: Any) -> bytes:
        """Exit the process on the first attempt, otherwise run the task."""
        try:
            fd = os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return self.fn(*args)
        os.close(fd)
        os._exit(1)
