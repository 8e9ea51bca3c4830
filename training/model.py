"""The Table-2 gain-scheduling Transformer (Zhou et al., Sci. Rep. 2026, Eqs. 9-12, Table 2).

The network maps a window of the last ``W`` feature vectors (20 features per control step,
oldest first) to the 12 gain-adjustment factors ``alpha in (-1, 1)^12``::

    x_n   = (x - mean) / std                         # fixed input normalisation (buffers)
    h_0   = x_n @ embed.weight.T + embed.bias + pos_embed        # (W, d_model)
    for each encoder layer l (pre-norm by default, see ``ModelConfig.norm_first``):
        a   = LN1(h)
        h   = h + MHA(a)                              # H heads, d_k = d_model / H
        h   = h + FFN(LN2(h))                         # Linear -> act -> Linear
    z     = final_norm(h[-1])                         # pre-norm only
    alpha = tanh(z @ head.weight.T + head.bias)

Attention is written out explicitly (no ``nn.MultiheadAttention``) so that the Rust
inference path in ``rust/nn`` reproduces exactly the same arithmetic and there is no fused
eval-mode fast path to chase. Choices where the paper is silent:

* positional encoding: a *learned* ``(W, d_model)`` embedding (initialised N(0, 0.02));
* activation: ReLU by default (``"gelu"`` = exact erf GELU is also supported);
* LayerNorm placement: pre-norm by default (``norm_first=True``), with a final LayerNorm on
  the last token; post-norm (the original 2017 layout, no final LayerNorm) is supported too;
* LayerNorm eps = 1e-5; dropout is not used at all (the model is a regressor for a control
  loop and Table 2 lists no dropout);
* initialisation: Xavier-uniform on every ``nn.Linear`` weight matrix (embedding, fused QKV
  projection, attention output, both FFN layers, head); all biases zero; LayerNorm
  weight 1 / bias 0.
"""

from __future__ import annotations

import dataclasses
import math

import torch
from torch import nn

#: Names of the 12 outputs, in order: Kp, Ki, Kd factors for roll, pitch, yaw, thrust.
OUTPUT_NAMES: tuple[str, ...] = tuple(
    f"{gain}_{channel}"
    for gain in ("kp", "ki", "kd")
    for channel in ("roll", "pitch", "yaw", "thrust")
)

#: LayerNorm epsilon used everywhere (PyTorch's default).
LAYER_NORM_EPS: float = 1e-5


@dataclasses.dataclass(frozen=True)
class ModelConfig:
    """Hyper-parameters of :class:`GainTransformer` (defaults: the paper's Table 2).

    Attributes:
        window: Number of tokens ``W`` (control steps) per input window.
        d_model: Embedding dimension.
        heads: Number of attention heads ``H``; ``d_k = d_model / heads``.
        layers: Number of encoder layers ``L``.
        ffn: Hidden size of the feed-forward network in each encoder layer.
        features: Input features per token (Eq. 9).
        outputs: Number of outputs (the 12 gain-adjustment factors).
        activation: FFN activation, ``"relu"`` or ``"gelu"`` (exact erf form).
        norm_first: Pre-norm (``True``) or post-norm (``False``) encoder layers.
    """

    window: int = 16
    d_model: int = 64
    heads: int = 4
    layers: int = 3
    ffn: int = 256
    features: int = 20
    outputs: int = 12
    activation: str = "relu"
    norm_first: bool = True

    def __post_init__(self) -> None:
        """Validate the hyper-parameters.

        Raises:
            ValueError: If a dimension is not positive, ``d_model`` is not divisible by
                ``heads`` or ``activation`` is unknown.
        """
        for name in ("window", "d_model", "heads", "layers", "ffn", "features", "outputs"):
            if getattr(self, name) <= 0:
                raise ValueError(f"ModelConfig.{name} must be positive, got {getattr(self, name)}")
        if self.d_model % self.heads != 0:
            raise ValueError(f"d_model={self.d_model} is not divisible by heads={self.heads}")
        if self.activation not in ("relu", "gelu"):
            raise ValueError(f"activation must be 'relu' or 'gelu', got {self.activation!r}")

    @property
    def d_k(self) -> int:
        """Per-head key/query/value dimension ``d_model / heads``."""
        return self.d_model // self.heads


class SelfAttention(nn.Module):
    """Multi-head self-attention with a fused QKV projection.

    ``qkv.weight`` is ``(3 d_model, d_model)``: rows ``[0, d)`` give Q, ``[d, 2d)`` K and
    ``[2d, 3d)`` V; head ``h`` uses features ``[h d_k, (h + 1) d_k)`` of each.
    """

    def __init__(self, cfg: ModelConfig) -> None:
        """Create the projections.

        Args:
            cfg: Model hyper-parameters.
        """
        super().__init__()
        self.heads = cfg.heads
        self.d_k = cfg.d_k
        self.qkv = nn.Linear(cfg.d_model, 3 * cfg.d_model)
        self.out = nn.Linear(cfg.d_model, cfg.d_model)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Attend over the window.

        Args:
            x: ``(B, W, d_model)`` token representations.

        Returns:
            ``(B, W, d_model)`` attention output after the output projection.
        """
        b, w, d = x.shape
        q, k, v = self.qkv(x).split(d, dim=-1)
        q = q.view(b, w, self.heads, self.d_k).transpose(1, 2)  # (B, H, W, d_k)
        k = k.view(b, w, self.heads, self.d_k).transpose(1, 2)
        v = v.view(b, w, self.heads, self.d_k).transpose(1, 2)
        scores = (q @ k.transpose(-2, -1)) / math.sqrt(self.d_k)
        weights = torch.softmax(scores, dim=-1)
        ctx = (weights @ v).transpose(1, 2).reshape(b, w, d)
        return self.out(ctx)


class FeedForward(nn.Module):
    """Position-wise FFN ``fc2(act(fc1(x)))``."""

    def __init__(self, cfg: ModelConfig) -> None:
        """Create the two linear layers.

        Args:
            cfg: Model hyper-parameters.
        """
        super().__init__()
        self.fc1 = nn.Linear(cfg.d_model, cfg.ffn)
        self.fc2 = nn.Linear(cfg.ffn, cfg.d_model)
        self.act: nn.Module = nn.ReLU() if cfg.activation == "relu" else nn.GELU()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Apply the FFN to every token.

        Args:
            x: ``(..., d_model)`` input.

        Returns:
            ``(..., d_model)`` output.
        """
        return self.fc2(self.act(self.fc1(x)))


class EncoderLayer(nn.Module):
    """One Transformer encoder layer (pre- or post-norm residual blocks)."""

    def __init__(self, cfg: ModelConfig) -> None:
        """Create the sub-blocks.

        Args:
            cfg: Model hyper-parameters.
        """
        super().__init__()
        self.norm_first = cfg.norm_first
        self.norm1 = nn.LayerNorm(cfg.d_model, eps=LAYER_NORM_EPS)
        self.attn = SelfAttention(cfg)
        self.norm2 = nn.LayerNorm(cfg.d_model, eps=LAYER_NORM_EPS)
        self.ffn = FeedForward(cfg)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Apply the layer.

        Args:
            x: ``(B, W, d_model)`` input.

        Returns:
            ``(B, W, d_model)`` output.
        """
        if self.norm_first:
            x = x + self.attn(self.norm1(x))
            return x + self.ffn(self.norm2(x))
        x = self.norm1(x + self.attn(x))
        return self.norm2(x + self.ffn(x))


class GainTransformer(nn.Module):
    """Feature window ``(B, W, 20)`` -> gain-adjustment factors ``alpha`` ``(B, 12)``.

    The module's ``state_dict`` keys (minus the ``input_mean`` / ``input_std`` buffers, which
    go into the manifest) are exactly the tensor names of the safetensors export; see
    ``training/README.md``.
    """

    def __init__(
        self,
        cfg: ModelConfig | None = None,
        mean: torch.Tensor | None = None,
        std: torch.Tensor | None = None,
    ) -> None:
        """Build the network with Xavier-uniform weights.

        Args:
            cfg: Hyper-parameters; Table 2 defaults if ``None``.
            mean: Fixed per-feature input mean ``(features,)``; zeros if ``None``.
            std: Fixed per-feature input scale ``(features,)``; ones if ``None``.

        Raises:
            ValueError: If ``mean`` / ``std`` have the wrong shape or ``std`` is not positive.
        """
        super().__init__()
        self.cfg = cfg if cfg is not None else ModelConfig()
        c = self.cfg
        mean_t = torch.zeros(c.features) if mean is None else torch.as_tensor(mean, dtype=torch.float32)
        std_t = torch.ones(c.features) if std is None else torch.as_tensor(std, dtype=torch.float32)
        if mean_t.shape != (c.features,) or std_t.shape != (c.features,):
            raise ValueError(f"mean and std must have shape ({c.features},)")
        if not bool(torch.all(std_t > 0)) or not bool(torch.all(torch.isfinite(std_t))):
            raise ValueError("std must be finite and positive")
        self.register_buffer("input_mean", mean_t.clone())
        self.register_buffer("input_std", std_t.clone())
        self.embed = nn.Linear(c.features, c.d_model)
        self.pos_embed = nn.Parameter(torch.zeros(c.window, c.d_model))
        self.layers = nn.ModuleList(EncoderLayer(c) for _ in range(c.layers))
        self.final_norm: nn.LayerNorm | None = (
            nn.LayerNorm(c.d_model, eps=LAYER_NORM_EPS) if c.norm_first else None
        )
        self.head = nn.Linear(c.d_model, c.outputs)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Xavier-uniform on every Linear weight, zero biases, N(0, 0.02) positions."""
        for module in self.modules():
            if isinstance(module, nn.Linear):
                nn.init.xavier_uniform_(module.weight)
                nn.init.zeros_(module.bias)
            elif isinstance(module, nn.LayerNorm):
                nn.init.ones_(module.weight)
                nn.init.zeros_(module.bias)
        nn.init.normal_(self.pos_embed, mean=0.0, std=0.02)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """The last token's representation ``z`` (what the head reads; see the module docstring).

        ``forward(x) == tanh(head(encode(x)))`` exactly (the same operations in the same order);
        the SAC actor of ``training/rl/policies.py`` uses ``head(encode(x))`` as the mean of
        its tanh-squashed Gaussian and ``z`` for its log-std.

        Args:
            x: ``(B, W, features)`` windows, oldest step first.

        Returns:
            ``(B, d_model)``.

        Raises:
            ValueError: If ``x`` does not have shape ``(B, window, features)``.
        """
        c = self.cfg
        if x.dim() != 3 or x.shape[1] != c.window or x.shape[2] != c.features:
            raise ValueError(f"expected (B, {c.window}, {c.features}) input, got {tuple(x.shape)}")
        h = self.embed((x - self.input_mean) / self.input_std) + self.pos_embed
        for layer in self.layers:
            h = layer(h)
        z = h[:, -1, :]
        if self.final_norm is not None:
            z = self.final_norm(z)
        return z

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Compute alpha for a batch of windows.

        Args:
            x: ``(B, W, features)`` windows, oldest step first.

        Returns:
            ``(B, outputs)`` gain-adjustment factors in ``(-1, 1)``.

        Raises:
            ValueError: If ``x`` does not have shape ``(B, window, features)``.
        """
        return torch.tanh(self.head(self.encode(x)))


def build_model(
    cfg: ModelConfig | None = None,
    seed: int = 0,
    mean: torch.Tensor | None = None,
    std: torch.Tensor | None = None,
) -> GainTransformer:
    """Construct a :class:`GainTransformer` deterministically from a seed, in eval mode.

    Args:
        cfg: Hyper-parameters; Table 2 defaults if ``None``.
        seed: Seed of the generator used for the initial weights.
        mean: Optional fixed input mean.
        std: Optional fixed input scale.

    Returns:
        The freshly initialised model.
    """
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = GainTransformer(cfg, mean=mean, std=std)
    return model.eval()


# --------------------------------------------------------------------------------------------
# Small networks over the same window (issue 19: the Table-2 model against a small one at
# equal data). Same input (``(B, W, 20)`` windows, the same fixed normalisation buffers) and
# the same output (``tanh`` -> 12 factors), so they train, select and fly exactly as the
# transformer does; only the body differs.
# --------------------------------------------------------------------------------------------
#: The architectures :func:`build_network` knows (``quadgain-imitate --model``).
ARCHITECTURES: tuple[str, ...] = ("transformer", "mlp", "gru")


@dataclasses.dataclass(frozen=True)
class SmallConfig:
    """Hyper-parameters of :class:`WindowMLP` and :class:`WindowGRU`.

    Attributes:
        kind: ``"mlp"`` (an MLP over the flattened, normalised window) or ``"gru"`` (a GRU
            over the window's tokens, oldest first; the head reads its last hidden state).
        window: Tokens per window ``W``.
        features: Features per token.
        outputs: Number of outputs (12).
        hidden: Hidden widths: the MLP's layers, or ``(h,)`` * layers of the GRU (all equal).
    """

    kind: str = "mlp"
    window: int = 16
    features: int = 20
    outputs: int = 12
    hidden: tuple[int, ...] = (256, 256)

    def __post_init__(self) -> None:
        """Validate (positive sizes, a known kind, equal GRU widths).

        Raises:
            ValueError: Naming the field.
        """
        if self.kind not in ("mlp", "gru"):
            raise ValueError(f"SmallConfig.kind must be 'mlp' or 'gru', got {self.kind!r}")
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        for name in ("window", "features", "outputs"):
            if getattr(self, name) <= 0:
                raise ValueError(f"SmallConfig.{name} must be positive, got {getattr(self, name)}")
        if not self.hidden or any(h <= 0 for h in self.hidden):
            raise ValueError(f"SmallConfig.hidden must be non-empty and positive, got {self.hidden}")
        if self.kind == "gru" and len(set(self.hidden)) != 1:
            raise ValueError(f"a GRU's layers share one width, got hidden={self.hidden}")


#: The small networks compared in benchmarks/RESULTS.md ("Issue 19: models, data and RL"):
#: the MLP has Table 2's parameter count (151 k against 153 k) at an eighth of its FLOPs per
#: window (0.30 M against 2.4 M); the GRU 17 k parameters and 0.52 M FLOPs.
SMALL_DEFAULTS: dict[str, SmallConfig] = {
    "mlp": SmallConfig(kind="mlp", hidden=(256, 256)),
    "gru": SmallConfig(kind="gru", hidden=(64,)),
}


class _Normalised(nn.Module):
    """The fixed input normalisation shared by the small networks (the transformer's buffers)."""

    def __init__(self, features: int, mean: torch.Tensor | None, std: torch.Tensor | None) -> None:
        """Register ``input_mean`` / ``input_std`` (zeros / ones by default).

        Raises:
            ValueError: Wrong shape, or ``std`` not finite and positive.
        """
        super().__init__()
        mean_t = torch.zeros(features) if mean is None else torch.as_tensor(mean, dtype=torch.float32)
        std_t = torch.ones(features) if std is None else torch.as_tensor(std, dtype=torch.float32)
        if mean_t.shape != (features,) or std_t.shape != (features,):
            raise ValueError(f"mean and std must have shape ({features},)")
        if not bool(torch.all(std_t > 0)) or not bool(torch.all(torch.isfinite(std_t))):
            raise ValueError("std must be finite and positive")
        self.register_buffer("input_mean", mean_t.clone())
        self.register_buffer("input_std", std_t.clone())

    def check(self, x: torch.Tensor, window: int, features: int) -> torch.Tensor:
        """``(x - mean) / std`` after checking ``x`` is ``(B, window, features)``.

        Raises:
            ValueError: On another shape.
        """
        if x.dim() != 3 or x.shape[1] != window or x.shape[2] != features:
            raise ValueError(f"expected (B, {window}, {features}) input, got {tuple(x.shape)}")
        return (x - self.input_mean) / self.input_std


class WindowMLP(_Normalised):
    """``alpha = tanh(head(relu(... relu(fc_0(flatten(x_n))))))`` over the whole window.

    ``x_n`` is the normalised ``(W, 20)`` window flattened oldest step first (index
    ``t * 20 + f``); ``fc_i`` are ``Linear`` layers of widths ``cfg.hidden``, ReLU between,
    the head a ``Linear(hidden[-1], 12)``. Xavier-uniform weights, zero biases (as Table 2's).
    """

    def __init__(self, cfg: SmallConfig, mean: torch.Tensor | None = None, std: torch.Tensor | None = None) -> None:
        """Build the layers (``cfg.kind`` must be ``"mlp"``)."""
        if cfg.kind != "mlp":
            raise ValueError(f"WindowMLP needs kind 'mlp', got {cfg.kind!r}")
        super().__init__(cfg.features, mean, std)
        self.cfg = cfg
        widths = (cfg.window * cfg.features, *cfg.hidden)
        self.fcs = nn.ModuleList(nn.Linear(a, b) for a, b in zip(widths[:-1], widths[1:]))
        self.head = nn.Linear(widths[-1], cfg.outputs)
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.xavier_uniform_(m.weight)
                nn.init.zeros_(m.bias)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """The last hidden layer ``(B, hidden[-1])`` (what the head reads)."""
        h = self.check(x, self.cfg.window, self.cfg.features).flatten(1)
        for fc in self.fcs:
            h = torch.relu(fc(h))
        return h

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, W, 20)`` -> ``(B, 12)`` in ``(-1, 1)``."""
        return torch.tanh(self.head(self.encode(x)))


class WindowGRU(_Normalised):
    """A GRU (``len(cfg.hidden)`` layers, width ``cfg.hidden[0]``) over the normalised tokens,
    oldest first, from a zero state; ``alpha = tanh(head(h_W))`` on the top layer's last state.

    PyTorch's GRU equations (``r, z, n`` gates, ``h' = (1 - z) n + z h``); Xavier-uniform
    input and hidden weights, zero biases; the head as the MLP's.
    """

    def __init__(self, cfg: SmallConfig, mean: torch.Tensor | None = None, std: torch.Tensor | None = None) -> None:
        """Build the GRU (``cfg.kind`` must be ``"gru"``)."""
        if cfg.kind != "gru":
            raise ValueError(f"WindowGRU needs kind 'gru', got {cfg.kind!r}")
        super().__init__(cfg.features, mean, std)
        self.cfg = cfg
        self.gru = nn.GRU(cfg.features, cfg.hidden[0], num_layers=len(cfg.hidden), batch_first=True)
        self.head = nn.Linear(cfg.hidden[0], cfg.outputs)
        for name, p in self.named_parameters():
            if name.endswith("bias") or "bias" in name:
                nn.init.zeros_(p)
            else:
                nn.init.xavier_uniform_(p)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """The top layer's hidden state after the newest token ``(B, hidden)``."""
        out, _ = self.gru(self.check(x, self.cfg.window, self.cfg.features))
        return out[:, -1, :]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, W, 20)`` -> ``(B, 12)`` in ``(-1, 1)``."""
        return torch.tanh(self.head(self.encode(x)))


def parse_transformer_size(text: str, window: int = 16) -> ModelConfig:
    """``"D_MODEL,LAYERS,HEADS,FFN"`` (e.g. ``"32,3,4,128"``) as a :class:`ModelConfig`.

    Args:
        text: Four positive integers, comma-separated.
        window: ``W`` of the config.

    Returns:
        The config (the rest as Table 2: ReLU, pre-norm, 20 features, 12 outputs).

    Raises:
        ValueError: Not four integers, or dimensions :class:`ModelConfig` refuses.
    """
    parts = [t.strip() for t in text.split(",")]
    if len(parts) != 4 or not all(t.lstrip("-").isdigit() for t in parts):
        raise ValueError(f"transformer size {text!r}: want D_MODEL,LAYERS,HEADS,FFN, four integers (e.g. 32,3,4,128)")
    d_model, layers, heads, ffn = (int(t) for t in parts)
    return ModelConfig(window=window, d_model=d_model, layers=layers, heads=heads, ffn=ffn)


def build_network(
    kind: str = "transformer",
    window: int = 16,
    seed: int = 0,
    mean: torch.Tensor | None = None,
    std: torch.Tensor | None = None,
    small: SmallConfig | None = None,
    transformer: ModelConfig | None = None,
) -> nn.Module:
    """One of :data:`ARCHITECTURES`, deterministic from ``seed``, in eval mode.

    Args:
        kind: ``"transformer"`` (Table 2, :func:`build_model`), ``"mlp"`` or ``"gru"``.
        window: ``W`` (the dataset's).
        seed: Seed of the initial weights.
        mean: Fixed input mean.
        std: Fixed input scale.
        small: A small network's config (default :data:`SMALL_DEFAULTS` ``[kind]`` at ``window``).
        transformer: The transformer's config (default Table 2 at ``window``; its ``window``
            must be ``window``).

    Returns:
        The network.

    Raises:
        ValueError: An unknown ``kind``, or a ``transformer`` config of another window.
    """
    if kind == "transformer":
        cfg = transformer if transformer is not None else ModelConfig(window=window)
        if cfg.window != window:
            raise ValueError(f"transformer config has window {cfg.window}, the data {window}")
        return build_model(cfg, seed=seed, mean=mean, std=std)
    if kind not in SMALL_DEFAULTS:
        raise ValueError(f"unknown architecture {kind!r} (choices: {', '.join(ARCHITECTURES)})")
    cfg = small if small is not None else dataclasses.replace(SMALL_DEFAULTS[kind], window=window)
    cls = WindowMLP if kind == "mlp" else WindowGRU
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = cls(cfg, mean=mean, std=std)
    return model.eval()


def architecture_of(model: nn.Module) -> str:
    """``"transformer"``, ``"mlp"`` or ``"gru"`` for a network of this module."""
    if isinstance(model, GainTransformer):
        return "transformer"
    if isinstance(model, (WindowMLP, WindowGRU)):
        return model.cfg.kind
    raise TypeError(f"not a regulator network of training.model: {type(model).__name__}")
