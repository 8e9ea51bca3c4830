r"""``quadgain-imitate``: supervised imitation of oracle labels, with DAgger rounds, then export.

Commands::

    quadgain-imitate --train data/train.npz --val data/val.npz --out runs/imit \
        --epochs 20 --dagger-rounds 1 --dagger-episodes 16
    quadgain-imitate ... --resume             # continue OUT/checkpoint.pt with the same losses
    quadgain fly --controller hybrid --regulator runs/imit   # or quadgain.load_regulator(...)

The training, its checkpoints and DAgger: :mod:`training.imitate`. ``OUT`` gets
``checkpoint.pt``, ``log.csv``, the export (``model.{json,safetensors}``), ``imitation.json``
and, per DAgger round, ``round<r>/`` (the learner that flew) and ``dagger<r>.npz``.
"""

from __future__ import annotations

import argparse
import json

from training.imitate import ImitationConfig, run
from training.model import ARCHITECTURES

#: The defaults (one owner: the config).
D = ImitationConfig


def parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = argparse.ArgumentParser(prog="quadgain-imitate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--train", required=True, help="training dataset (.npz of quadgain-label)")
    p.add_argument("--val", help="validation dataset")
    p.add_argument("--out", required=True, help="run folder: checkpoint, log.csv, export")
    p.add_argument("--model", choices=ARCHITECTURES, default=D.model,
                   help="the Table-2 transformer (shipped), or a small network over the same window: an MLP over "
                        "the flattened window or a GRU (exported in training.export_small's format, which rust/nn "
                        "does not read; no DAgger)")
    p.add_argument("--transformer-size", default=D.transformer_size, metavar="D_MODEL,LAYERS,HEADS,FFN",
                   help="a transformer other than Table 2's 64,3,4,256 (e.g. 32,3,4,128); rust/nn reads any size")
    p.add_argument("--train-episodes", type=int, default=D.train_episodes,
                   help="use only the training dataset's first N episodes (learning curves)")
    p.add_argument("--box-targets", action="store_true",
                   help="fit alpha* projected into the certified box (what flies) instead of the oracle's raw alpha*")
    p.add_argument("--epochs", type=int, default=D.epochs, help="epochs per round")
    p.add_argument("--batch-size", type=int, default=D.batch_size)
    p.add_argument("--lr", type=float, default=D.lr)
    p.add_argument("--seed", type=int, default=D.seed)
    p.add_argument("--weight-decay", type=float, default=D.weight_decay,
                   help="decoupled weight decay (AdamW) when > 0; 0 (default) is plain Adam")
    p.add_argument("--select", choices=("last", "val"), default=D.select,
                   help="export the last epoch's weights, or those of the epoch with the lowest validation loss "
                        "(over all rounds; needs --val)")
    p.add_argument("--std-floor", type=float, default=D.std_floor, help="floor of the feature std")
    p.add_argument("--dagger-rounds", type=int, default=D.dagger_rounds, help="DAgger rounds after round 0")
    p.add_argument("--dagger-episodes", type=int, default=D.dagger_episodes, help="training episodes flown per round")
    p.add_argument("--dagger-start", type=int, default=D.dagger_start, help="first training-episode index for DAgger")
    p.add_argument("--threads", type=int, default=D.threads, help="Rust threads for DAgger labelling")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    p.add_argument("--overwrite", action="store_true", help="start afresh over an existing run")
    p.add_argument("--stop-after", type=int, help="stop after this many epochs in all (tests of --resume)")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    return p


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    summary = run(ImitationConfig(**vars(parser().parse_args(argv))))
    last = summary["history"][-1] if summary["history"] else {}
    print(json.dumps({"epochs": len(summary["history"]), "last": last, "stopped": summary["stopped"],
                      "selected": summary.get("selected")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
