"""Argument types and option groups shared by the command lines."""

from __future__ import annotations

import argparse
import os

from training.distributed.shards import DEFAULT_MAX_RETRIES, RayRun, require_ray


def parse_range(text: str) -> list[int]:
    """``"a:b"`` -> ``[a, b)``; ``"a,b,c"`` -> the list (an ``--episodes`` argument)."""
    if ":" in text:
        lo, hi = (int(x) for x in text.split(":"))
        if hi <= lo or lo < 0:
            raise argparse.ArgumentTypeError(f"empty or negative range {text!r}")
        return list(range(lo, hi))
    return [int(x) for x in text.split(",")]


def add_ray_arguments(
    parser: argparse.ArgumentParser, *, work: str, per_task_flag: str, items: str, shards: str
) -> argparse._ArgumentGroup:
    """The ``--ray`` option group (:class:`training.distributed.shards.RayRun`'s fields).

    Args:
        parser: The command's parser.
        work: What runs on Ray, for the help (``"label"``, ``"fly"``).
        per_task_flag: The flag of ``RayRun.per_task`` (``--episodes-per-task``); stored as
            ``per_task``.
        items: What a task holds, for the help (``"episodes"``).
        shards: The default shard folder, for the help.

    Returns:
        The group (a command adds its own options to it).
    """
    group = parser.add_argument_group("Ray (pip install 'quadgain[ray]')")
    group.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                       help=f"{work} on Ray: connect to ADDRESS ('auto', 'ray://host:10001'), or start Ray "
                       "locally without one; the same results, resumable")
    group.add_argument("--shards", metavar="DIR", help=f"(--ray) finished shards (default: {shards}); a rerun skips them")
    group.add_argument(per_task_flag, dest="per_task", type=int, default=4, help=f"(--ray) {items} per Ray task")
    group.add_argument("--workers", type=int, help="(--ray) most tasks in flight (default: the cluster's CPUs)")
    group.add_argument("--max-retries", type=int, default=DEFAULT_MAX_RETRIES,
                       help="(--ray) retries of a task whose worker died")
    return group


def ray_run(args: argparse.Namespace, shards: str | os.PathLike[str], overwrite: bool) -> RayRun | None:
    """The :class:`RayRun` of the parsed ``--ray`` options, or None without ``--ray``.

    Imports Ray first, so a missing extra is named before any work
    (:class:`training.distributed.shards.RayNotInstalledError`).

    Args:
        args: The parsed arguments (:func:`add_ray_arguments`' options).
        shards: The shard folder when ``--shards`` is not given.
        overwrite: Replace a shard folder of other settings.
    """
    if args.ray is None:
        return None
    require_ray()
    return RayRun(address=args.ray or None, shards=args.shards or shards, per_task=args.per_task,
                  workers=args.workers, max_retries=args.max_retries, overwrite=overwrite)
