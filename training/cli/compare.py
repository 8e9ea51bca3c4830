r"""``quadgain-compare``: architectures x training-set sizes x seeds of the imitation regulator,
each flown on validation episodes against alpha = 0 (issue 19; :mod:`training.compare`).

Commands::

    quadgain-compare --train data/train.npz --val data/val.npz --out runs/compare \
        --models transformer,mlp,gru --seeds 0,1,2 --val-episodes 0:32      # models at equal data
    quadgain-compare --train data/train480.npz --val data/val.npz --out runs/curve \
        --models transformer --sizes 48,144,480 --seeds 0,1,2                # the learning curve

Writes ``OUT/results.json`` / ``OUT/results.csv`` and one folder per run (its export,
``log.csv``, ``row.json``); a rerun keeps the runs already done.
"""

from __future__ import annotations

import argparse
import json

from training.cli.args import parse_range
from training.compare import CompareConfig, run
from training.evaluate import parse_length
from training.model import ARCHITECTURES


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split(",") if v.strip())


def _models(text: str) -> tuple[str, ...]:
    names = tuple(v.strip() for v in text.split(",") if v.strip())
    bad = [n for n in names if n not in ARCHITECTURES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"models are among {', '.join(ARCHITECTURES)}, got {text!r}")
    return names


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    D = CompareConfig
    p = argparse.ArgumentParser(prog="quadgain-compare", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--train", required=True, help="training labels (.npz of quadgain-label)")
    p.add_argument("--val", required=True, help="validation labels (the imitation loss and epoch selection)")
    p.add_argument("--out", required=True, help="grid folder")
    p.add_argument("--models", type=_models, default=D.models, help="comma-separated architectures")
    p.add_argument("--sizes", type=_ints, default=None,
                   help="training episodes per point, the dataset's first N (default: all of it)")
    p.add_argument("--seeds", type=_ints, default=D.seeds, help="initialisation seeds")
    p.add_argument("--epochs", type=int, default=D.epochs)
    p.add_argument("--val-split", default=D.val_split, choices=("validation", "train"),
                   help="the split flown (never test: the test split is flown once, by make_regulator)")
    p.add_argument("--val-episodes", type=parse_range, default=list(D.val_episodes), help="episodes flown, A:B")
    p.add_argument("--no-rust", dest="rust", action="store_false", help="skip the Rust evaluation of the transformers")
    p.add_argument("--box-targets", action="store_true",
                   help="fit the labels projected into the certified box (quadgain-imitate --box-targets)")
    p.add_argument("--threads", type=int, default=D.threads)
    p.add_argument("--length", type=parse_length, default=D.length,
                   help="validation flights: full (60 s synthetic, EuRoC whole; default) or seconds (12: the labels' length)")
    p.add_argument("--progress", action="store_true")
    args = p.parse_args(argv)
    cfg = CompareConfig(**{**vars(args), "val_episodes": tuple(args.val_episodes)})
    doc = run(cfg)
    print(json.dumps({"zero": doc["zero"], "summary": doc["summary"]}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
