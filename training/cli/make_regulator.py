"""``quadgain-make-regulator``: the shipped regulator, end to end, with one command (``make regulator``).

Stages (each a command of this package, run as ``python -m training.cli.<command>`` in a
subprocess and logged; a stage whose output exists and is complete is skipped, so an
interrupted run continues where it stopped)::

    1. labels      quadgain-label --split train --episodes 0:T   and   --split validation --episodes 0:V
    2. imitation   quadgain-imitate (Eq. 16, weight decay, the epoch with the lowest validation
                   loss): the shipped regulator
    3. ppo         (only with --ppo-from-imitation) quadgain-train-sb3: PPO on the training split,
                   the actor initialised from the imitation export; evaluated beside it, not
                   shipped (benchmarks/RESULTS.md: it drifted 2x worse on nominal flight)
    4. evaluate    quadgain-eval-regulators on the test split (unseen paths and seeds; the oracle
                   flies the same episodes) and on the nominal EuRoC episodes
    5. install     the imitation export rewritten as tuned/regulator.{json,safetensors}, its
                   manifest's ``provenance`` recording the commands, seeds, budgets, wall
                   times, the git revision and the evaluation

then ``cargo build --release`` embeds it (``quadgain fly --controller hybrid`` and
``quadgain.load_regulator()`` fly it). ``--quick`` shrinks every budget (a smoke run: its
regulator is not worth shipping, and it is not installed unless ``--install`` is given).
Run it in a checkout (the stages run there, and the provenance records its git revision)::

    quadgain-make-regulator --out runs/regulator --install tuned
    quadgain-make-regulator --out runs/regulator --ppo-from-imitation   # + the PPO comparison
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shlex
import subprocess
import sys
import time

from training import export as export_mod
from training.files import write_text_atomic

#: The checkout that holds the ``training`` package (the stages run there).
ROOT = pathlib.Path(__file__).resolve().parents[2]
#: The commands whose progress bars ``--no-progress`` turns off.
_WITH_PROGRESS = ("label", "imitate", "train_sb3")

#: the budget of the shipped regulator (``--quick``: the smoke budget of the tests)
BUDGETS = {
    "full": {"train_episodes": 48, "val_episodes": 12, "epochs": 30, "ppo_steps": 122_880, "ppo_envs": 8,
             "test_episodes": 32, "nominal_episodes": 5},
    "quick": {"train_episodes": 2, "val_episodes": 1, "epochs": 1, "ppo_steps": 256, "ppo_envs": 2,
              "test_episodes": 2, "nominal_episodes": 1},
}
#: imitation settings (weight decay and validation-loss model selection against the overfit
#: measured in benchmarks/RESULTS.md)
IMITATION = {"batch_size": 128, "lr": 1e-3, "weight_decay": 1e-2, "seed": 0}
#: PPO settings beyond training/hyperparams/ppo.yml (--ppo-from-imitation)
PPO_SEED = 0
PPO_EVAL_SEED = 1_000_000


def git_rev() -> str:
    """The checkout's commit (with ``-dirty`` when files differ), or ``unknown``."""
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True,
                               text=True, check=True).stdout.strip()
        return rev + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


class Pipeline:
    """Runs the stages into ``out``, logging each command and its wall time to ``out/stages.json``."""

    def __init__(self, out: pathlib.Path, progress: bool) -> None:
        """Args: out: run folder; progress: show the stages' bars."""
        self.progress = progress
        out.mkdir(parents=True, exist_ok=True)
        self.log_path = out / "stages.json"
        self.log = json.loads(self.log_path.read_text()) if self.log_path.exists() else {}

    def run(self, name: str, command: str, args: list[str], done: pathlib.Path) -> None:
        """Run ``python -m training.cli.<command> args`` unless ``done`` exists.

        A stage done before keeps its logged record.
        """
        if done.exists() and name in self.log:
            print(f"[{name}] done before ({done}), skipped", flush=True)
            return
        cmd = [sys.executable, "-m", f"training.cli.{command}", *args]
        if not self.progress and command in _WITH_PROGRESS:
            cmd.append("--no-progress")
        print(f"[{name}] {shlex.join(cmd)}", flush=True)
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, cwd=ROOT, env={**os.environ, "OMP_NUM_THREADS": "1"})
        shown = [os.path.relpath(c, ROOT) if os.path.isabs(c) and c.startswith(str(ROOT)) else c for c in cmd[1:]]
        self.log[name] = {"command": "python " + shlex.join(shown), "wall_s": round(time.perf_counter() - t0, 1)}
        write_text_atomic(self.log_path, json.dumps(self.log, indent=2) + "\n")


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    p = argparse.ArgumentParser(prog="quadgain-make-regulator", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="runs/regulator", help="run folder (stages resume from it)")
    p.add_argument("--install", metavar="DIR", help="write DIR/regulator.{json,safetensors} (the shipped files: tuned)")
    p.add_argument("--quick", action="store_true", help="smoke budget (tests); never installed without --install")
    p.add_argument("--ppo-from-imitation", action="store_true",
                   help="also fine-tune the imitation export with PPO and evaluate it beside (not shipped)")
    p.add_argument("--threads", type=int, default=2, help="Rust threads for labels and evaluation")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    args = p.parse_args(argv)
    budget = BUDGETS["quick" if args.quick else "full"]
    out = pathlib.Path(args.out).resolve()
    pipe = Pipeline(out, args.progress)

    labels = out / "labels"
    labels.mkdir(parents=True, exist_ok=True)
    train, val = labels / "train.npz", labels / "val.npz"
    pipe.run("labels_train", "label", ["--split", "train", "--episodes", f"0:{budget['train_episodes']}",
                                       "--out", str(train), "--threads", str(args.threads)], train)
    pipe.run("labels_val", "label", ["--split", "validation", "--episodes", f"0:{budget['val_episodes']}",
                                     "--out", str(val), "--threads", str(args.threads)], val)

    imit = out / "imitation"
    pipe.run("imitation", "imitate", [
        "--train", str(train), "--val", str(val), "--out", str(imit), "--epochs", str(budget["epochs"]),
        "--batch-size", str(IMITATION["batch_size"]), "--lr", str(IMITATION["lr"]),
        "--weight-decay", str(IMITATION["weight_decay"]), "--select", "val", "--seed", str(IMITATION["seed"]),
        "--overwrite"], imit / "imitation.json")

    ppo = out / "ppo"
    if args.ppo_from_imitation:
        ppo_args = ["--out", str(ppo), "--seed", str(PPO_SEED), "--eval-seed", str(PPO_EVAL_SEED),
                    "--hyperparams", f"n_timesteps:{budget['ppo_steps']}", f"n_envs:{budget['ppo_envs']}"]
        if args.quick:
            ppo_args += ["n_steps:64", "batch_size:64", "n_epochs:1", "eval_freq:128", "n_eval_episodes:1",
                         "n_heldout_episodes:2", "checkpoint_freq:1000000"]
        pipe.run("ppo", "train_sb3", [*ppo_args, "--init", str(imit)], ppo / "heldout.json")

    evals = {}
    for split, n in (("test", budget["test_episodes"]), ("nominal", budget["nominal_episodes"])):
        path = out / f"evaluate_{split}.json"
        regs = ["--regulator", f"shipped={imit}"]
        if args.ppo_from_imitation:
            regs += ["--regulator", f"ppo_from_imitation={ppo / 'regulator'}"]
        pipe.run(f"evaluate_{split}", "evaluate", [
            "--split", split, "--episodes", f"0:{n}", *regs, "--threads", str(args.threads), "--out", str(path)], path)
        evals[split] = summarise(json.loads(path.read_text()))

    provenance = {
        "command": "quadgain-make-regulator " + shlex.join(sys.argv[1:] if argv is None else argv),
        "pipeline": "training/cli/make_regulator.py",
        "git_rev": git_rev(),
        "shipped": "imitation (quadgain-imitate, the epoch with the lowest validation loss)",
        "seeds": {"imitation_init": IMITATION["seed"],
                  **({"ppo": [PPO_SEED, PPO_SEED + budget["ppo_envs"]], "ppo_eval": PPO_EVAL_SEED}
                     if args.ppo_from_imitation else {}),
                  "labels": "training split episodes 0:{} and validation 0:{} of the default distribution".format(
                      budget["train_episodes"], budget["val_episodes"])},
        "budget": {**{k: v for k, v in budget.items() if args.ppo_from_imitation or not k.startswith("ppo")},
                   "imitation": IMITATION},
        "stages": pipe.log,
        "evaluation": evals,
        # the stages' own wall times, summed (a resumed run adds only what it ran itself)
        "wall_s": round(sum(v["wall_s"] for v in pipe.log.values()), 1),
    }
    write_text_atomic(out / "provenance.json", json.dumps(provenance, indent=2) + "\n")
    print(json.dumps(evals, indent=2))
    if args.install:
        model = export_mod.load(imit)
        w, m = export_mod.export(model, pathlib.Path(args.install), name="regulator", provenance=provenance)
        print(f"installed {w} and {m}; rebuild (cargo build --release) to embed it", flush=True)
    return 0


def summarise(result: dict) -> dict:
    """The evaluation's headline figures per behaviour (the per-episode ratios stay in the JSON)."""
    return {
        "episodes": len(result["episodes"]),
        "alpha0_rmse_m": round(result["zero_rmse_m"], 5),
        "alpha0_crashes": result["zero_crashes"],
        "behaviours": {
            name: {k: (round(v, 4) if isinstance(v, float) else v) for k, v in b.items() if k != "per_episode"}
            for name, b in result["behaviours"].items()
        },
    }


if __name__ == "__main__":
    raise SystemExit(main())
