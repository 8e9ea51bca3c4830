r"""``quadgain-eval-regulators``: RMSE ratio against alpha = 0 of the oracle and of exports.

Commands::

    quadgain-eval-regulators --split test --episodes 0:12 \
        --regulator imitation=runs/imit/round0 --regulator dagger=runs/imit
    quadgain-eval-regulators --split nominal --episodes 0:5 --regulator dagger=runs/imit

Every behaviour flies the same episodes of the split (:mod:`training.evaluate`); prints the
JSON (mean, median, ratio of means, worst, crashes, the share of the oracle's reduction).
"""

from __future__ import annotations

import argparse
import json

from training.cli.args import parse_range
from training.evaluate import evaluate
from training.files import write_text_atomic


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    p = argparse.ArgumentParser(prog="quadgain-eval-regulators", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--split", default="test", help="train, validation, test or nominal")
    p.add_argument("--episodes", type=parse_range, default=parse_range("0:8"))
    p.add_argument("--regulator", action="append", default=[], metavar="NAME=DIR", help="a learned regulator")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--no-oracle", dest="oracle", action="store_false", help="skip the (costly) oracle")
    p.add_argument("--out", help="also write the JSON here")
    args = p.parse_args(argv)
    regs = dict(r.split("=", 1) for r in args.regulator)
    result = evaluate(args.split, args.episodes, regs, threads=args.threads, oracle=args.oracle)
    text = json.dumps(result, indent=2)
    if args.out:
        write_text_atomic(args.out, text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
