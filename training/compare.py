"""Models, data size and seeds on validation (issue 19): one grid of imitation runs, flown.

For every architecture (:data:`training.model.ARCHITECTURES`), training-set size (the first
``N`` episodes of one label set: nested subsets, so a larger size only adds episodes) and
initialisation seed, :func:`run` trains the imitation regulator exactly as the shipped one is
trained (:mod:`training.imitate`; ``make_regulator.IMITATION``'s optimiser, weight decay and
validation-loss epoch selection), then flies it on validation episodes against alpha = 0:

* every network in the Python loop (:mod:`training.fly`: one comparison method for all
  architectures, since ``rust/nn`` runs only the transformer), and
* the transformers also in Rust (:func:`training.evaluate.evaluate`, the project's evaluation
  of regulators), which checks the Python loop against it on the same models.

``OUT/results.json`` holds one row per run (validation imitation loss, the selected epoch,
mean / median per-episode RMSE ratio, crashes, wall time) and, per (architecture, size), the
mean, standard deviation (ddof = 1), min and max over seeds; ``OUT/results.csv`` the rows. The
command line is ``quadgain-compare`` (:mod:`training.cli.compare`). Nothing here reads the
test split.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import pathlib
import time

import numpy as np

from training import fly, imitate
from training.export_small import load_any
from training.files import write_text_atomic

#: the shipped imitation settings (training/cli/make_regulator.py's IMITATION, epochs aside)
SHIPPED = {"batch_size": 128, "lr": 1e-3, "weight_decay": 1e-2, "select": "val"}


@dataclasses.dataclass
class CompareConfig:
    """One grid (the options of ``quadgain-compare``)."""

    train: str
    val: str
    out: str
    models: tuple[str, ...] = ("transformer", "mlp")
    sizes: tuple[int, ...] | None = None
    seeds: tuple[int, ...] = (0,)
    epochs: int = 30
    val_split: str = "validation"
    val_episodes: tuple[int, ...] = tuple(range(16))
    rust: bool = True
    box_targets: bool = False
    threads: int = 2
    progress: bool = False
    #: validation flights' length: ``"full"`` (60 s synthetic, EuRoC whole) or seconds
    #: (``training.evaluate.at_length``); the labels keep their own 12 s
    length: str | float = "full"


def summarise(rows: list[dict]) -> list[dict]:
    """Mean, std (ddof 1), min and max over seeds of each (model, size)'s figures."""
    groups: dict[tuple[str, int], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["model"], r["train_episodes"]), []).append(r)
    out = []
    for (model, size), rs in sorted(groups.items()):
        entry = {"model": model, "train_episodes": size, "seeds": [r["seed"] for r in rs],
                 "labels": rs[0]["labels"]}
        for key in ("val_loss", "mean_ratio", "median_ratio", "rust_mean_ratio", "rust_median_ratio"):
            v = np.array([r[key] for r in rs if r.get(key) is not None], dtype=float)
            if len(v):
                entry[key] = {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
                              "min": float(v.min()), "max": float(v.max())}
        entry["crashes"] = [r["crashes"] for r in rs]
        entry["crashes_where_zero_flies"] = [r["crashes_where_zero_flies"] for r in rs]
        out.append(entry)
    return out


def write_rows(out: pathlib.Path, cfg: CompareConfig, rows: list[dict], zero: dict) -> dict:
    """``results.json`` (config, alpha = 0's validation figures, rows, summary) and ``results.csv``."""
    doc = {"config": dataclasses.asdict(cfg), "zero": zero, "rows": rows, "summary": summarise(rows)}
    write_text_atomic(out / "results.json", json.dumps(doc, indent=2) + "\n")
    buf = io.StringIO()
    keys = ["model", "train_episodes", "labels", "seed", "val_loss", "selected_epoch", "mean_ratio", "median_ratio",
            "crashes", "crashes_where_zero_flies", "rust_mean_ratio", "rust_median_ratio", "rust_crashes", "train_s"]
    w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    write_text_atomic(out / "results.csv", buf.getvalue())
    return doc


def run(cfg: CompareConfig) -> dict:
    """Train and fly every (model, size, seed); a run whose folder holds ``row.json`` is kept.

    Returns:
        The ``results.json`` document.
    """
    out = pathlib.Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    from training.data import dataset

    train = dataset.load(cfg.train)
    total = len(train["ep_seed"])
    # fly the episodes of the labels' own distribution spec (duration, paths, seeds)
    from training.evaluate import at_length

    spec = at_length(dataset.metadata(train)["distribution"], cfg.length)
    settings = dataset.metadata(train)["oracle"]
    del train
    sizes = cfg.sizes or (total,)
    episodes = list(cfg.val_episodes)
    zero = fly.fly(fly.zero_policy, cfg.val_split, episodes, spec)
    zero_doc = {"rmse_m": float(zero["rmse_m"].mean()), "crashes": int(zero["crashed"].sum())}
    rows: list[dict] = []
    for model in cfg.models:
        for size in sizes:
            for seed in cfg.seeds:
                run_dir = out / f"{model}_n{size}_s{seed}"
                done = run_dir / "row.json"
                if done.exists():
                    rows.append(json.loads(done.read_text()))
                    continue
                t0 = time.perf_counter()
                summary = imitate.run(imitate.ImitationConfig(
                    train=cfg.train, val=cfg.val, out=run_dir, epochs=cfg.epochs, seed=seed, model=model,
                    train_episodes=size if size != total else None, overwrite=True, progress=cfg.progress,
                    threads=cfg.threads, box_targets=cfg.box_targets, **SHIPPED))
                train_s = time.perf_counter() - t0
                net = load_any(run_dir)
                r = fly.fly(fly.torch_policy(net), cfg.val_split, episodes, spec, window=net.cfg.window)
                targets = json.loads((run_dir / "imitation.json").read_text())["targets"]
                row = {"model": model, "train_episodes": size, "seed": seed, "box_targets": targets["box_targets"],
                       "labels": summary["history"][-1]["labels"], "val_loss": summary["selected"]["val_loss"],
                       "selected_epoch": summary["selected"]["epoch"], **fly.ratios(r, zero),
                       "train_s": round(train_s, 1), "dir": str(run_dir)}
                if cfg.rust and model == "transformer":
                    from training.evaluate import evaluate

                    e = evaluate(cfg.val_split, episodes, {"learner": str(run_dir)}, threads=cfg.threads, spec=spec,
                                 settings=settings, oracle=False, length=cfg.length)
                    b = e["behaviours"]["learner"]
                    row.update(rust_mean_ratio=b["mean_ratio"], rust_median_ratio=b["median_ratio"],
                               rust_crashes=b["crashes"], rust_zero_rmse_m=e["zero_rmse_m"])
                write_text_atomic(done, json.dumps(row, indent=2) + "\n")
                rows.append(row)
                write_rows(out, cfg, rows, zero_doc)
    return write_rows(out, cfg, rows, zero_doc)
