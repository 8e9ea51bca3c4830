r"""``quadgain-label``: oracle labels of the training distribution -> one ``.npz`` dataset.

Commands::

    quadgain-label --split train --episodes 0:48 --out data/train.npz --threads 2
    quadgain-label --split validation --episodes 0:16 --out data/val.npz
    quadgain-label --report data/train.npz --heldout data/val.npz \
        --consistency data/train_seed1.npz            # consistency + ridge-probe R^2, JSON
    quadgain-label --split train --episodes 0:4096 --out data/big.npz --ray            # local Ray
    quadgain-label --split train --episodes 0:4096 --out data/big.npz --ray auto       # a cluster

The labels: :func:`training.data.labels.generate`; the file format and its checks:
:mod:`training.data.dataset` (written atomically; ``--append`` adds to a compatible file);
the report: :mod:`training.data.report`. With ``--ray`` the episodes are cut into Ray tasks of
``--episodes-per-task`` (one Rust thread each); each finished task's labels are written to
``--shards`` (default ``OUT.shards/``) at once, and a rerun with the same arguments labels only
what is missing. The dataset is the same as without ``--ray`` (same arrays; ``metadata.command``
records the command line as always).
"""

from __future__ import annotations

import argparse
import json
import pathlib

from training.cli.args import add_ray_arguments, parse_range, ray_run
from training.data import dataset, labels, report


class OutputExistsError(FileExistsError):
    """``--out`` exists and neither ``--append`` nor ``--overwrite`` was given."""


def parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = argparse.ArgumentParser(prog="quadgain-label", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--split", default="train", help="train, validation, test or nominal")
    p.add_argument("--episodes", type=parse_range, default=parse_range("0:8"), help="'a:b' or 'i,j,k'")
    p.add_argument("--out", help="output .npz")
    p.add_argument("--distribution", help="distribution spec JSON file (default: the built-in spec)")
    p.add_argument("--settings", default="{}", help="oracle settings: JSON text or a .json file (over the defaults)")
    p.add_argument("--seed", type=int, help="search seed (overrides settings.seed)")
    p.add_argument("--threads", type=int, default=2, help="Rust threads (single process; a Ray task uses one)")
    p.add_argument("--behaviour", default="oracle", choices=["oracle", "zero", "learner"])
    p.add_argument("--regulator", help="learner export (behaviour learner)")
    p.add_argument("--append", action="store_true", help="add to an existing compatible --out")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    p.add_argument("--no-progress", action="store_true")
    add_ray_arguments(p, work="label", per_task_flag="--episodes-per-task", items="episodes", shards="OUT.shards/")
    p.add_argument("--report", metavar="NPZ", help="print figures of a dataset instead of labelling")
    p.add_argument("--heldout", metavar="NPZ", help="(--report) held-out dataset for the ridge probe")
    p.add_argument("--consistency", metavar="NPZ", help="(--report) the same episodes, another search seed")
    return p


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    cli = parser()
    args = cli.parse_args(argv)
    if args.report:
        train = dataset.load(args.report)
        heldout = dataset.load(args.heldout) if args.heldout else None
        other = dataset.load(args.consistency) if args.consistency else None
        print(json.dumps(report.report(train, heldout, other), indent=2))
        return 0
    if not args.out:
        cli.error("--out is required when labelling")
    out = pathlib.Path(args.out)
    run = ray_run(args, f"{out}.shards", args.overwrite)  # a missing Ray is named before any work
    existing = None
    if out.exists():
        if args.append:
            existing = dataset.load(out)  # a corrupted file raises here, before any work
        elif not args.overwrite:
            raise OutputExistsError(f"{out} exists: pass --append or --overwrite")
    settings = (json.loads(pathlib.Path(args.settings).read_text()) if args.settings.endswith(".json")
                else json.loads(args.settings))
    if args.seed is not None:
        settings["seed"] = args.seed
    spec = json.loads(pathlib.Path(args.distribution).read_text()) if args.distribution else None
    arrays = labels.generate(
        args.split, args.episodes, distribution=spec, settings=settings, threads=args.threads,
        behaviour=args.behaviour, regulator=args.regulator, progress=not args.no_progress, ray=run,
    )
    if existing is not None:
        dataset.check_compatible(existing, arrays, out)
        arrays = dataset.merge([existing, arrays])
    dataset.save(out, arrays)
    print(json.dumps(report.report(arrays)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
