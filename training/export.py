"""Export a :class:`GainTransformer` to safetensors + a JSON manifest, and load it back.

:func:`export` writes ``<name>.safetensors`` and ``<name>.json``; :func:`load` reads them back
bit-identically; :func:`make_fixture` writes the parity fixtures that ``cargo test -p
quadgain-nn`` checks without Python. The command line is ``quadgain-export``
(:mod:`training.cli.export`). The format is described in ``training/README.md``; the Rust
reader is ``quadgain_nn::Transformer::load``. No pickle is involved anywhere.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import pathlib

import torch
from safetensors.torch import load_file, save

from training.model import (
    LAYER_NORM_EPS,
    OUTPUT_NAMES,
    GainTransformer,
    ModelConfig,
    build_model,
)

#: Name of the format, written into every manifest.
FORMAT_NAME = "quadgain-gain-transformer"
#: Version of the manifest + tensor layout; bump on any incompatible change.
FORMAT_VERSION = 1
#: Buffers that are written into the manifest instead of the safetensors file.
_MANIFEST_BUFFERS = ("input_mean", "input_std")


def _paths(target: str | pathlib.Path, name: str = "model") -> tuple[pathlib.Path, pathlib.Path]:
    """Resolve a directory or a path stem to ``(weights, manifest)`` paths.

    Args:
        target: An existing directory (files ``<name>.*`` inside it) or a path stem
            (``stem.safetensors`` / ``stem.json``; a given suffix is replaced).
        name: File stem used when ``target`` is a directory.

    Returns:
        The safetensors path and the manifest path.
    """
    target = pathlib.Path(target)
    stem = target / name if target.is_dir() else target.with_suffix("")
    return stem.with_suffix(".safetensors"), stem.with_suffix(".json")


def tensor_names(cfg: ModelConfig) -> list[str]:
    """The exported tensor names, in manifest order.

    Args:
        cfg: Model hyper-parameters.

    Returns:
        Names of every weight tensor written to the safetensors file.
    """
    names = ["embed.weight", "embed.bias", "pos_embed"]
    for i in range(cfg.layers):
        p = f"layers.{i}."
        names += [
            p + "norm1.weight", p + "norm1.bias",
            p + "attn.qkv.weight", p + "attn.qkv.bias",
            p + "attn.out.weight", p + "attn.out.bias",
            p + "norm2.weight", p + "norm2.bias",
            p + "ffn.fc1.weight", p + "ffn.fc1.bias",
            p + "ffn.fc2.weight", p + "ffn.fc2.bias",
        ]
    if cfg.norm_first:
        names += ["final_norm.weight", "final_norm.bias"]
    return names + ["head.weight", "head.bias"]


def _sha256(path: pathlib.Path) -> str:
    """Hex SHA-256 of a file."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _write_atomic(path: pathlib.Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically, with the mode a plain ``open`` gives.

    The bytes go to a temporary file in the same folder, which is then renamed over
    ``path``: a reader never sees a half-written export. The temporary file is created with
    ``open(..., "xb")``, so its mode is ``0o666`` less the umask (``0o644`` under the usual
    umask 022), not the ``0o600`` of ``tempfile`` (which made exports unreadable to other
    users).

    Args:
        path: Destination file.
        data: Its whole content.
    """
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "xb") as f:
            f.write(data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def export(
    model: GainTransformer, target: str | pathlib.Path, name: str = "model", provenance: dict | None = None,
    output_bounds: dict | None = None,
) -> tuple[pathlib.Path, pathlib.Path]:
    """Write ``<name>.safetensors`` (exact f32 weights) and ``<name>.json`` (manifest).

    Args:
        model: The model to export (its weights are copied, not modified).
        target: Output directory (created if missing) or path stem.
        name: File stem when ``target`` is a directory.
        provenance: Optional JSON-serialisable record (command, seeds, budget, results) written
            as the manifest's ``provenance`` field; readers ignore it.
        output_bounds: Optional ``{"lo": [12], "hi": [12], ...}`` written as the manifest's
            ``output_bounds``: the Rust forward pass clamps alpha to it after the tanh
            (:func:`check_output_bounds`); this model's PyTorch forward does not.

    Returns:
        The paths of the weights file and of the manifest.

    Raises:
        ValueError: If a tensor is missing from the model or is not finite.
    """
    target = pathlib.Path(target)
    if target.suffix == "" and not target.exists():
        target.mkdir(parents=True)
    weights_path, manifest_path = _paths(target, name)
    cfg = model.cfg
    state = model.state_dict()
    expected = tensor_names(cfg)
    extra = set(state) - set(expected) - set(_MANIFEST_BUFFERS)
    if extra:
        raise ValueError(f"model has tensors the format does not know: {sorted(extra)}")
    tensors: dict[str, torch.Tensor] = {}
    for key in expected:
        if key not in state:
            raise ValueError(f"model is missing tensor {key!r}")
        t = state[key].detach().to(torch.float32).contiguous().clone()
        if not bool(torch.all(torch.isfinite(t))):
            raise ValueError(f"tensor {key!r} has non-finite values")
        tensors[key] = t
    weights = save(tensors, metadata={"format": FORMAT_NAME})
    _write_atomic(weights_path, weights)
    manifest = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "architecture": {
            **dataclasses.asdict(cfg),
            "d_k": cfg.d_k,
            "layer_norm_eps": LAYER_NORM_EPS,
            "positional_encoding": "learned",
            "pooling": "last_token",
            "output_activation": "tanh",
        },
        "window": cfg.window,
        "normalization": {
            "mean": [float(v) for v in model.input_mean.tolist()],
            "std": [float(v) for v in model.input_std.tolist()],
        },
        "outputs": list(OUTPUT_NAMES[: cfg.outputs]) if cfg.outputs == len(OUTPUT_NAMES)
        else [f"alpha_{i}" for i in range(cfg.outputs)],
        "tensors": [
            {"name": key, "shape": list(tensors[key].shape), "dtype": "F32"} for key in expected
        ],
        "weights_file": weights_path.name,
        "sha256": hashlib.sha256(weights).hexdigest(),
    }
    if output_bounds is not None:
        manifest["output_bounds"] = check_output_bounds(output_bounds)
    if provenance is not None:
        manifest["provenance"] = provenance
    _write_atomic(manifest_path, (json.dumps(manifest, indent=2) + "\n").encode())
    return weights_path, manifest_path


def check_output_bounds(bounds: dict) -> dict:
    """Validate a manifest's ``output_bounds`` as the Rust reader does; return it.

    Raises:
        ValueError: Naming the field: not an object, a side missing or not 12 numbers, a
            bound outside [-1, 1], or ``lo[i] > hi[i]``.
    """
    if not isinstance(bounds, dict):
        raise ValueError(f"output_bounds must be an object with lo and hi, got {type(bounds).__name__}")
    n = len(OUTPUT_NAMES)
    for side in ("lo", "hi"):
        v = bounds.get(side)
        if not isinstance(v, list) or len(v) != n:
            raise ValueError(f"output_bounds.{side} must be a list of {n} numbers, got {v!r}")
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not -1.0 <= x <= 1.0:
                raise ValueError(f"output_bounds.{side}[{i}] must be a number in [-1, 1], got {x!r}")
    for i, (lo, hi) in enumerate(zip(bounds["lo"], bounds["hi"])):
        if lo > hi:
            raise ValueError(f"output_bounds.lo[{i}] = {lo} > output_bounds.hi[{i}] = {hi} ({OUTPUT_NAMES[i]})")
    return bounds


def with_output_bounds(src: str | pathlib.Path, dst: str | pathlib.Path, bounds: dict, name: str = "model") -> pathlib.Path:
    """Copy the export ``src`` (folder or stem) to the folder ``dst`` with ``output_bounds`` set.

    The weights are copied byte for byte (the checksum is unchanged) and the manifest is
    rewritten with the bounds; ``src`` is left as it was. Both files are written atomically.

    Returns:
        The new manifest's path.

    Raises:
        ValueError: Bad bounds (:func:`check_output_bounds`), or ``dst`` is ``src``'s folder.
    """
    weights_path, manifest_path = _paths(src, name)
    dst = pathlib.Path(dst)
    if dst.resolve() == manifest_path.parent.resolve():
        raise ValueError(f"{dst} is the export's own folder: the bounded copy must go elsewhere")
    manifest = json.loads(manifest_path.read_text())
    manifest["output_bounds"] = check_output_bounds(bounds)
    dst.mkdir(parents=True, exist_ok=True)
    _write_atomic(dst / manifest["weights_file"], weights_path.read_bytes())
    out = dst / f"{name}.json"
    _write_atomic(out, (json.dumps(manifest, indent=2) + "\n").encode())
    return out


def load(target: str | pathlib.Path, name: str = "model") -> GainTransformer:
    """Load an exported model back into PyTorch (eval mode).

    Args:
        target: Directory or path stem given to :func:`export`.
        name: File stem when ``target`` is a directory.

    Returns:
        The reconstructed model, bit-identical to the exported one.

    Raises:
        ValueError: On an unknown format or version, or a checksum / tensor mismatch.
    """
    weights_path, manifest_path = _paths(target, name)
    manifest = json.loads(manifest_path.read_text())
    if manifest.get("format") != FORMAT_NAME:
        raise ValueError(f"manifest field 'format' is {manifest.get('format')!r}")
    if manifest.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"unsupported format_version {manifest.get('format_version')!r}")
    digest = _sha256(weights_path)
    if digest != manifest["sha256"]:
        raise ValueError(f"sha256 of {weights_path} is {digest}, manifest says {manifest['sha256']}")
    fields = {f.name for f in dataclasses.fields(ModelConfig)}
    cfg = ModelConfig(**{k: v for k, v in manifest["architecture"].items() if k in fields})
    norm = manifest["normalization"]
    model = GainTransformer(
        cfg,
        mean=torch.tensor(norm["mean"], dtype=torch.float32),
        std=torch.tensor(norm["std"], dtype=torch.float32),
    )
    tensors = load_file(str(weights_path))
    if set(tensors) != set(tensor_names(cfg)):
        raise ValueError(f"tensor set mismatch: {sorted(set(tensors) ^ set(tensor_names(cfg)))}")
    state = dict(tensors)
    state["input_mean"] = model.input_mean
    state["input_std"] = model.input_std
    model.load_state_dict(state, strict=True)
    return model.eval()


def randomize_all(model: GainTransformer, seed: int, scale: float = 0.1) -> GainTransformer:
    """Perturb biases, LayerNorm parameters and positions so every path is non-trivial.

    Xavier-uniform leaves biases at 0 and LayerNorms at identity, which would hide
    mistakes in those terms from a parity test; fixtures use this instead.

    Args:
        model: Model to modify in place.
        seed: Seed of the perturbation.
        scale: Standard deviation of the perturbations.

    Returns:
        The same model.
    """
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for key, t in model.named_parameters():
            if key.endswith(".bias") or key == "pos_embed":
                t.copy_(torch.randn(t.shape, generator=gen) * scale)
            elif "norm" in key and key.endswith(".weight"):
                t.copy_(1.0 + torch.randn(t.shape, generator=gen) * scale)
    return model


def random_windows(cfg: ModelConfig, n: int, mean: torch.Tensor, std: torch.Tensor,
                   seed: int) -> torch.Tensor:
    """Random input windows spread around the normalisation statistics.

    Args:
        cfg: Model hyper-parameters.
        n: Number of windows.
        mean: Per-feature centre.
        std: Per-feature scale.
        seed: Generator seed.

    Returns:
        ``(n, window, features)`` float32 tensor.
    """
    gen = torch.Generator().manual_seed(seed)
    z = torch.randn((n, cfg.window, cfg.features), generator=gen) * 1.5
    return (mean + std * z).to(torch.float32).contiguous()


def write_parity(model: GainTransformer, inputs: torch.Tensor, path: pathlib.Path) -> None:
    """Save ``inputs`` and PyTorch's ``outputs`` for them to a safetensors file.

    Args:
        model: The model (eval mode).
        inputs: ``(N, W, features)`` windows.
        path: Output file.
    """
    with torch.no_grad():
        outputs = model(inputs).contiguous()
    _write_atomic(path, save({"inputs": inputs.contiguous(), "outputs": outputs}))


def make_fixture(directory: str | pathlib.Path) -> None:
    """Write the Rust parity fixtures.

    * ``model.{safetensors,json}`` + ``parity.safetensors``: the Table-2 architecture
      (pre-norm, ReLU) with random weights, 1024 windows;
    * ``alt.{safetensors,json}`` + ``alt_parity.safetensors``: a small post-norm GELU
      variant (W = 8, d_model = 32, 2 heads, 2 layers, FFN 64), 256 windows.

    Args:
        directory: Output directory (created if missing).
    """
    directory = pathlib.Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    specs = [
        ("model", ModelConfig(), 1024, 11),
        ("alt", ModelConfig(window=8, d_model=32, heads=2, layers=2, ffn=64,
                            activation="gelu", norm_first=False), 256, 12),
    ]
    for name, cfg, n, seed in specs:
        gen = torch.Generator().manual_seed(seed + 100)
        mean = torch.randn(cfg.features, generator=gen)
        std = 0.5 + 1.5 * torch.rand(cfg.features, generator=gen)
        model = randomize_all(build_model(cfg, seed=seed, mean=mean, std=std), seed=seed + 200)
        export(model, directory, name)
        parity = "parity" if name == "model" else f"{name}_parity"
        write_parity(model, random_windows(cfg, n, mean, std, seed + 300),
                     directory / f"{parity}.safetensors")
