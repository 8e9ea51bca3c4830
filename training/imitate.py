"""Supervised imitation of the oracle labels, with DAgger rounds (DESIGN.md section 8, Eq. 16).

The Table-2 network (:mod:`training.model`, Xavier-uniform init; or, with ``model="mlp"`` /
``"gru"``, one of the small networks over the same window that issue 19 compares it with) is
fitted by Adam to the MSE
between its output and ``alpha*`` (Eq. 16), on windows normalised by per-feature statistics
fitted on the **training** dataset only (exported as the manifest's ``normalization``).
After round 0 (the expert's labels), each DAgger round exports the current network, flies it
in Rust on fresh training episodes (``labels.generate(behaviour="learner")``: the learner flies,
the oracle labels the states it visits), aggregates those labels and trains on, for
``epochs`` more epochs. The validation loss is reported every epoch; the final network is
exported with :func:`training.export.export` so the Rust binary flies it. The command line is
``quadgain-imitate`` (:mod:`training.cli.imitate`)::

    quadgain-imitate --train data/train.npz --val data/val.npz --out runs/imit \
        --epochs 20 --dagger-rounds 1 --dagger-episodes 16
    quadgain fly --controller hybrid --regulator runs/imit   # or quadgain.load_regulator(...)

Reproducibility: ``torch.set_num_threads(1)``; the initialisation is seeded by ``seed``
and the data order of epoch ``e`` of round ``r`` by ``(seed, r, e)``; a checkpoint
(``OUT/checkpoint.pt``, written atomically after every epoch and after every DAgger
collection) holds the model, the optimiser, the RNG states, the loss history and the
fingerprints of the datasets, so ``resume`` continues with exactly the losses an
uninterrupted run gives. ``OUT/log.csv`` is rewritten from the history on every save.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import pathlib

import numpy as np
import torch
from tqdm import tqdm

from training import export as export_mod
from training.data import dataset, labels
from training.files import FileFieldError, atomic_write, write_text_atomic
from training.export_small import export_any
from training.model import ARCHITECTURES, build_network, parse_transformer_size

CHECKPOINT_FORMAT = "quadgain-imitation-checkpoint"
CHECKPOINT_VERSION = 1
#: arguments that must match for ``--resume`` (the rest, e.g. threads or progress, may differ)
RUN_KEYS = ("train", "val", "epochs", "batch_size", "lr", "seed", "dagger_rounds", "dagger_episodes",
            "dagger_start", "std_floor", "weight_decay", "select", "model", "train_episodes", "box_targets")


@dataclasses.dataclass
class ImitationConfig:
    """One imitation run (the options of ``quadgain-imitate``).

    The fields of :data:`RUN_KEYS` must match a checkpoint's for ``resume``; the others
    (threads, progress, ...) may differ. ``model`` is one of
    :data:`training.model.ARCHITECTURES` (DAgger flies the learner in Rust, so it needs the
    transformer); ``train_episodes`` keeps only the training dataset's first ``N`` episodes
    (the learning curve's nested subsets: :mod:`training.compare`); ``box_targets`` projects
    the targets into the certified box (:func:`certified_box`) before fitting (off by default:
    on validation it flew worse, benchmarks/RESULTS.md, issue 19).
    """

    train: str | pathlib.Path
    out: str | pathlib.Path
    val: str | pathlib.Path | None = None
    epochs: int = 20
    batch_size: int = 256
    lr: float = 1e-3
    seed: int = 0
    weight_decay: float = 0.0
    select: str = "last"
    std_floor: float = 1e-3
    dagger_rounds: int = 0
    dagger_episodes: int = 8
    dagger_start: int = 100_000
    model: str = "transformer"
    #: the transformer's ``D_MODEL,LAYERS,HEADS,FFN`` (:func:`training.model.parse_transformer_size`);
    #: ``None`` is Table 2 (and is left out of a checkpoint's run arguments, so older runs resume)
    transformer_size: str | None = None
    train_episodes: int | None = None
    box_targets: bool = False
    threads: int = 2
    resume: bool = False
    overwrite: bool = False
    stop_after: int | None = None
    progress: bool = True


class CheckpointError(FileFieldError):
    """A checkpoint is unreadable, of another format, or lacks a field."""


class CheckpointMismatchError(CheckpointError):
    """``--resume`` with other run arguments or datasets than the checkpoint was made with."""


def fit_normalisation(windows: np.ndarray, floor: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-feature mean and std over every token of the training windows (std floored)."""
    flat = windows.reshape(-1, windows.shape[-1]).astype(np.float64)
    return flat.mean(0).astype(np.float32), np.maximum(flat.std(0), floor).astype(np.float32)


def certified_box(spec: dict) -> tuple[np.ndarray, np.ndarray]:
    """The certified gain box ``(lo, hi)`` (12 each) of the loop the labels were flown on.

    Every flight clips alpha to ``[-1, 1]`` and projects it into this box before it sets a gain
    (``rust/control/src/flight/period.rs``), but the oracle's labels ``alpha_star`` are the
    searched alpha *before* that projection: in the 48-episode training set of
    benchmarks/RESULTS.md (issue 19) 404 of 2304 labels have an entry outside the box (up to
    1.0 outside). Two labels that differ only outside the box fly identically; with
    ``box_targets`` imitation fits ``clip(alpha_star, lo, hi)``, the alpha that was flown.
    Measured on validation (issue 19) the raw targets flew better (mean ratio 0.988 against
    1.005, two seeds each), so they stay the default; either way the regulator's output is
    projected in flight.
    """
    from quadgain.env import QuadgainEnv

    return QuadgainEnv(distribution={"split": "train", "spec": spec}).alpha_bounds()


def first_episodes(arrays: dict[str, np.ndarray], n: int, path) -> dict[str, np.ndarray]:
    """The labels of the dataset's first ``n`` episode rows (episode tables cut to match).

    Raises:
        DatasetError: ``n`` not in ``[1, episodes]``.
    """
    total = len(arrays["ep_seed"])
    if not 1 <= n <= total:
        raise dataset.DatasetError(path, "ep_seed", f"has {total} episodes, --train-episodes asks for {n}")
    keep = arrays["episode"] < n
    out = {k: arrays[k][keep] for k in dataset.LABEL_ARRAYS}
    out.update({k: arrays[k][:n] for k in dataset.EPISODE_ARRAYS})
    meta = dataset.metadata(arrays)
    meta["subset"] = {"first_episodes": n, "of": total}
    out["metadata"] = np.array(json.dumps(meta, sort_keys=True))
    return out


def atomic_bytes(path: pathlib.Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    atomic_write(path, lambda f: f.write(data))


def save_checkpoint(path: pathlib.Path, state: dict) -> None:
    """Serialise ``state`` with ``torch.save`` and write it atomically."""
    buf = io.BytesIO()
    torch.save(state, buf)
    atomic_bytes(path, buf.getvalue())


def load_checkpoint(path: pathlib.Path) -> dict:
    """Read a checkpoint.

    Raises:
        CheckpointError: Unreadable, another format or version, or a missing field.
    """
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # noqa: BLE001 - torch raises many types for a damaged file
        raise CheckpointError(path, "file", f"not a readable checkpoint ({type(e).__name__}: {e})") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(path, "format", f"expected {CHECKPOINT_FORMAT!r}")
    if state.get("format_version") != CHECKPOINT_VERSION:
        raise CheckpointError(path, "format_version", f"is {state.get('format_version')!r}, expected {CHECKPOINT_VERSION}")
    for key in ("run", "model", "optimizer", "round", "epoch", "history", "datasets", "mean", "std", "rng"):
        if key not in state:
            raise CheckpointError(path, key, "missing")
    return state


def write_log(path: pathlib.Path, history: list[dict]) -> None:
    """Rewrite the CSV log from the loss history (atomically)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=["round", "epoch", "train_loss", "val_loss", "labels"])
    w.writeheader()
    w.writerows(history)
    atomic_bytes(path, buf.getvalue().encode())


def epoch_order(seed: int, rnd: int, epoch: int, n: int) -> np.ndarray:
    """The permutation of the ``n`` training windows for epoch ``epoch`` of round ``rnd``."""
    return np.random.default_rng([seed, rnd, epoch]).permutation(n)


def evaluate_loss(model: torch.nn.Module, x: torch.Tensor, y: torch.Tensor, batch: int = 1024) -> float:
    """Mean squared error over a dataset (no gradient)."""
    model.eval()
    total = 0.0
    with torch.no_grad():
        for lo in range(0, len(x), batch):
            total += float(((model(x[lo : lo + batch]) - y[lo : lo + batch]) ** 2).sum())
    model.train()
    return total / max(len(x) * y.shape[1], 1)


def train_epoch(model, opt, x, y, order, batch_size, progress) -> float:
    """One pass of Adam over ``order``; returns the mean training loss."""
    model.train()
    total, count = 0.0, 0
    for lo in tqdm(range(0, len(order), batch_size), desc="batches", leave=False, disable=not progress):
        idx = torch.from_numpy(order[lo : lo + batch_size])
        opt.zero_grad()
        loss = torch.mean((model(x[idx]) - y[idx]) ** 2)
        loss.backward()
        opt.step()
        total += float(loss.detach()) * len(idx)
        count += len(idx)
    return total / max(count, 1)


def run(args: ImitationConfig) -> dict:
    """Train (or resume) as the module docs describe; returns a summary."""
    torch.set_num_threads(1)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / "checkpoint.pt"
    run_args = {k: getattr(args, k) for k in RUN_KEYS}
    run_args["train"] = str(args.train)
    run_args["val"] = None if args.val is None else str(args.val)
    if args.transformer_size is not None:
        run_args["transformer_size"] = args.transformer_size

    if args.select == "val" and args.val is None:
        raise ValueError("--select val needs a validation dataset (--val)")
    if args.model not in ARCHITECTURES:
        raise ValueError(f"unknown model {args.model!r} (choices: {', '.join(ARCHITECTURES)})")
    size = None
    if args.transformer_size is not None:
        if args.model != "transformer":
            raise ValueError(f"--transformer-size sizes the transformer, not --model {args.model}")
        size = parse_transformer_size(args.transformer_size)  # a bad size fails before any data is read
    if args.model != "transformer" and args.dagger_rounds > 0:
        raise ValueError(f"DAgger flies the learner in Rust, which runs only the transformer: "
                         f"--dagger-rounds must be 0 with --model {args.model}")
    train = dataset.load(args.train)
    if args.train_episodes is not None:
        train = first_episodes(train, args.train_episodes, args.train)
    val = dataset.load(args.val) if args.val else None
    if val is not None:
        dataset.check_compatible(train, val, args.val)
    window = dataset.metadata(train)["window"]
    datasets = [{"path": str(args.train), "sha256": dataset.fingerprint(args.train)}]

    state = None
    if args.resume:
        if not ckpt_path.exists():
            raise CheckpointError(ckpt_path, "file", "no checkpoint to resume from")
        state = load_checkpoint(ckpt_path)
        if state["run"] != run_args:
            diff = sorted(k for k in run_args if state["run"].get(k) != run_args[k])
            raise CheckpointMismatchError(ckpt_path, "run", f"other arguments than the checkpoint's: {', '.join(diff)}")
        if state["datasets"][0] != datasets[0]:
            raise CheckpointMismatchError(ckpt_path, "datasets", f"{args.train} changed since the checkpoint")
        datasets = state["datasets"]
        for d in datasets[1:]:
            if dataset.fingerprint(d["path"]) != d["sha256"]:
                raise CheckpointMismatchError(ckpt_path, "datasets", f"{d['path']} changed since the checkpoint")
        mean, std = state["mean"], state["std"]
    elif ckpt_path.exists() and not args.overwrite:
        raise FileExistsError(f"{ckpt_path} exists: pass --resume or --overwrite")
    else:
        mean, std = fit_normalisation(train["windows"], args.std_floor)

    parts = [train] + [dataset.load(d["path"]) for d in datasets[1:]]
    for p, d in zip(parts[1:], datasets[1:]):
        dataset.check_compatible(train, p, d["path"])
    if size is not None:
        size = dataclasses.replace(size, window=window)
    model = build_network(args.model, window, seed=args.seed, mean=torch.from_numpy(mean), std=torch.from_numpy(std),
                          transformer=size)
    if args.weight_decay > 0:
        opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    else:
        opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    history: list[dict] = []
    rnd, epoch = 0, 0
    # model selection (--select val): the weights of the epoch with the lowest validation loss
    best: dict | None = None
    if state is not None:
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        torch.set_rng_state(state["rng"]["torch"])
        history, rnd, epoch = state["history"], state["round"], state["epoch"]
        best = state.get("best")

    box = certified_box(dataset.metadata(train)["distribution"]) if args.box_targets else None
    projected = {}

    def tensors(ds_list, name="train"):
        merged = dataset.merge(ds_list) if len(ds_list) > 1 else ds_list[0]
        y = merged["alpha_star"]
        if box is not None:
            yb = np.clip(y, box[0], box[1])
            projected[name] = int(np.any(yb != y, axis=1).sum())
            y = yb
        return torch.from_numpy(merged["windows"]), torch.from_numpy(y.astype(np.float32))

    x, y = tensors(parts)
    xv, yv = tensors([val], "val") if val is not None else (None, None)

    def checkpoint() -> None:
        save_checkpoint(ckpt_path, {
            "format": CHECKPOINT_FORMAT, "format_version": CHECKPOINT_VERSION, "run": run_args,
            "model": model.state_dict(), "optimizer": opt.state_dict(), "round": rnd, "epoch": epoch,
            "history": history, "datasets": datasets, "mean": mean, "std": std,
            "rng": {"torch": torch.get_rng_state()}, "best": best,
        })
        write_log(out / "log.csv", history)

    spec = dataset.metadata(train)["distribution"]
    settings = dataset.metadata(train)["oracle"]
    while rnd <= args.dagger_rounds:
        if epoch == 0 and rnd > 0 and len(datasets) < rnd + 1:
            # DAgger collection for round rnd: fly the current learner, label what it visits
            round_dir = out / f"round{rnd - 1}"
            round_dir.mkdir(exist_ok=True)
            export_mod.export(model.eval(), round_dir)
            model.train()
            lo = args.dagger_start + (rnd - 1) * args.dagger_episodes
            new = labels.generate("train", list(range(lo, lo + args.dagger_episodes)), distribution=spec,
                                 settings=settings, threads=args.threads, behaviour="learner",
                                 regulator=round_dir, progress=args.progress)
            path = out / f"dagger{rnd}.npz"
            dataset.save(path, new)
            datasets.append({"path": str(path), "sha256": dataset.fingerprint(path)})
            parts.append(dataset.load(path))
            x, y = tensors(parts)
            checkpoint()
        if epoch >= args.epochs:
            rnd, epoch = rnd + 1, 0
            continue
        order = epoch_order(args.seed, rnd, epoch, len(x))
        tl = train_epoch(model, opt, x, y, order, args.batch_size, args.progress)
        vl = evaluate_loss(model, xv, yv) if xv is not None else float("nan")
        epoch += 1
        history.append({"round": rnd, "epoch": epoch, "train_loss": tl, "val_loss": vl, "labels": len(x)})
        if args.select == "val" and (best is None or vl < best["val_loss"]):
            best = {"round": rnd, "epoch": epoch, "val_loss": vl,
                    "model": {k: v.detach().clone() for k, v in model.state_dict().items()}}
        if args.progress:
            tqdm.write(f"round {rnd} epoch {epoch}: train {tl:.5f} val {vl:.5f} ({len(x)} labels)")
        checkpoint()
        if args.stop_after is not None and len(history) >= args.stop_after:
            return {"history": history, "stopped": True}
    selected = None
    if best is not None:
        model.load_state_dict(best["model"])
        selected = {"round": best["round"], "epoch": best["epoch"], "val_loss": best["val_loss"]}
    model.eval()
    export_any(model, out)
    write_text_atomic(out / "imitation.json", json.dumps({"run": run_args, "datasets": datasets, "selected": selected,
                                                     "architecture": args.model,
                                                     "targets": {"box_targets": args.box_targets,
                                                                 "labels_projected": projected,
                                                                 "box": None if box is None else
                                                                 [box[0].tolist(), box[1].tolist()]},
                                                     "model": dataclasses.asdict(model.cfg)}, indent=2) + "\n")
    return {"history": history, "stopped": False, "selected": selected}
