r"""``quadgain-eval-regulators``: RMSE ratio against alpha = 0 of the oracle and of exports.

Commands::

    quadgain-eval-regulators --split validation --episodes 0:12 --regulator imitation=runs/imit
    quadgain-eval-regulators --split nominal --episodes 0:4 --regulator imitation=runs/imit
    quadgain-eval-regulators --split validation --episodes 0:12 --length 12        # the 12 s figures
    quadgain-eval-regulators --split validation --episodes 0:12 --wind-scale 3:4 --perturbation 0
    quadgain-eval-regulators --split test --episodes 1032:1064 --final-test ...    # make regulator only

Every behaviour flies the same episodes of the split (:mod:`training.evaluate`: paired against
alpha = 0, full length by default); prints the JSON (mean, median, ratio of means, worst,
crashes, crashes where alpha = 0 flies, the share of the oracle's reduction, nominal +1 %).
The test split and ``nominal_test`` are refused without ``--final-test``: they are flown once,
by ``quadgain-make-regulator``'s last stage.
"""

from __future__ import annotations

import argparse
import json
import pathlib

from training.cli.args import parse_range
from training.evaluate import FINAL_SPLITS, TEST_FIRST_EPISODE, evaluate, parse_length
from training.files import write_text_atomic


def parse_pair(text: str) -> list[float]:
    """``"lo:hi"`` -> ``[lo, hi]`` (a ``--wind-scale`` argument)."""
    lo, hi = (float(x) for x in text.split(":"))
    return [lo, hi]


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    p = argparse.ArgumentParser(prog="quadgain-eval-regulators", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--split", default="validation", help="train, validation, test, nominal or nominal_test")
    p.add_argument("--episodes", type=parse_range, default=parse_range("0:8"))
    p.add_argument("--regulator", action="append", default=[], metavar="NAME=DIR", help="a learned regulator")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--no-oracle", dest="oracle", action="store_false", help="skip the (costly) oracle")
    p.add_argument("--length", type=parse_length, default="full",
                   help="'full' (synthetic 60 s, EuRoC whole; default) or seconds (12: the labels' length)")
    p.add_argument("--distribution", help="distribution spec JSON file (default: the built-in spec)")
    p.add_argument("--wind-scale", type=parse_pair, metavar="LO:HI", help="override the spec's wind_scale")
    p.add_argument("--perturbation", type=float, help="override the spec's perturbation half-width")
    p.add_argument("--settings", default="{}", help="oracle settings: JSON text (over the defaults)")
    p.add_argument("--final-test", action="store_true",
                   help="fly the test split / nominal_test (quadgain-make-regulator's last stage only)")
    p.add_argument("--out", help="also write the JSON here")
    args = p.parse_args(argv)
    if args.split in FINAL_SPLITS and not args.final_test:
        p.error(f"--split {args.split} is flown once, by quadgain-make-regulator's final stage (--final-test)")
    if args.split == "test" and min(args.episodes) < TEST_FIRST_EPISODE:
        p.error(f"test episodes below {TEST_FIRST_EPISODE} were flown in earlier reports and are retired")
    spec = None
    if args.distribution or args.wind_scale or args.perturbation is not None:
        from quadgain import _core

        spec = (json.loads(pathlib.Path(args.distribution).read_text()) if args.distribution
                else json.loads(_core.default_distribution()))
        if args.wind_scale:
            spec["wind_scale"] = args.wind_scale
        if args.perturbation is not None:
            spec["perturbation"] = args.perturbation
    regs = dict(r.split("=", 1) for r in args.regulator)
    result = evaluate(args.split, args.episodes, regs, threads=args.threads, oracle=args.oracle, spec=spec,
                      settings=json.loads(args.settings), length=args.length)
    if spec is not None:
        result["spec_overrides"] = {k: v for k, v in (("wind_scale", args.wind_scale),
                                                      ("perturbation", args.perturbation),
                                                      ("distribution", args.distribution)) if v is not None}
    text = json.dumps(result, indent=2)
    if args.out:
        write_text_atomic(args.out, text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
