"""``quadgain-rllib-ppo``: PPO on RLlib (Ray) with the Table-2 GainTransformer as the actor.

Commands::

    quadgain-rllib-ppo --out runs/rllib_ppo                       # local Ray, 2 env runners
    quadgain-rllib-ppo --out runs/rllib_ppo --ray auto --env-runners 16 --iterations 200
    target/release/quadgain fly --controller hybrid --regulator runs/rllib_ppo/regulator

The RLModule, the env registration and the mapping of the SB3 YAML onto RLlib's names:
:mod:`training.distributed.rllib_ppo` (needs ``pip install 'quadgain[ray]'``). Outputs under
``--out``: ``regulator/`` (the export), ``checkpoint/``, ``progress.json`` and ``config.json``.
"""

from __future__ import annotations

import argparse
import json
import pathlib

from training.rl.hyperparams import DEFAULT_HYPERPARAMS, load_hyperparams, parse_override


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(prog="quadgain-rllib-ppo", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, help="run folder")
    parser.add_argument("--env", default="quadgain/Track-v0", help="quadgain Gymnasium id (YAML entry)")
    parser.add_argument("--hyperparams-file", default=str(DEFAULT_HYPERPARAMS))
    parser.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY:VALUE")
    parser.add_argument("--iterations", type=int, default=10, help="PPO iterations (train batches)")
    parser.add_argument("--env-runners", type=int, default=2, help="remote EnvRunner actors")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                        help="Ray address (default: start Ray locally)")
    args = parser.parse_args(argv)
    from training.distributed import rllib_ppo  # imports Ray (RayNotInstalledError names the extra)

    hp = load_hyperparams(args.hyperparams_file, args.env, parse_override(args.hyperparams))
    summary = rllib_ppo.train(pathlib.Path(args.out), args.env, hp, iterations=args.iterations,
                              env_runners=args.env_runners, seed=args.seed, address=args.ray or None)
    last = summary["progress"][-1] if summary["progress"] else {}
    print(json.dumps({"out": args.out, "iterations": args.iterations, **last}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
