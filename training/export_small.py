"""Export of the small regulator networks (:class:`~training.model.WindowMLP`,
:class:`~training.model.WindowGRU`) to safetensors + a JSON manifest, and loading them back.

The Rust inference path (``rust/nn``) reads only the Table-2 transformer's format
(:mod:`training.export`, ``"quadgain-gain-transformer"``); this is the format a Rust reader of
the small networks would read (``training/README.md``, "Export format of the small
networks"). Until one exists the small networks fly in the Python loop
(:mod:`training.fly`), never in ``quadgain fly``. :func:`load_any` loads either format.

Format ``"quadgain-small-regulator"``, version 1:

* ``<name>.safetensors``: little-endian F32, exact copies of the parameters in PyTorch's
  layout (linear weights ``(out, in)``), named by the module's ``state_dict`` keys:
  MLP ``fcs.{i}.weight`` ``(hidden[i], in_i)`` with ``in_0 = W * 20`` (the window flattened
  oldest step first, index ``t * 20 + f``), ``fcs.{i}.bias``, ``head.weight`` ``(12,
  hidden[-1])``, ``head.bias``; GRU ``gru.weight_ih_l{k}`` ``(3h, in_k)``,
  ``gru.weight_hh_l{k}`` ``(3h, h)``, ``gru.bias_ih_l{k}``, ``gru.bias_hh_l{k}`` ``(3h,)``
  (gate rows ``[0, h)`` r, ``[h, 2h)`` z, ``[2h, 3h)`` n, PyTorch's equations), then the head.
* ``<name>.json``: ``format``, ``format_version``, ``architecture`` (``kind``, ``window``,
  ``features``, ``outputs``, ``hidden``, ``activation`` ``"relu"`` (MLP), ``input_layout``
  ``"t*features+f"`` (MLP) or ``"tokens oldest first, zero initial state"`` (GRU),
  ``output_activation`` ``"tanh"``), ``window``, ``normalization`` (``mean``, ``std``: 20 each,
  applied per feature before the body), ``outputs`` (the 12 names), ``tensors`` (name, shape,
  dtype in file order), ``weights_file``, ``sha256`` of the weights file, optional
  ``provenance``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pathlib

import torch
from safetensors.torch import load_file, save

from training import export as export_mod
from training.model import OUTPUT_NAMES, GainTransformer, SmallConfig, WindowGRU, WindowMLP, build_network

FORMAT_NAME = "quadgain-small-regulator"
FORMAT_VERSION = 1
_BUFFERS = ("input_mean", "input_std")


def tensor_names(cfg: SmallConfig) -> list[str]:
    """The exported tensor names in manifest order."""
    if cfg.kind == "mlp":
        names = [f"fcs.{i}.{p}" for i in range(len(cfg.hidden)) for p in ("weight", "bias")]
    else:
        names = [f"gru.{p}_l{k}" for k in range(len(cfg.hidden))
                 for p in ("weight_ih", "weight_hh", "bias_ih", "bias_hh")]
    return names + ["head.weight", "head.bias"]


def export(model: WindowMLP | WindowGRU, target: str | pathlib.Path, name: str = "model",
           provenance: dict | None = None) -> tuple[pathlib.Path, pathlib.Path]:
    """Write ``<name>.safetensors`` and ``<name>.json`` (atomically, as :func:`training.export.export`).

    Raises:
        ValueError: A tensor missing, unknown or not finite.
    """
    target = pathlib.Path(target)
    if target.suffix == "" and not target.exists():
        target.mkdir(parents=True)
    weights_path, manifest_path = export_mod._paths(target, name)
    cfg = model.cfg
    state = model.state_dict()
    expected = tensor_names(cfg)
    extra = set(state) - set(expected) - set(_BUFFERS)
    if extra:
        raise ValueError(f"model has tensors the format does not know: {sorted(extra)}")
    tensors = {}
    for key in expected:
        t = state[key].detach().to(torch.float32).contiguous().clone()
        if not bool(torch.all(torch.isfinite(t))):
            raise ValueError(f"tensor {key!r} has non-finite values")
        tensors[key] = t
    weights = save(tensors, metadata={"format": FORMAT_NAME})
    export_mod._write_atomic(weights_path, weights)
    arch = {**dataclasses.asdict(cfg), "hidden": list(cfg.hidden), "output_activation": "tanh"}
    if cfg.kind == "mlp":
        arch.update(activation="relu", input_layout="t*features+f")
    else:
        arch.update(input_layout="tokens oldest first, zero initial state")
    manifest = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "architecture": arch,
        "window": cfg.window,
        "normalization": {"mean": [float(v) for v in model.input_mean.tolist()],
                          "std": [float(v) for v in model.input_std.tolist()]},
        "outputs": list(OUTPUT_NAMES),
        "tensors": [{"name": k, "shape": list(tensors[k].shape), "dtype": "F32"} for k in expected],
        "weights_file": weights_path.name,
        "sha256": hashlib.sha256(weights).hexdigest(),
    }
    if provenance is not None:
        manifest["provenance"] = provenance
    export_mod._write_atomic(manifest_path, (json.dumps(manifest, indent=2) + "\n").encode())
    return weights_path, manifest_path


def load(target: str | pathlib.Path, name: str = "model") -> WindowMLP | WindowGRU:
    """Load an export of :func:`export` back (eval mode, bit-identical weights).

    Raises:
        ValueError: Another format or version, a checksum mismatch, a missing or extra tensor.
    """
    weights_path, manifest_path = export_mod._paths(target, name)
    manifest = json.loads(manifest_path.read_text())
    if manifest.get("format") != FORMAT_NAME:
        raise ValueError(f"{manifest_path}: field 'format' is {manifest.get('format')!r}, expected {FORMAT_NAME!r}")
    if manifest.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{manifest_path}: unsupported format_version {manifest.get('format_version')!r}")
    digest = hashlib.sha256(weights_path.read_bytes()).hexdigest()
    if digest != manifest["sha256"]:
        raise ValueError(f"sha256 of {weights_path} is {digest}, manifest says {manifest['sha256']}")
    a = manifest["architecture"]
    cfg = SmallConfig(kind=a["kind"], window=a["window"], features=a["features"], outputs=a["outputs"],
                      hidden=tuple(a["hidden"]))
    norm = manifest["normalization"]
    model = build_network(cfg.kind, cfg.window, mean=torch.tensor(norm["mean"], dtype=torch.float32),
                          std=torch.tensor(norm["std"], dtype=torch.float32), small=cfg)
    tensors = load_file(str(weights_path))
    if set(tensors) != set(tensor_names(cfg)):
        raise ValueError(f"{weights_path}: tensor set mismatch: {sorted(set(tensors) ^ set(tensor_names(cfg)))}")
    state = dict(tensors)
    state["input_mean"], state["input_std"] = model.input_mean, model.input_std
    model.load_state_dict(state, strict=True)
    return model.eval()


def export_any(model: torch.nn.Module, target: str | pathlib.Path, name: str = "model",
               provenance: dict | None = None) -> tuple[pathlib.Path, pathlib.Path]:
    """The transformer's format for a :class:`GainTransformer`, this module's for a small network."""
    if isinstance(model, GainTransformer):
        return export_mod.export(model, target, name, provenance=provenance)
    return export(model, target, name, provenance=provenance)


def load_any(target: str | pathlib.Path, name: str = "model") -> torch.nn.Module:
    """Load an export of either format (dispatching on the manifest's ``format``)."""
    _, manifest_path = export_mod._paths(target, name)
    fmt = json.loads(manifest_path.read_text()).get("format")
    return export_mod.load(target, name) if fmt == export_mod.FORMAT_NAME else load(target, name)
