"""The trained regulator in pure Rust: run an export of ``training/export.py`` without torch.

The network (the Table-2 Transformer of Zhou et al. 2026, Eqs. 9-12) is evaluated by
``quadgain_nn``, the same forward pass the ``quadgain`` binary flies, which matches PyTorch to
``1e-5`` on ``alpha``. Use it to fly a trained regulator in :class:`quadgain.env.QuadgainEnv`::

    >>> from quadgain import load_regulator
    >>> from quadgain.env import QuadgainEnv
    >>> regulator = load_regulator()          # the shipped regulator (or load_regulator("DIR"))
    >>> env = QuadgainEnv(scenario="V1_02_medium", window=regulator.window)
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(regulator(obs))
"""

from __future__ import annotations

import json
import os

import numpy as np

from quadgain import _core

__all__ = ["RustRegulator", "load_regulator"]


class RustRegulator:
    """A loaded regulator network: observation windows in, gain-adjustment factors out.

    Calling it is allocation-free on the Rust side for a single window and releases the GIL for
    a batch. Errors (a missing file, a manifest field, a tensor's name, shape or dtype, the
    weights' checksum, an input of the wrong shape or dtype, a NaN or infinite input) raise
    :class:`~quadgain.exceptions.RegulatorError`, a ``ValueError``, whose message names the
    field, tensor, shape or index at fault.

    Attributes:
        window: The observation window ``W`` the network was exported for.
        features: Features per step ``F`` (20).
        output_names: The 12 outputs in order (``kp_roll``, ..., ``kd_thrust``).
        weights_path: The ``.safetensors`` file loaded (``None`` for the shipped regulator).
        manifest_path: The ``.json`` manifest loaded (``None`` for the shipped regulator).
        shipped: Whether this is the shipped regulator (embedded in the extension).
        provenance: The shipped regulator's record (command, seeds, budget, evaluation, git
            revision), or the ``provenance`` field of a loaded manifest (``None`` if absent).
    """

    def __init__(self, path: str | os.PathLike[str] | None = None) -> None:
        """Load an export, or the shipped regulator.

        Args:
            path: The export's ``.json`` manifest or ``.safetensors`` weights (the other file
                is found beside it), or their common stem; ``None`` for the shipped regulator
                (``tuned/regulator.*``, embedded in the extension as in the binary).

        Raises:
            RegulatorError: The files cannot be read or do not form a valid export.
        """
        self._core = _core.Regulator(None if path is None else os.fspath(path))
        self.window: int = self._core.window
        self.features: int = self._core.features
        self.output_names: list[str] = list(self._core.output_names)
        self.shipped: bool = bool(self._core.shipped)
        self.weights_path: str | None = None if self.shipped else os.fspath(self._core.weights_path)
        self.manifest_path: str | None = None if self.shipped else os.fspath(self._core.manifest_path)
        if self.shipped:
            manifest = json.loads(self._core.shipped_manifest)
        else:
            with open(self.manifest_path, encoding="utf-8") as f:
                manifest = json.load(f)
        self.provenance: dict | None = manifest.get("provenance")

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Gain-adjustment factors ``alpha`` for one observation window or a batch of them.

        Args:
            obs: ``(W, F)`` float32 (one window, oldest step first, as the env returns it) or
                ``(N, W, F)`` float32 (a batch, e.g. a vector env's observations). Any memory
                layout is accepted; other dtypes are refused rather than silently converted.

        Returns:
            ``(12,)`` float64 for one window, ``(N, 12)`` float64 for a batch; each value in
            ``[-1, 1]`` (the tanh's range, clamped to the manifest's ``output_bounds`` if it has
            them, as the shipped regulator does), ready to be passed to ``env.step``.

        Raises:
            RegulatorError: ``obs`` is not a float32 array of one of those shapes, or holds
                NaN or infinity (the message names the step and feature).
        """
        return self._core(obs)

    def __repr__(self) -> str:
        """The manifest path (or ``shipped``) and window."""
        if self.shipped:
            return f"RustRegulator(shipped, window={self.window})"
        return f"RustRegulator(manifest={self.manifest_path!r}, window={self.window})"


def load_regulator(path: str | os.PathLike[str] | None = None) -> RustRegulator:
    """Load the shipped regulator, or an export of ``training/export.py``, for pure-Rust inference.

    Args:
        path: ``None`` (default): the shipped regulator (``tuned/regulator.*``, made by
            ``make regulator``; its record is ``.provenance``). Otherwise the export: the folder
            ``training.export.export`` writes (``quadgain-export --out DIR``), its ``.json``
            manifest, its ``.safetensors`` weights, or their stem. The weights file read is the
            one the manifest's ``weights_file`` names.

    Returns:
        A callable mapping ``(W, 20)`` float32 windows to ``(12,)`` float64 ``alpha``
        (``(N, W, 20)`` to ``(N, 12)``).

    Raises:
        RegulatorError: The export cannot be read or is invalid (names the field or tensor).

    Example:
        >>> from quadgain import load_regulator
        >>> reg = load_regulator("rust/nn/tests/fixtures/model.json")
        >>> reg(np.zeros((reg.window, 20), dtype=np.float32)).shape
        (12,)
    """
    return RustRegulator(path)
