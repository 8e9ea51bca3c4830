"""``quadgain-train-sb3``: the Table-2 regulator trained with stable-baselines3 PPO or SAC.

Usage::

    quadgain-train-sb3 --out runs/ppo [--algo ppo|sac]
        [--hyperparams-file training/hyperparams/<algo>.yml] [--env quadgain/Track-v0]
        [--init DIR] [--seed 0] [--eval-seed 1000000] [--hyperparams n_timesteps:20000 ...]
    quadgain-train-sb3 --out runs/ppo --heldout-only     # re-fly a finished run's held-out seeds

The policy's actor is the GainTransformer (:mod:`training.rl.policies`), trained on the Rust
``QuadgainVecEnv``, evaluated on held-out seeds reseeded before every evaluation, exported
for the Rust forward pass, and flown against alpha = 0 on the held-out seeds
(:mod:`training.rl.train`, which lists the run folder's files). Hyper-parameters come from an
RL-Zoo-layout YAML keyed by env id (default ``training/hyperparams/<algo>.yml``, which the
stock RL Zoo reads too: :mod:`training.rl.hyperparams`); ``--hyperparams key:value ...``
overrides entries (values parsed as YAML), as RL Zoo's ``--hyperparams``.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib

from training.rl.algos import ALGOS
from training.rl.heldout import rerun_heldout
from training.rl.hyperparams import default_hyperparams, load_hyperparams, parse_override
from training.rl.train import train

#: The summary keys printed at the end.
SUMMARY_KEYS = (
    "steps",
    "wall_s",
    "steps_per_s",
    "heldout_seeds",
    "rmse_policy_m",
    "rmse_alpha0_m",
    "rmse_ratio",
    "rmse_ratio_no_crash",
    "median_per_seed_ratio",
    "mean_abs_alpha_policy",
    "crashes_policy",
    "crashes_alpha0",
)


def parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = argparse.ArgumentParser(prog="quadgain-train-sb3", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, metavar="DIR", help="run folder")
    p.add_argument("--env", default="quadgain/Track-v0", help="env id = YAML entry")
    p.add_argument("--algo", choices=sorted(ALGOS), default="ppo",
                   help="stable-baselines3 algorithm (default ppo); ignored with --heldout-only, which "
                   "reads the run's config.json")
    p.add_argument("--hyperparams-file", "-f", default=None,
                   help="RL-Zoo-layout YAML (default training/hyperparams/<algo>.yml)")
    p.add_argument("--hyperparams", "-params", nargs="*", default=[], metavar="KEY:VALUE",
                   help="override YAML entries, values parsed as YAML (e.g. n_timesteps:20000)")
    p.add_argument("--seed", type=int, default=0, help="training seed (env i = seed + i)")
    p.add_argument("--eval-seed", type=int, default=1_000_000, help="held-out master seed of eval env 0")
    p.add_argument("--init", metavar="DIR", help="start the actor from an export (quadgain-export, quadgain-imitate)")
    p.add_argument("--heldout-only", action="store_true",
                   help="do not train: re-fly --out's regulator/ and alpha = 0 on its held-out seeds "
                   "(from its config.json), rewrite heldout.json and learning_curve.png")
    p.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    p.add_argument("--verbose", type=int, default=0, help="SB3 verbosity")
    return p


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point.

    Args:
        argv: Arguments (``sys.argv[1:]`` if ``None``).

    Returns:
        Process exit code: 1 if a held-out RMSE is not finite.
    """
    args = parser().parse_args(argv)
    out = pathlib.Path(args.out)
    if args.heldout_only:
        summary = rerun_heldout(out)
    else:
        hp_file = args.hyperparams_file or default_hyperparams(args.algo)
        hp = load_hyperparams(hp_file, args.env, parse_override(args.hyperparams), args.algo)
        summary = train(out, args.env, hp, seed=args.seed, eval_seed=args.eval_seed, init=args.init,
                        progress=not args.no_progress, verbose=args.verbose, algo=args.algo)
    print(json.dumps({k: summary[k] for k in SUMMARY_KEYS if k in summary}, indent=2))
    return 0 if all(math.isfinite(summary[k]) for k in ("rmse_policy_m", "rmse_alpha0_m")) else 1


if __name__ == "__main__":
    raise SystemExit(main())
