r"""``quadgain-distill``: a smaller transformer fitted to a trained regulator's own alpha.

Commands::

    quadgain-distill collect --teacher tuned/regulator.json --out runs/distill/windows.npz
    quadgain-distill train --data runs/distill/windows.npz --out runs/distill/s0 \
        --transformer-size 32,3,4,128 --seed 0
    quadgain fly --controller hybrid --regulator runs/distill/s0   # or quadgain.load_regulator(...)

``collect`` flies the teacher on-policy in the env and keeps its windows and its alpha (the
parts and the format: :mod:`training.distill`); ``train`` fits a student to them and exports
it. ``make regulator`` runs both on its chosen seed (``quadgain-make-regulator --distill``).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shlex
import sys

from training import distill
from training.files import FileFieldError
from training.model import parse_transformer_size

D = distill.DistillConfig


def parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = argparse.ArgumentParser(prog="quadgain-distill", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("collect", help="fly the teacher and keep its windows and alpha")
    c.add_argument("--teacher", required=True, help="the teacher's export (folder, .json manifest or stem)")
    c.add_argument("--out", required=True, help="the dataset (.npz; must not exist unless --overwrite)")
    c.add_argument("--quick", action="store_true", help="the smoke budget (tests)")
    c.add_argument("--overwrite", action="store_true")
    c.add_argument("--no-progress", dest="progress", action="store_false")
    t = sub.add_parser("train", help="fit a student to a collected dataset and export it")
    t.add_argument("--data", required=True, help="a dataset of `quadgain-distill collect`")
    t.add_argument("--out", required=True, help="run folder: export, log.csv, distill.json")
    t.add_argument("--transformer-size", default=D.transformer_size, metavar="D_MODEL,LAYERS,HEADS,FFN")
    t.add_argument("--seed", type=int, default=D.seed)
    t.add_argument("--epochs", type=int, default=D.epochs)
    t.add_argument("--batch-size", type=int, default=D.batch_size)
    t.add_argument("--lr", type=float, default=D.lr)
    t.add_argument("--weight-decay", type=float, default=D.weight_decay, help="AdamW's decoupled weight decay")
    t.add_argument("--overwrite", action="store_true", help="train again over an existing run")
    t.add_argument("--no-progress", dest="progress", action="store_false")
    return p


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    p = parser()
    args = p.parse_args(argv)
    if args.command == "collect":
        out = pathlib.Path(args.out)
        if out.exists() and not args.overwrite:
            p.error(f"--out {out}: exists (pass --overwrite to replace it)")
        command = "quadgain-distill " + shlex.join(sys.argv[1:] if argv is None else argv)
        try:
            data = distill.collect(args.teacher, "quick" if args.quick else "full", command, args.progress)
        except ValueError as e:  # the teacher's export (RegulatorError names the file and field)
            p.error(f"--teacher {args.teacher}: {e}")
        distill.save(out, data)
        print(json.dumps(distill.metadata(data)["parts"]))
        return 0
    try:
        parse_transformer_size(args.transformer_size)
    except ValueError as e:
        p.error(f"--transformer-size: {e}")
    cfg = distill.DistillConfig(**{k: v for k, v in vars(args).items() if k != "command"})
    try:
        summary = distill.train(cfg)
    except (FileExistsError, FileFieldError, ValueError) as e:
        p.error(str(e))
    print(json.dumps({"selected": summary["selected"], "epochs": len(summary["history"])}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
