"""``quadgain-make-regulator``: the shipped regulator, end to end, with one command (``make regulator``).

Stages (each a command of this package, run as ``python -m training.cli.<command>`` in a
subprocess and logged; a stage whose output exists and is complete is skipped, so an
interrupted run continues where it stopped)::

    1. labels      quadgain-label --split train, in nested parts (1x = episodes 0:48, 3x = 0:144,
                   10x = 0:480: each part labels only the episodes the smaller sets lack, then
                   the parts are joined), and --split validation --episodes 0:V; or the files of
                   --labels DIR (``--labels-only`` writes such a folder, with content digests)
    2. imitation   quadgain-imitate (Eq. 16, weight decay, the epoch with the lowest validation
                   loss), once per initialisation seed (0, 1, 2), two at a time (one per core)
    3. ppo         (only with --ppo-from-imitation) quadgain-train-sb3: PPO on the training split,
                   the actor initialised from seed 0's imitation and anchored to it (a
                   behaviour-cloning term, a nominal-flight share), beside seed 2's imitation;
                   evaluated beside the imitation, not shipped
    4. selection   every export copied into the deployment box (OUTPUT_BOUNDS, OUT/deployed),
                   then quadgain-eval-regulators on the validation split and on the nominal set, at
                   full length, paired against alpha = 0: the shipped seed is the best on
                   validation within the bounds (:func:`choose`, ``selection.json``); every
                   choice is made on these (and on the validation loss), never on the test split
    5. distill     (only with --distill D,L,H,F, as ``make regulator`` runs it) the chosen seed,
                   in its box, is the teacher: quadgain-distill collect flies it on-policy
                   (training episodes and canyon-like ones: :mod:`training.distill`) and keeps
                   its windows and alpha, then quadgain-distill train fits one student of that
                   size per imitation seed, two at a time; the students, in the same box, fly
                   validation and the nominal set, and the same rule (:func:`choose`,
                   ``selection_distilled.json``) picks one; it ships if it is eligible,
                   otherwise the teacher does
    6. test        the test split (episodes 1032:1064, never flown before; the oracle beside)
                   and the test path's nominal flight (``nominal_test``), at full length, flown
                   ONCE, last, by the shipped regulator, the other seeds, the teacher and the
                   other students when distilled, and PPO; the provenance records the commands,
                   the number of test flights and the figures over seeds (mean, spread)
    7. install     the shipped export rewritten as tuned/regulator.{json,safetensors}, its
                   manifest's ``provenance`` recording the commands, seeds, budgets, wall
                   times, the git revision, the label digests and the evaluation

then ``cargo build --release`` embeds it (``quadgain fly --controller hybrid`` and
``quadgain.load_regulator()`` fly it). ``--quick`` shrinks every budget (a smoke run: its
regulator is not worth shipping, and it is not installed unless ``--install`` is given).
``--data-scale K`` trains on the K x set (1, 3 or 10; the learning curve), ``--labels DIR``
takes the label files from DIR instead of labelling. Run it in a checkout (the stages run there,
and the provenance records its git revision)::

    quadgain-make-regulator --out runs/regulator --install tuned
    quadgain-make-regulator --out runs/regulator --ppo-from-imitation --distill 32,3,4,128 --install tuned  # make regulator
    quadgain-make-regulator --out runs/regulator --ppo-from-imitation   # + the PPO comparison
    quadgain-make-regulator --labels-only --out /work/data19            # the 1x/3x/10x + validation labels
    quadgain-make-regulator --out runs/r3 --labels /work/data19/labels --data-scale 3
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
from training.evaluate import TEST_FIRST_EPISODE
from training.files import write_text_atomic
from training.model import parse_transformer_size

#: The checkout that holds the ``training`` package (the stages run there).
ROOT = pathlib.Path(__file__).resolve().parents[2]
#: The commands whose progress bars ``--no-progress`` turns off.
_WITH_PROGRESS = ("label", "imitate", "train_sb3", "distill")

#: the labels of the shipped regulator before issue 19: training episodes of the "1x" set
BASE_TRAIN_EPISODES = 48
#: the data sizes of the learning curve (multiples of the 1x set; each set holds the smaller ones)
DATA_SCALES = (1, 3, 10)
#: the imitation's initialisation seeds: each trained alike, two at a time (one per core); the
#: shipped one is chosen on validation (:func:`choose`) and all of them fly the test split, so
#: its figures come with their spread over seeds
IMITATION_SEEDS = (0, 1, 2)
#: the budget of the shipped regulator (``--quick``: the smoke budget of the tests). Episode
#: counts: ``base_train`` x ``data_scale`` training episodes (12 s), ``val_episodes`` validation
#: label episodes (the validation loss), ``val_eval_episodes`` validation flights and the nominal
#: set (selection), ``test_episodes`` test flights from index ``test_first`` (the test report;
#: :data:`training.evaluate.TEST_FIRST_EPISODE`, 1032: 1000:1032 were flown once by the issue-19
#: regulator without the deployment box below, so the regulator with it is tested on episodes no
#: choice has seen)
BUDGETS = {
    "full": {"base_train": BASE_TRAIN_EPISODES, "data_scale": 10, "val_episodes": 32, "epochs": 30,
             "ppo_steps": 61_440, "ppo_envs": 8, "val_eval_episodes": 16, "nominal_episodes": 4,
             "test_first": TEST_FIRST_EPISODE, "test_episodes": 32, "nominal_test_episodes": 1, "length": "full",
             "imitation_seeds": IMITATION_SEEDS},
    "quick": {"base_train": 2, "data_scale": 1, "val_episodes": 1, "epochs": 1, "ppo_steps": 256, "ppo_envs": 2,
              "imitation_seeds": (0, 1),
              "val_eval_episodes": 2, "nominal_episodes": 1, "test_first": TEST_FIRST_EPISODE, "test_episodes": 2,
              "nominal_test_episodes": 1, "length": "2"},
}
#: imitation settings (weight decay and validation-loss model selection against the overfit
#: measured in benchmarks/RESULTS.md)
IMITATION = {"batch_size": 128, "lr": 1e-3, "weight_decay": 1e-2}
#: PPO settings beyond training/hyperparams/ppo.yml (--ppo-from-imitation). It starts from the
#: imitation of the first seed, fixed before any result (so it trains beside the other seeds),
#: and stays near it: the behaviour-cloning anchor toward its start (training.rl.anchor; c = 100
#: did not move it, c = 10 drifted, benchmarks/RESULTS.md) and a quarter of its episodes nominal
#: flights of the training paths (training.rl.mixed)
PPO_SEED = 0
PPO_EVAL_SEED = 1_000_000
PPO_ANCHOR = {"anchor": "init", "anchor_coef": 30, "nominal_share": 0.25}
#: The deployment box every candidate is evaluated, chosen and shipped in (the manifest's
#: ``output_bounds``, applied by the Rust forward pass after the tanh): the roll and pitch Kp
#: factors held at >= 0, every other factor free in [-1, 1] (then the certified box). The
#: students copy the teacher's lowered attitude stiffness (its 0.5 s lookahead prefers it), and
#: lowered stiffness is what loses flights in strong wind: on validation episodes 0:16 the floor
#: moves the mean ratio from 0.981 to 0.977 and the worst from 1.059 to 1.003; on urban-canyon
#: seeds 10000:10200 (not the study's 200:400) it turns 26 failures where alpha = 0 flies into 9
#: (a +-0.01 change of alpha alone flips 5-8). Chosen on those flights only, before the test
#: episodes below were flown (benchmarks/RESULTS.md, issue 19: "the attitude stiffness floor").
OUTPUT_BOUNDS = {
    "lo": [0.0, 0.0] + [-1.0] * 10,
    "hi": [1.0] * 12,
    "why": "kp_roll and kp_pitch >= 0: the attitude stiffness floor (issue 19; training/README.md)",
}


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
        self.run_parallel([(name, command, args, done)])

    @staticmethod
    def shown(cmd: list[str]) -> str:
        """The command as logged: ``python`` and the arguments, paths inside the checkout relative."""
        shown = [os.path.relpath(c, ROOT) if os.path.isabs(c) and c.startswith(str(ROOT)) else c for c in cmd[1:]]
        return "python " + shlex.join(shown)

    def run_parallel(self, stages: list[tuple[str, str, list[str], pathlib.Path]]) -> None:
        """Run the stages not done before side by side (each as :meth:`run`), and wait for all.

        One stage runs in the foreground, as :meth:`run` does; with more, each writes its output
        to ``out/logs/<name>.log`` (its last lines are printed if it fails). A failed stage
        raises ``subprocess.CalledProcessError`` after the others have finished, so the finished
        ones are logged and a rerun resumes from them.
        """
        todo = []
        for name, command, args, done in stages:
            cmd = [sys.executable, "-m", f"training.cli.{command}", *args]
            if done.exists() and name in self.log:
                before = self.log[name]["command"]
                if _same_stage(before, self.shown(cmd)):
                    print(f"[{name}] done before ({done}), skipped", flush=True)
                    continue
                # a stage's output is reused only for the very command that made it (another
                # teacher, size, seed or episode range would be recorded under a wrong name)
                raise SystemExit(f"{self.log_path.parent}: stage {name} was run as `{before}`, this run would run "
                                 f"`{self.shown(cmd)}`; use another --out, or delete {done} to run it again")
            if (not self.progress or len(stages) > 1) and command in _WITH_PROGRESS:
                cmd.append("--no-progress")
            todo.append((name, cmd))
        env = {**os.environ, "OMP_NUM_THREADS": "1"}
        logs = self.log_path.parent / "logs"
        running = []
        for name, cmd in todo:
            print(f"[{name}] {shlex.join(cmd)}", flush=True)
            if len(todo) == 1:
                out = None
            else:
                logs.mkdir(exist_ok=True)
                out = open(logs / f"{name}.log", "w")  # noqa: SIM115 (closed when the stage ends)
            running.append((name, cmd, out, time.perf_counter(),
                            subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT if out else None)))
        failed = None
        ended: dict[str, float] = {}
        while len(ended) < len(running):  # each stage's own end (not when its turn to be waited on came)
            for name, _, _, t0, proc in running:
                if name not in ended and proc.poll() is not None:
                    ended[name] = round(time.perf_counter() - t0, 1)
            if len(ended) < len(running):
                time.sleep(0.2)
        for name, cmd, out, _, proc in running:
            rc, wall = proc.returncode, ended[name]
            if out is not None:
                out.close()
            if rc != 0:
                if out is not None:
                    tail = (logs / f"{name}.log").read_text().splitlines()[-20:]
                    print(f"[{name}] failed (exit {rc}); the end of {logs / (name + '.log')}:", *tail, sep="\n", flush=True)
                failed = failed or subprocess.CalledProcessError(rc, cmd)
                continue
            self.log[name] = {"command": self.shown(cmd), "wall_s": wall}
            if len(running) > 1:
                self.log[name]["beside"] = [n for n, *_ in running if n != name]
            write_text_atomic(self.log_path, json.dumps(self.log, indent=2) + "\n")
        if failed is not None:
            raise failed


def _same_stage(logged: str, now: str) -> bool:
    """Whether a logged stage command is ``now`` up to what does not change its output: the
    progress bars (``--no-progress``) and the Rust thread count (``--threads N``: labels and
    flights are bit-identical across thread counts)."""
    def key(command: str) -> list[str]:
        words, out, skip = shlex.split(command), [], False
        for w in words:
            if skip:
                skip = False
            elif w == "--threads":
                skip = True
            elif w != "--no-progress":
                out.append(w)
        return out

    return key(logged) == key(now)


def train_parts(base: int, scales: tuple[int, ...], chunk: int | None = None) -> list[tuple[int, int]]:
    """The episode ranges labelled once each, in order: the nested sets' boundaries
    ``0, base s_1, base s_2, ...``, each gap cut into pieces of at most ``chunk`` episodes (default:
    ``base``), so an interrupted run keeps every finished piece."""
    chunk = chunk or base
    bounds = [0, *(base * k for k in sorted(set(scales)))]
    return [(a, min(a + chunk, hi)) for lo, hi in zip(bounds, bounds[1:]) for a in range(lo, hi, chunk)]


def loop_fingerprint() -> dict:
    """What the labels depend on besides their episodes: the distribution spec, the oracle
    settings, and the loop itself, as the position RMSEs (exact floats, hex) of fixed-gain
    (alpha = 0) flights of training episodes 0:4 and the first nominal sequence, 3 s each. Another
    set of tuned gains, controller or simulator change gives another fingerprint, so labels of an
    older loop are never resumed into a newer set."""
    import hashlib

    from quadgain import _core

    spec = json.loads(_core.default_distribution())
    settings = _core.default_oracle_settings()
    short = json.dumps({**spec, "duration_s": 3.0})
    flights = [_core.oracle_episodes(short, split, idx, settings, 1, "zero", None, False)["ep_rmse_m"]
               for split, idx in (("train", [0, 1, 2, 3]), ("nominal", [0]))]
    loop = hashlib.sha256(" ".join(float(x).hex() for f in flights for x in f).encode()).hexdigest()
    return {"distribution": spec, "oracle": json.loads(settings), "loop_sha256": loop}


def check_label_inputs(pipe: Pipeline, labels: pathlib.Path, fresh: bool) -> dict:
    """Refuse (or with ``fresh`` delete) label files in ``labels`` made from other inputs.

    ``labels/inputs.json`` holds :func:`loop_fingerprint` of the run that made them. A mismatch
    (the tuned gains changed, say) raises ``SystemExit`` naming the fields, unless ``fresh``:
    then the label files and their stage records are removed and labelled again.
    """
    labels.mkdir(parents=True, exist_ok=True)
    now = loop_fingerprint()
    record = labels / "inputs.json"
    if record.exists():
        before = json.loads(record.read_text())
        diff = sorted(k for k in now if before.get(k) != now[k])
        if diff and not fresh:
            raise SystemExit(f"{labels}: labels made from other inputs ({', '.join(diff)}); "
                             "pass --fresh-labels to label them again")
        if diff:
            for f in labels.glob("*.npz"):
                f.unlink()
            (labels / "labels.json").unlink(missing_ok=True)
            for k in [k for k in pipe.log if k.startswith("labels")]:
                del pipe.log[k]
            write_text_atomic(pipe.log_path, json.dumps(pipe.log, indent=2) + "\n")
    write_text_atomic(record, json.dumps(now, indent=2) + "\n")
    return now


def label_stages(pipe: Pipeline, labels: pathlib.Path, budget: dict, scales: tuple[int, ...], threads: int,
                 on_file=None) -> dict:
    """Label the nested training sets ``train_{k}x.npz`` and ``val.npz`` into ``labels``.

    Each piece of :func:`train_parts` is one ``quadgain-label`` stage; the K x set is the join of
    the pieces below ``base * K`` (so the 1x set is the first 48 episodes of the 3x set, and so
    on, with the very labels a single run over 0:base K would give: the content digests are
    equal). Order: the smallest set, the validation set, then the larger sets; each joined file
    is written (and ``on_file(digests)`` called) as soon as its pieces exist.

    Returns:
        ``{file name: content digest}`` (:func:`training.data.dataset.content_digest`).
    """
    from training.data import dataset

    labels.mkdir(parents=True, exist_ok=True)
    digests: dict = {}
    pieces = train_parts(budget["base_train"], scales)
    done: list[pathlib.Path] = []

    def val_stage() -> None:
        val = labels / "val.npz"
        pipe.run("labels_val", "label", ["--split", "validation", "--episodes", f"0:{budget['val_episodes']}",
                                         "--out", str(val), "--threads", str(threads), "--overwrite"], val)
        digests[val.name] = dataset.content_digest(dataset.load(val))

    targets = {budget["base_train"] * k: k for k in sorted(set(scales))}
    for lo, hi in pieces:
        part = labels / f"train_part_{lo}_{hi}.npz"
        name = "labels_train" if len(pieces) == 1 else f"labels_train_{lo}_{hi}"
        pipe.run(name, "label", ["--split", "train", "--episodes", f"{lo}:{hi}", "--out", str(part),
                                 "--threads", str(threads), "--overwrite"], part)
        done.append(part)
        if hi in targets:
            target = labels / f"train_{targets[hi]}x.npz"
            if not target.exists():
                loaded = [dataset.load(p) for p in done]
                dataset.save(target, loaded[0] if len(loaded) == 1 else dataset.merge(loaded))
            digests[target.name] = dataset.content_digest(dataset.load(target))
            if "val.npz" not in digests:
                val_stage()
            if on_file is not None:
                on_file(digests)
    return digests


def write_label_record(labels: pathlib.Path, digests: dict, pipe: Pipeline, budget: dict) -> None:
    """``labels/labels.json``: each file's content digest, file SHA-256, labels and episodes, the commands."""
    from quadgain import _core

    from training.data import dataset

    files = {}
    for name, digest in digests.items():
        d = dataset.load(labels / name)
        files[name] = {"content_sha256": digest, "file_sha256": dataset.fingerprint(labels / name),
                       "labels": int(len(d["alpha_star"])), "episodes": int(len(d["ep_seed"])),
                       "split": dataset.metadata(d)["split"]}
    record = {
        "files": files,
        "loop_sha256": json.loads((labels / "inputs.json").read_text())["loop_sha256"],
        "stages": {k: v for k, v in pipe.log.items() if k.startswith("labels")},
        "base_train_episodes": budget["base_train"],
        "distribution": json.loads(_core.default_distribution()),
        "oracle": json.loads(_core.default_oracle_settings()),
        "git_rev": git_rev(),
        "note": "content_sha256 covers the label and episode arrays (bit-identical across machines); "
                "file_sha256 the .npz bytes (its zip entries carry the write time)",
    }
    write_text_atomic(labels / "labels.json", json.dumps(record, indent=2) + "\n")


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    p = argparse.ArgumentParser(prog="quadgain-make-regulator", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="runs/regulator", help="run folder (stages resume from it)")
    p.add_argument("--install", metavar="DIR", help="write DIR/regulator.{json,safetensors} (the shipped files: tuned)")
    p.add_argument("--quick", action="store_true", help="smoke budget (tests); never installed without --install")
    p.add_argument("--ppo-from-imitation", action="store_true",
                   help="also fine-tune the imitation export with PPO and evaluate it beside (not shipped)")
    p.add_argument("--data-scale", type=int, choices=DATA_SCALES,
                   help=f"train on the K x label set (K x {BASE_TRAIN_EPISODES} episodes; default: the budget's)")
    p.add_argument("--labels", metavar="DIR", help="take train_{K}x.npz and val.npz from DIR instead of labelling")
    p.add_argument("--labels-only", action="store_true",
                   help=f"only label the {'/'.join(f'{k}x' for k in DATA_SCALES)} training sets and the "
                   "validation set into OUT/labels (with labels.json: digests, commands)")
    p.add_argument("--fresh-labels", action="store_true",
                   help="label again when OUT/labels was made from other inputs (gains, spec, oracle)")
    p.add_argument("--transformer-size", metavar="D_MODEL,LAYERS,HEADS,FFN",
                   help="imitate a transformer other than Table 2's 64,3,4,256 (quadgain-imitate --transformer-size; "
                        "PPO starts from the imitation's size)")
    p.add_argument("--distill", metavar="D_MODEL,LAYERS,HEADS,FFN",
                   help="also distil the chosen seed into a transformer of this size (quadgain-distill, one student "
                        "per imitation seed) and ship the best eligible student (`make regulator` passes "
                        "32,3,4,128)")
    p.add_argument("--threads", type=int, default=2, help="Rust threads for labels and evaluation")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    args = p.parse_args(argv)
    for flag, value in (("--transformer-size", args.transformer_size), ("--distill", args.distill)):
        if value is not None:
            try:
                parse_transformer_size(value)
            except ValueError as e:
                p.error(f"{flag}: {e}")
    budget = dict(BUDGETS["quick" if args.quick else "full"])
    if args.data_scale is not None:
        budget["data_scale"] = args.data_scale
    out = pathlib.Path(args.out).resolve()
    pipe = Pipeline(out, args.progress)

    if args.labels_only:
        labels = out / "labels"
        check_label_inputs(pipe, labels, args.fresh_labels)
        digests = label_stages(pipe, labels, budget, DATA_SCALES, args.threads,
                               on_file=lambda d: write_label_record(labels, d, pipe, budget))
        print(json.dumps(json.loads((labels / "labels.json").read_text())["files"], indent=2))
        return 0

    if args.labels:
        from training.data import dataset

        labels = pathlib.Path(args.labels).resolve()
        train, val = labels / f"train_{budget['data_scale']}x.npz", labels / "val.npz"
        for f in (train, val):
            if not f.exists():
                p.error(f"--labels: {f} does not exist (quadgain-make-regulator --labels-only writes it)")
        digests = {f.name: dataset.content_digest(dataset.load(f)) for f in (train, val)}
    else:
        labels = out / "labels"
        check_label_inputs(pipe, labels, args.fresh_labels)
        digests = label_stages(pipe, labels, budget, (budget["data_scale"],), args.threads)
        train, val = labels / f"train_{budget['data_scale']}x.npz", labels / "val.npz"

    imit = {seed: out / f"imitation_s{seed}" for seed in budget["imitation_seeds"]}

    def imitation(seed: int) -> tuple[str, str, list[str], pathlib.Path]:
        return (f"imitation_s{seed}", "imitate", [
            "--train", str(train), "--val", str(val), "--out", str(imit[seed]), "--epochs", str(budget["epochs"]),
            "--batch-size", str(IMITATION["batch_size"]), "--lr", str(IMITATION["lr"]),
            "--weight-decay", str(IMITATION["weight_decay"]), "--select", "val", "--seed", str(seed),
            *(("--transformer-size", args.transformer_size) if args.transformer_size else ()),
            "--overwrite"], imit[seed] / "imitation.json")

    ppo = out / "ppo"
    first_seed, *other_seeds = budget["imitation_seeds"]
    ppo_stage = None
    if args.ppo_from_imitation:
        ppo_args = ["--out", str(ppo), "--seed", str(PPO_SEED), "--eval-seed", str(PPO_EVAL_SEED),
                    "--hyperparams", f"n_timesteps:{budget['ppo_steps']}", f"n_envs:{budget['ppo_envs']}",
                    *(f"{k}:{v}" for k, v in PPO_ANCHOR.items())]
        if args.quick:
            ppo_args += ["n_steps:64", "batch_size:64", "n_epochs:1", "eval_freq:128", "n_eval_episodes:1",
                         "n_heldout_episodes:2", "checkpoint_freq:1000000"]
        ppo_stage = ("ppo", "train_sb3", [*ppo_args, "--init", str(imit[first_seed])], ppo / "heldout.json")
    # two at a time (one per core): the first seed with the second, then the rest beside PPO,
    # which starts from the first seed's export
    pipe.run_parallel([imitation(first_seed), *(imitation(s) for s in other_seeds[:1])])
    rest = [imitation(s) for s in other_seeds[1:]] + ([ppo_stage] if ppo_stage else [])
    for i in range(0, len(rest), 2):
        pipe.run_parallel(rest[i:i + 2])

    # every candidate flies in the deployment box: a bounded copy of each export (weights
    # byte for byte) under OUT/deployed, the exports themselves untouched
    trained = {f"imitation_s{seed}": imit[seed] for seed in budget["imitation_seeds"]}
    if args.ppo_from_imitation:
        trained["ppo_from_imitation"] = ppo / "regulator"
    deployed = {name: export_mod.with_output_bounds(d, out / "deployed" / name, OUTPUT_BOUNDS).parent
                for name, d in trained.items()}
    candidates = {name: deployed[name] for name in trained if name.startswith("imitation_s")}
    rl = {"ppo_from_imitation": deployed["ppo_from_imitation"]} if args.ppo_from_imitation else {}
    evals, runs = {}, {}

    def evaluate(split: str, episodes: str, regs: dict, extra: list[str], stage: str | None = None) -> None:
        stage = stage or split
        path = out / f"evaluate_{stage}.json"
        pipe.run(f"evaluate_{stage}", "evaluate", [
            "--split", split, "--episodes", episodes,
            *(a for name, d in regs.items() for a in ("--regulator", f"{name}={d}")),
            "--length", str(budget["length"]), *extra, "--threads", str(args.threads), "--out", str(path)], path)
        runs[stage] = json.loads(path.read_text())
        evals[stage] = summarise(runs[stage])

    # selection, on validation and the nominal set (alpha = 0 beside; the oracle only where its
    # share is a goal, on the test split): every imitation seed and the RL policy
    evaluate("validation", f"0:{budget['val_eval_episodes']}", {**candidates, **rl}, ["--no-oracle"])
    evaluate("nominal", f"0:{budget['nominal_episodes']}", {**candidates, **rl}, ["--no-oracle"])
    chosen = choose(evals["validation"], evals["nominal"], list(candidates))
    write_text_atomic(out / "selection.json", json.dumps(chosen, indent=2) + "\n")
    shipped_name = chosen["chosen"]
    family = candidates
    students, student_choice, distill_record = {}, None, None
    if args.distill:
        from training import distill
        from training.data.dataset import fingerprint

        # the chosen seed (in its box) is the teacher: flown on-policy, its windows and alpha
        # collected once, one student per imitation seed fitted to them, two at a time
        data = out / "distill" / "windows.npz"
        pipe.run("distill_data", "distill", ["collect", "--teacher", str(candidates[chosen["chosen"]]), "--out",
                                             str(data), "--overwrite", *(("--quick",) if args.quick else ())], data)
        meta = distill.metadata(distill.load(data))
        teacher_sha = distill.teacher_digest(candidates[chosen["chosen"]])
        if meta["teacher"]["manifest_sha256"] != teacher_sha:
            raise SystemExit(f"{data}: collected from another teacher (manifest SHA-256 "
                             f"{meta['teacher']['manifest_sha256'][:12]}..., the chosen one's is {teacher_sha[:12]}...); "
                             "delete it to collect again")
        distill_record = {"data": str(data), "sha256": fingerprint(data), "teacher": meta["teacher"],
                          "parts": meta["parts"]}
        stud = {f"distilled_s{seed}": out / f"distilled_s{seed}" for seed in budget["imitation_seeds"]}
        stages = [(name, "distill", [
            "train", "--data", str(data), "--out", str(d), "--transformer-size", args.distill,
            "--seed", name.removeprefix("distilled_s"), "--epochs", str(budget["epochs"]),
            "--batch-size", str(IMITATION["batch_size"]), "--lr", str(IMITATION["lr"]),
            "--weight-decay", str(IMITATION["weight_decay"]), "--overwrite"], d / "distill.json")
            for name, d in stud.items()]
        for i in range(0, len(stages), 2):
            pipe.run_parallel(stages[i:i + 2])
        trained.update(stud)
        students = {name: export_mod.with_output_bounds(d, out / "deployed" / name, OUTPUT_BOUNDS).parent
                    for name, d in stud.items()}
        evaluate("validation", f"0:{budget['val_eval_episodes']}", students, ["--no-oracle"], "validation_distilled")
        evaluate("nominal", f"0:{budget['nominal_episodes']}", students, ["--no-oracle"], "nominal_distilled")
        student_choice = choose_student(evals["validation_distilled"], evals["nominal_distilled"], list(students),
                                        chosen["chosen"])
        write_text_atomic(out / "selection_distilled.json", json.dumps(student_choice, indent=2) + "\n")
        if student_choice["ships"]:
            shipped_name, family = student_choice["chosen"], students
    every = {**candidates, **students}
    shipped = every[shipped_name]
    # the test split, once, last: the shipped regulator, the other seeds (the spread), the
    # teacher and the other students when distilled, and RL
    tested = {"shipped": shipped, **{n: d for n, d in every.items() if n != shipped_name}, **rl}
    first = budget["test_first"]
    evaluate("test", f"{first}:{first + budget['test_episodes']}", tested, ["--final-test"])
    evaluate("nominal_test", f"0:{budget['nominal_test_episodes']}", tested, ["--final-test", "--no-oracle"])
    seeds_summary = over_seeds(evals, shipped_name, list(family))
    teacher_seeds = over_seeds(evals, None, list(candidates)) if shipped_name in students else None

    provenance = {
        "command": "quadgain-make-regulator " + shlex.join(sys.argv[1:] if argv is None else argv),
        "pipeline": "training/cli/make_regulator.py",
        "git_rev": git_rev(),
        "shipped": (f"distilled student seed {shipped_name.removeprefix('distilled_s')} ({args.distill}; "
                    f"quadgain-distill, the epoch with the lowest validation loss) of imitation seed "
                    f"{chosen['chosen'].removeprefix('imitation_s')}" if shipped_name in students else
                    f"imitation seed {chosen['chosen'].removeprefix('imitation_s')} (quadgain-imitate, the epoch "
                    "with the lowest validation loss)"),
        "selection": "validation loss (imitation epochs), then among the seeds the validation / nominal flights "
                     "(evaluate_validation, evaluate_nominal; selection.json)"
                     + ("; with --distill the same among the students (evaluate_validation_distilled, "
                        "evaluate_nominal_distilled; selection_distilled.json)" if args.distill else "")
                     + "; the test split was flown once, after them",
        "choice": chosen,
        **({"distilled_choice": student_choice, "distill_size": args.distill} if args.distill else {}),
        "output_bounds": OUTPUT_BOUNDS,
        "deployment": "every candidate was evaluated, chosen and tested in output_bounds (OUT/deployed/<name>: "
                      "the export's weights with the bounds in its manifest)",
        "over_seeds": seeds_summary,
        **({"over_teacher_seeds": teacher_seeds} if teacher_seeds is not None else {}),
        "test": {"commands": [pipe.log[f"evaluate_{s}"]["command"] for s in ("test", "nominal_test")],
                 "episodes": {s: runs[s]["episodes"] for s in ("test", "nominal_test")},
                 "flights": sum(runs[s]["flights"] for s in ("test", "nominal_test")),
                 "length": budget["length"]},
        "seeds": {"imitation_init": list(budget["imitation_seeds"]),
                  **({"distill_init": list(budget["imitation_seeds"]), "distill": distill_record}
                     if args.distill else {}),
                  **({"ppo": [PPO_SEED, PPO_SEED + budget["ppo_envs"]], "ppo_eval": PPO_EVAL_SEED,
                      "ppo_init": f"imitation_s{first_seed}", "ppo_anchor": PPO_ANCHOR}
                     if args.ppo_from_imitation else {}),
                  "labels": "training split episodes 0:{} and validation 0:{} of the default distribution".format(
                      budget["base_train"] * budget["data_scale"], budget["val_episodes"])},
        "labels": {"folder": str(labels), "content_sha256": digests},
        "budget": {**{k: v for k, v in budget.items() if args.ppo_from_imitation or not k.startswith("ppo")},
                   "imitation": IMITATION},
        "stages": pipe.log,
        "evaluation": evals,
        # the stages' own wall times, those run side by side counted once (their longest); a
        # resumed run adds only what it ran itself
        "wall_s": pipeline_wall(pipe.log),
    }
    write_text_atomic(out / "provenance.json", json.dumps(provenance, indent=2) + "\n")
    print(json.dumps(evals, indent=2))
    if args.install:
        model = export_mod.load(trained[shipped_name])
        w, m = export_mod.export(model, pathlib.Path(args.install), name="regulator", provenance=provenance,
                                 output_bounds=OUTPUT_BOUNDS)
        print(f"installed {w} and {m}; rebuild (cargo build --release) to embed it", flush=True)
    return 0


def pipeline_wall(log: dict) -> float:
    """The stages' wall time: stages run side by side (``beside``) counted once, by the longest."""
    total, seen = 0.0, set()
    for name, rec in log.items():
        if name in seen:
            continue
        group = [name, *rec.get("beside", [])]
        seen.update(group)
        total += max(log[n]["wall_s"] for n in group if n in log)
    return round(total, 1)


def choose(validation: dict, nominal: dict, candidates: list[str]) -> dict:
    """The shipped imitation seed, on validation only.

    Eligible are the candidates that crash in no validation or nominal episode alpha = 0 flies
    and keep every nominal sequence within +1 % of alpha = 0 (the issue's bounds, checked on
    the selection sets); among them the lowest validation mean ratio wins (ties: the lower
    median, then the name). With none eligible, the lowest validation mean ratio over all, and
    ``eligible`` says so.
    """
    v, n = validation["behaviours"], nominal["behaviours"]
    ok = [c for c in candidates if v[c]["crashes_where_zero_flies"] == 0 and n[c]["crashes_where_zero_flies"] == 0
          and n[c].get("within_1pct", True)]
    pool = ok or list(candidates)
    best = min(pool, key=lambda c: (v[c]["mean_ratio"], v[c]["median_ratio"], c))
    return {"chosen": best, "eligible": ok,
            "rule": "lowest validation mean ratio among the candidates with no crash where alpha = 0 flies "
                    "(validation, nominal) and every nominal sequence within +1 %",
            "validation_mean_ratio": {c: v[c]["mean_ratio"] for c in candidates},
            "validation_median_ratio": {c: v[c]["median_ratio"] for c in candidates},
            "nominal_worst_ratio": {c: n[c]["worst_ratio"] for c in candidates}}


def choose_student(validation: dict, nominal: dict, students: list[str], teacher: str) -> dict:
    """:func:`choose` among the distilled students; ``ships``: whether one is eligible (else the
    teacher ships), ``teacher``: the seed they were distilled from."""
    out = choose(validation, nominal, students)
    out["teacher"] = teacher
    out["ships"] = bool(out["eligible"])
    return out


def over_seeds(evals: dict, chosen: str | None, candidates: list[str]) -> dict:
    """Mean, standard deviation (ddof 1) and range over the seeds ``candidates`` of each split's
    headline figures (on the test splits ``chosen`` flew as ``shipped``); splits they did not
    fly are left out."""
    import statistics

    out = {}
    for split, e in evals.items():
        b = e["behaviours"]
        names = ["shipped" if (split.endswith("test") and c == chosen) else c for c in candidates]
        names = [c for c in names if c in b]
        fig = {}
        for key in ("mean_ratio", "median_ratio", "worst_ratio", "crashes_where_zero_flies",
                    "share_of_oracle_reduction", "share_of_oracle_reduction_median"):
            xs = [b[c][key] for c in names if key in b[c]]
            if xs:
                fig[key] = {"mean": round(statistics.fmean(xs), 4),
                            "std": round(statistics.stdev(xs), 4) if len(xs) > 1 else 0.0,
                            "min": round(min(xs), 4), "max": round(max(xs), 4), "n": len(xs)}
        if fig:
            out[split] = fig
    return out


def summarise(result: dict) -> dict:
    """The evaluation's headline figures per behaviour (the per-episode ratios stay in the JSON)."""
    return {
        "episodes": len(result["episodes"]),
        "length": result.get("length"),
        "flights": result.get("flights"),
        "alpha0_rmse_m": round(result["zero_rmse_m"], 5),
        "alpha0_median_rmse_m": round(result.get("zero_median_rmse_m", float("nan")), 5),
        "alpha0_crashes": result["zero_crashes"],
        "behaviours": {
            name: {k: (round(v, 4) if isinstance(v, float) else v) for k, v in b.items()
                   if k not in ("per_episode", "crashed_episodes")}
            for name, b in result["behaviours"].items()
        },
    }


if __name__ == "__main__":
    raise SystemExit(main())
