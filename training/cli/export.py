"""``quadgain-export``: write a GainTransformer export (safetensors + JSON manifest).

Commands::

    quadgain-export --random --seed 0 --out DIR [--name model]
    quadgain-export --fixture rust/nn/tests/fixtures/
    quadgain-export --sb3 logs/ppo/quadgain-Track-v0_1/quadgain-Track-v0.zip --out DIR [--algo ppo]

``--random`` writes ``DIR/<name>.safetensors`` and ``DIR/<name>.json`` for a randomly
initialised (Table-2) model. ``--fixture`` writes the parity fixtures that ``cargo test -p
quadgain-nn`` checks without Python. ``--sb3`` exports the actor of a saved stable-baselines3
model whose policy is a GainTransformer policy (``quadgain-train-sb3``'s zips, or a stock RL
Zoo run on ``training/hyperparams/<algo>.yml``), so ``quadgain fly --regulator DIR`` flies
it. The format: :mod:`training.export` and ``training/README.md``.
"""

from __future__ import annotations

import argparse
import pathlib

from training.export import export, make_fixture
from training.model import build_model


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point.

    Args:
        argv: Arguments (``sys.argv[1:]`` if ``None``).

    Returns:
        Process exit code.
    """
    parser = argparse.ArgumentParser(prog="quadgain-export", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--random", action="store_true", help="export a randomly initialised model")
    mode.add_argument("--fixture", metavar="DIR", help="write the Rust parity fixtures to DIR")
    mode.add_argument("--sb3", metavar="ZIP", help="export the actor of a saved SB3 model")
    parser.add_argument("--seed", type=int, default=0, help="initialisation seed (--random)")
    parser.add_argument("--algo", choices=("ppo", "sac"), default="ppo", help="the algorithm that saved --sb3")
    parser.add_argument("--out", metavar="DIR", help="output directory (--random, --sb3)")
    parser.add_argument("--name", default="model", help="file stem inside --out")
    args = parser.parse_args(argv)
    if args.fixture:
        make_fixture(args.fixture)
        return 0
    if not args.out:
        parser.error("--random and --sb3 need --out DIR")
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.sb3:
        from training.rl.algos import load_actor  # stable-baselines3 only here

        model = load_actor(args.sb3, args.algo)
    else:
        model = build_model(seed=args.seed)
    weights, manifest = export(model, out, args.name)
    print(manifest)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
