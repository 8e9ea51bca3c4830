"""Distillation: a smaller transformer fitted to a trained regulator's own alpha (issue 22).

The Table-2 network's forward pass cannot reach issue 22's cost goals at exact arithmetic
(benchmarks/RESULTS.md, "the forward pass compiled once per SIMD level"). A smaller transformer
trained on the oracle's labels flies validation as well, but it saves fewer flights in the
urban canyon's design seeds (RESULTS.md, "a smaller transformer, measured (not shipped)"): the
labels are 12 s training flights, where the observer is rarely saturated, so what a network does
in the canyon's regime is whatever its fit left there. Distillation makes the small network copy
the function of the chosen Table-2 regulator (the *teacher*) instead, on the windows that teacher
itself flies into (on-policy):

- ``train``: training-split episodes of the default distribution (12 s), every 4th period;
- ``canyon_like``: training-split episodes with the urban canyon's disturbance model
  (``synthetic_presets = ["urban_canyon"]``, ``wind_scale`` U(0.5, 1.5)) on the *training*
  paths, every 2nd period. The canyon's own figure-eight path and the seeds the study and the
  design checks fly (canyon 200:400, 10000:10600) are never among them; what the student sees of
  the canyon is its wind model on other paths, where the roll / pitch observer is saturated in
  59 % of the windows (the canyon 93 %, the default training flights 19 %).
- ``val`` / ``val_canyon_like``: the same two kinds on the validation split (the student's
  epoch is chosen on their loss).

The target is the teacher's alpha as it flies: the tanh output clamped to its manifest's
``output_bounds``. The student is fitted by AdamW to the MSE against it (the imitation's
settings, :data:`training.cli.make_regulator.IMITATION`), with the input normalisation fitted on
its own training windows, and exported with :func:`training.export.export` (rust/nn reads any
size). Everything is seeded: the flights by their env reset seeds, the initialisation and the
data order by ``seed`` (:func:`training.imitate.epoch_order`), torch single-threaded.

The dataset (``format = "quadgain-distill-windows"``, ``format_version = 1``):

| key | shape, dtype | meaning |
| --- | --- | --- |
| ``windows``, ``val_windows`` | ``(N, W, 20)`` f32 | the regulator's input, oldest period first |
| ``alpha``, ``val_alpha`` | ``(N, 12)`` f32 | the teacher's alpha for that window |
| ``part``, ``val_part`` | ``(N,)`` i64 | index into ``metadata.parts`` |
| ``metadata`` | 0-d str | JSON: format, version, window, teacher (manifest SHA-256), parts (split, spec changes, reset seeds, stride, flights, crashes, windows), command |

The command line is ``quadgain-distill`` (:mod:`training.cli.distill`); ``make regulator``
runs it on its chosen seed with ``--distill`` (:mod:`training.cli.make_regulator`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pathlib

import numpy as np

from training.files import FileFieldError, atomic_write, check_rows, read_npz, write_text_atomic

FORMAT_NAME = "quadgain-distill-windows"
FORMAT_VERSION = 1
FEATURES = 20
OUTPUTS = 12
#: the urban canyon's disturbance model on the distribution's own paths (``canyon_like``)
CANYON_LIKE = {"synthetic_presets": ["urban_canyon"], "wind_scale": [0.5, 1.5]}


@dataclasses.dataclass(frozen=True)
class Part:
    """One kind of flight the teacher flies: env reset seeds ``seeds`` of ``split``, every ``every``-th window."""

    name: str
    split: str
    spec: dict
    seeds: tuple[int, int]
    every: int
    validation: bool


#: the shipped budget (``quick``: the smoke budget of the tests)
PARTS = {
    "full": (
        Part("train", "train", {}, (0, 960), 4, False),
        Part("canyon_like", "train", CANYON_LIKE, (70_000, 70_400), 2, False),
        Part("val", "validation", {}, (100, 132), 4, True),
        Part("val_canyon_like", "validation", CANYON_LIKE, (100, 132), 4, True),
    ),
    "quick": (
        Part("train", "train", {}, (0, 3), 8, False),
        Part("canyon_like", "train", CANYON_LIKE, (70_000, 70_002), 8, False),
        Part("val", "validation", {}, (100, 101), 8, True),
        Part("val_canyon_like", "validation", CANYON_LIKE, (100, 101), 8, True),
    ),
}


class DistillDataError(FileFieldError):
    """A distillation dataset is unreadable, of another format, or has a missing / malformed field."""


def teacher_digest(teacher: str | pathlib.Path) -> str:
    """SHA-256 of the teacher's manifest (which records its weights' SHA-256)."""
    from training import export as export_mod

    _, manifest = export_mod._paths(teacher, "model")
    return hashlib.sha256(manifest.read_bytes()).hexdigest()


def fly_part(reg, part: Part, progress: bool = False) -> dict:
    """Fly ``reg`` on ``part``'s episodes in the env (``controller="hybrid"``, the action is alpha).

    Returns ``windows``, ``alpha`` (every ``part.every``-th period from the first) and the
    flights' count, crashes and periods.
    """
    from quadgain import _core
    from quadgain.env import QuadgainEnv
    from tqdm import tqdm

    spec = {**json.loads(_core.default_distribution()), **part.spec}
    env = QuadgainEnv(distribution={"split": part.split, "spec": spec}, controller="hybrid", window=reg.window)
    xs, ys, crashes, periods = [], [], 0, 0
    for seed in tqdm(range(*part.seeds), desc=part.name, leave=False, disable=not progress):
        obs, _ = env.reset(seed=seed)
        k = 0
        while True:
            alpha = np.asarray(reg(obs), dtype=np.float64)
            if k % part.every == 0:
                xs.append(np.array(obs, dtype=np.float32))
                ys.append(alpha.astype(np.float32))
            obs, _, terminated, truncated, _ = env.step(alpha)
            k += 1
            if terminated or truncated:
                crashes += bool(terminated)
                periods += k
                break
    return {"windows": np.stack(xs), "alpha": np.stack(ys), "flights": part.seeds[1] - part.seeds[0],
            "crashes": crashes, "periods": periods}


def collect(teacher: str | pathlib.Path, budget: str = "full", command: str = "",
            progress: bool = False) -> dict[str, np.ndarray]:
    """The dataset of the module docs: the export ``teacher`` (folder, manifest or stem) flown on :data:`PARTS`."""
    from quadgain import load_regulator

    if budget not in PARTS:
        raise ValueError(f"budget {budget!r}: expected one of {', '.join(PARTS)}")
    reg = load_regulator(teacher)
    arrays: dict[str, list] = {k: [] for k in ("windows", "alpha", "part", "val_windows", "val_alpha", "val_part")}
    parts = []
    for i, part in enumerate(PARTS[budget]):
        flown = fly_part(reg, part, progress)
        pre = "val_" if part.validation else ""
        arrays[pre + "windows"].append(flown["windows"])
        arrays[pre + "alpha"].append(flown["alpha"])
        arrays[pre + "part"].append(np.full(len(flown["alpha"]), i, dtype=np.int64))
        parts.append({**dataclasses.asdict(part), "seeds": list(part.seeds), "windows": len(flown["alpha"]),
                      **{k: flown[k] for k in ("flights", "crashes", "periods")}})
    out = {k: np.concatenate(v) for k, v in arrays.items()}
    out["metadata"] = np.array(json.dumps({
        "format": FORMAT_NAME, "format_version": FORMAT_VERSION, "window": reg.window, "budget": budget,
        "teacher": {"path": str(teacher), "manifest_sha256": teacher_digest(teacher)},
        "parts": parts, "command": command,
    }, sort_keys=True))
    return out


def save(path: str | pathlib.Path, arrays: dict[str, np.ndarray]) -> pathlib.Path:
    """Write the dataset atomically (temporary file in the same folder, then rename)."""
    return atomic_write(path, lambda f: np.savez(f, **arrays))


def load(path: str | pathlib.Path) -> dict[str, np.ndarray]:
    """Read and validate a dataset.

    Raises:
        DistillDataError: Unreadable file, another format or version, a missing field, a wrong
            shape or dtype, non-finite values or a part index out of range (naming the field).
    """
    path = pathlib.Path(path)
    arrays, meta = read_npz(path, DistillDataError, FORMAT_NAME, FORMAT_VERSION)
    window = meta.get("window")
    if not isinstance(window, int) or isinstance(window, bool) or window < 1:
        raise DistillDataError(path, "metadata.window", f"is {window!r}, expected a positive integer")
    parts = meta.get("parts")
    if not isinstance(parts, list) or not parts:
        raise DistillDataError(path, "metadata.parts", "missing or empty")
    for pre in ("", "val_"):
        spec = ((pre + "windows", (window, FEATURES), "f"), (pre + "alpha", (OUTPUTS,), "f"), (pre + "part", (), "iu"))
        n = check_rows(path, arrays, spec, DistillDataError)
        for name in (pre + "windows", pre + "alpha"):
            if arrays[name].dtype != np.float32:
                raise DistillDataError(path, name, f"has dtype {arrays[name].dtype}, expected float32")
        if n == 0:
            raise DistillDataError(path, pre + "windows", "holds no window")
        p = arrays[pre + "part"]
        if p.min() < 0 or p.max() >= len(parts):
            raise DistillDataError(path, pre + "part", f"refers past metadata.parts ({len(parts)} parts)")
    return arrays


def metadata(arrays: dict[str, np.ndarray]) -> dict:
    """The dataset's metadata as a dict."""
    return json.loads(str(arrays["metadata"]))


@dataclasses.dataclass
class DistillConfig:
    """One student (the options of ``quadgain-distill train``)."""

    data: str | pathlib.Path
    out: str | pathlib.Path
    #: the student's ``D_MODEL,LAYERS,HEADS,FFN`` (:func:`training.model.parse_transformer_size`)
    transformer_size: str = "32,3,4,128"
    seed: int = 0
    epochs: int = 30
    batch_size: int = 128
    lr: float = 1e-3
    weight_decay: float = 1e-2
    std_floor: float = 1e-3
    overwrite: bool = False
    progress: bool = True


def train(cfg: DistillConfig) -> dict:
    """Fit the student (the epoch with the lowest validation loss), export it to ``cfg.out``; returns a summary.

    ``cfg.out`` gets the export (``model.{json,safetensors}``), ``log.csv`` and ``distill.json``
    (the run's arguments, the dataset's SHA-256 and metadata, the selected epoch, the student's
    config). An existing ``distill.json`` is refused unless ``overwrite``.
    """
    import torch
    from tqdm import tqdm

    from training import export as export_mod
    from training.data.dataset import fingerprint
    from training.imitate import epoch_order, evaluate_loss, fit_normalisation, train_epoch, write_log
    from training.model import build_network, parse_transformer_size

    torch.set_num_threads(1)
    size = parse_transformer_size(cfg.transformer_size)  # a bad size fails before any data is read
    for name in ("epochs", "batch_size"):
        if getattr(cfg, name) < 1:
            raise ValueError(f"{name} must be at least 1, got {getattr(cfg, name)}")
    out = pathlib.Path(cfg.out)
    record = out / "distill.json"
    if record.exists() and not cfg.overwrite:
        raise FileExistsError(f"{record} exists: pass --overwrite to train it again")
    # the record describes the export beside it: gone until the new one is written
    record.unlink(missing_ok=True)
    data = load(cfg.data)
    meta = metadata(data)
    size = dataclasses.replace(size, window=meta["window"])
    mean, std = fit_normalisation(data["windows"], cfg.std_floor)
    model = build_network("transformer", meta["window"], seed=cfg.seed, mean=torch.from_numpy(mean),
                          std=torch.from_numpy(std), transformer=size)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    x, y = torch.from_numpy(data["windows"]), torch.from_numpy(data["alpha"])
    xv, yv = torch.from_numpy(data["val_windows"]), torch.from_numpy(data["val_alpha"])
    history: list[dict] = []
    best: dict | None = None
    out.mkdir(parents=True, exist_ok=True)
    for epoch in tqdm(range(cfg.epochs), desc="epochs", disable=not cfg.progress):
        tl = train_epoch(model, opt, x, y, epoch_order(cfg.seed, 0, epoch, len(x)), cfg.batch_size, False)
        vl = evaluate_loss(model, xv, yv)
        history.append({"round": 0, "epoch": epoch + 1, "train_loss": tl, "val_loss": vl, "labels": len(x)})
        if best is None or vl < best["val_loss"]:
            best = {"epoch": epoch + 1, "val_loss": vl,
                    "model": {k: v.detach().clone() for k, v in model.state_dict().items()}}
        write_log(out / "log.csv", history)
    model.load_state_dict(best["model"])
    model.eval()
    export_mod.export(model, out)
    selected = {"epoch": best["epoch"], "val_loss": best["val_loss"]}
    summary = {"run": {k: (str(v) if isinstance(v, pathlib.Path) else v) for k, v in dataclasses.asdict(cfg).items()
                       if k not in ("overwrite", "progress")},
               "data": {"path": str(cfg.data), "sha256": fingerprint(cfg.data), "metadata": meta,
                        "windows": len(x), "val_windows": len(xv)},
               "selected": selected, "history": history, "model": dataclasses.asdict(model.cfg)}
    write_text_atomic(record, json.dumps(summary, indent=2) + "\n")
    return summary
