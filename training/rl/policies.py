"""stable-baselines3 policies whose actor **is** the Table-2 :class:`GainTransformer`.

Two policies, one per algorithm of ``quadgain-train-sb3`` (:mod:`training.rl.algos`):

* :class:`GainTransformerPolicy` (PPO, an ``ActorCriticPolicy``): the Gaussian's mean is
  ``GainTransformer(obs)`` itself (already in ``(-1, 1)`` by its tanh), the log-std is SB3's
  state-independent learned vector, the critic a separate MLP on the flattened window.
* :class:`GainTransformerSACPolicy` (SAC, a ``SACPolicy``): SB3's SAC squashes a Gaussian
  with ``tanh``, so the Gaussian's mean is the transformer's **pre-tanh** head output
  ``head(encode(obs))``; the deterministic action ``tanh(mean)`` is then exactly
  ``GainTransformer(obs)``. The log-std is a linear head on the transformer's last-token
  representation (SB3's SAC ``Actor`` layout: mean and log-std heads on one latent); the two
  Q-networks are separate MLPs on ``[flattened window, action]`` with their own optimizer, so
  critic-loss gradients never reach the regulator.

Either way the regulator is the policy's :attr:`gain_transformer`, which
:func:`training.export.export` writes and ``quadgain.load_regulator`` /
``quadgain fly --controller hybrid --regulator DIR`` fly in Rust.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN, Actor, SACPolicy
from torch import nn

from training.model import GainTransformer, ModelConfig, build_model


def check_spaces(
    cfg: ModelConfig, observation_space: spaces.Space, action_space: spaces.Space
) -> None:
    """Refuse spaces that do not match the model's input window and outputs.

    Args:
        cfg: The model's hyper-parameters.
        observation_space: Must be a ``Box`` of shape ``(cfg.window, cfg.features)``.
        action_space: Must be a ``Box`` of shape ``(cfg.outputs,)``.

    Raises:
        ValueError: Naming the space and the model's expected shape.
    """
    if not isinstance(observation_space, spaces.Box) or tuple(observation_space.shape) != (
        cfg.window,
        cfg.features,
    ):
        raise ValueError(
            f"observation space {observation_space} does not match the model's "
            f"(window={cfg.window}, features={cfg.features}) input"
        )
    if not isinstance(action_space, spaces.Box) or tuple(action_space.shape) != (cfg.outputs,):
        raise ValueError(
            f"action space {action_space} does not match the model's {cfg.outputs} outputs"
        )


def build_actor_model(cfg: ModelConfig, seed: int, head_init_scale: float) -> GainTransformer:
    """``build_model(cfg, seed)`` in train mode with the head weights scaled (alpha starts ~0).

    Args:
        cfg: Architecture.
        seed: ``build_model`` seed (Xavier init).
        head_init_scale: Factor on the head's weight matrix.

    Returns:
        The network.
    """
    gt = build_model(cfg, seed=seed).train()
    with torch.no_grad():
        gt.head.weight.mul_(head_init_scale)
    return gt


# --------------------------------------------------------------------------------------------
# PPO: the actor's Gaussian mean is GainTransformer(obs)
# --------------------------------------------------------------------------------------------
class WindowExtractor(BaseFeaturesExtractor):
    """Pass the ``(B, W, 20)`` window through unchanged (the transformer needs the tokens)."""

    def __init__(self, observation_space: spaces.Box) -> None:
        """Record ``features_dim = W * 20`` (what the critic MLP sees once flattened).

        Args:
            observation_space: The env's ``Box(-5, 5, (W, 20))``.
        """
        super().__init__(observation_space, int(np.prod(observation_space.shape)))

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """Return the windows as they are.

        Args:
            observations: ``(B, W, 20)`` float windows.

        Returns:
            The same tensor.
        """
        return observations


class TransformerActorMlpCritic(nn.Module):
    """SB3's ``mlp_extractor`` slot: actor = the GainTransformer, critic = an MLP.

    ``forward_actor`` returns ``GainTransformer(obs)`` (12 values in ``(-1, 1)``), which the
    policy uses directly as the Gaussian mean (its ``action_net`` is the identity).
    """

    def __init__(
        self,
        gain_transformer: GainTransformer,
        critic_arch: Sequence[int],
        activation_fn: type[nn.Module],
    ) -> None:
        """Build the critic MLP beside the given transformer.

        Args:
            gain_transformer: The regulator network (kept as ``policy_net``).
            critic_arch: Hidden sizes of the critic MLP on the flattened window.
            activation_fn: Critic activation.
        """
        super().__init__()
        cfg = gain_transformer.cfg
        self.policy_net = gain_transformer
        layers: list[nn.Module] = [nn.Flatten()]
        last = cfg.window * cfg.features
        for width in critic_arch:
            layers += [nn.Linear(last, int(width)), activation_fn()]
            last = int(width)
        self.value_net = nn.Sequential(*layers)
        self.latent_dim_pi = cfg.outputs
        self.latent_dim_vf = last

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Actor and critic latents.

        Args:
            features: ``(B, W, 20)`` windows.

        Returns:
            ``(alpha, critic_latent)``.
        """
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        """``GainTransformer(features)``."""
        return self.policy_net(features)

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        """The critic MLP's last hidden layer."""
        return self.value_net(features)


def build_actor_critic(
    cfg: ModelConfig,
    model_seed: int = 0,
    head_init_scale: float = 0.01,
    critic_arch: Sequence[int] = (64, 64),
    activation_fn: type[nn.Module] = nn.Tanh,
) -> TransformerActorMlpCritic:
    """The Table-2 actor (Xavier init, head scaled so alpha starts near 0) beside a critic MLP.

    Shared by :class:`GainTransformerPolicy` (SB3) and :mod:`training.distributed.rllib_ppo`
    (RLlib).

    Args:
        cfg: The GainTransformer's hyper-parameters.
        model_seed: Seed of :func:`training.model.build_model`.
        head_init_scale: Factor on the head's weights.
        critic_arch: Hidden sizes of the critic MLP.
        activation_fn: Critic activation.

    Returns:
        The actor-critic body (``policy_net`` is the GainTransformer).
    """
    return TransformerActorMlpCritic(build_actor_model(cfg, model_seed, head_init_scale), critic_arch, activation_fn)


class GainTransformerPolicy(ActorCriticPolicy):
    """An ``ActorCriticPolicy`` whose action mean is exactly ``GainTransformer(obs)``.

    Extra keyword arguments (all optional; everything else is ``ActorCriticPolicy``'s):

    | Parameter       | Type      | Default  | Description                                  |
    |-----------------|-----------|----------|----------------------------------------------|
    | model           | dict      | Table 2  | ``ModelConfig`` fields (window = the env's)  |
    | model_seed      | int       | 0        | seed of ``build_model`` (Xavier init)        |
    | head_init_scale | float     | 0.01     | head weight scale: alpha starts near 0       |
    | critic_arch     | list[int] | [64, 64] | hidden sizes of the critic MLP               |

    ``ortho_init`` is forced off: SB3's orthogonal init would overwrite the Table-2 (Xavier)
    initialisation of the actor. ``action_net`` is the identity, so the exported regulator is
    the whole actor. The regulator is :attr:`gain_transformer`.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Callable[[float], float],
        *args: Any,
        model: dict[str, Any] | None = None,
        model_seed: int = 0,
        head_init_scale: float = 0.01,
        critic_arch: Sequence[int] = (64, 64),
        **kwargs: Any,
    ) -> None:
        """Build the policy (see the class docstring for the extra arguments)."""
        cfg = ModelConfig(**(model or {}))
        check_spaces(cfg, observation_space, action_space)
        self._gt_spec = (
            cfg,
            int(model_seed),
            float(head_init_scale),
            tuple(int(w) for w in critic_arch),
        )
        kwargs["ortho_init"] = False
        kwargs.setdefault("features_extractor_class", WindowExtractor)
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        """Put the GainTransformer (actor) and the critic MLP into SB3's extractor slot."""
        cfg, seed, head_scale, critic_arch = self._gt_spec
        self.mlp_extractor = build_actor_critic(cfg, seed, head_scale, critic_arch, self.activation_fn).to(
            self.device
        )

    def _build(self, lr_schedule: Callable[[float], float]) -> None:
        """SB3's build, then make ``action_net`` the identity and rebuild the optimizer."""
        super()._build(lr_schedule)
        self.action_net = nn.Identity()
        self.optimizer = self.optimizer_class(
            self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )

    @property
    def gain_transformer(self) -> GainTransformer:
        """The actor: the Table-2 network that :func:`training.export.export` writes."""
        return self.mlp_extractor.policy_net


# --------------------------------------------------------------------------------------------
# SAC: tanh(the Gaussian's mean) is GainTransformer(obs)
# --------------------------------------------------------------------------------------------
class GainTransformerActor(Actor):
    """SB3's SAC ``Actor`` with the GainTransformer in place of its MLP and mean head.

    ``get_action_dist_params(obs)`` returns ``mean = head(encode(obs))`` (the transformer's
    pre-tanh output) and ``log_std = clamp(log_std(encode(obs)), -20, 2)``;
    ``SquashedDiagGaussianDistribution`` then samples ``tanh(mean + std * eps)`` and its mode
    (the deterministic action) is ``tanh(mean) = GainTransformer(obs)`` bit for bit. The
    features extractor is SB3's ``FlattenExtractor``; the flat window is viewed back as
    ``(B, W, 20)`` (no copy, no arithmetic) before the transformer.

    Extra keyword arguments besides ``Actor``'s: ``model`` (``ModelConfig`` fields),
    ``model_seed``, ``head_init_scale`` (see :class:`GainTransformerSACPolicy`). The log-std
    head starts with zero weights and bias ``log_std_init`` (a state-independent std at
    first). gSDE (``use_sde``) is refused: its noise is a function of the latent, not a head.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: nn.Module,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        use_sde: bool = False,
        log_std_init: float = -3,
        full_std: bool = True,
        use_expln: bool = False,
        clip_mean: float = 2.0,
        normalize_images: bool = True,
        *,
        model: dict[str, Any] | None = None,
        model_seed: int = 0,
        head_init_scale: float = 0.01,
    ) -> None:
        """Build the actor (see the class docstring)."""
        if use_sde:
            raise ValueError("GainTransformerSACPolicy does not support use_sde (gSDE)")
        if list(net_arch):
            raise ValueError(
                f"the SAC actor is the GainTransformer; its net_arch must be [], got {net_arch}"
            )
        super().__init__(
            observation_space,
            action_space,
            [],
            features_extractor,
            features_dim,
            activation_fn,
            False,
            log_std_init,
            full_std,
            use_expln,
            clip_mean,
            normalize_images,
        )
        cfg = ModelConfig(**(model or {}))
        check_spaces(cfg, observation_space, action_space)
        self.model_kwargs = dict(model or {})
        self.model_seed = int(model_seed)
        self.head_init_scale = float(head_init_scale)
        # Actor built an MLP mean / log-std on the flat window; replace both
        del self.mu
        self.latent_pi = nn.Identity()
        self.gain_transformer = build_actor_model(cfg, self.model_seed, self.head_init_scale)
        self.log_std = nn.Linear(cfg.d_model, cfg.outputs)
        with torch.no_grad():
            self.log_std.weight.zero_()
            self.log_std.bias.fill_(float(log_std_init))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            model=self.model_kwargs,
            model_seed=self.model_seed,
            head_init_scale=self.head_init_scale,
        )
        return data

    def get_action_dist_params(
        self, obs: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
        """Pre-tanh mean ``head(encode(obs))`` and clamped log-std ``log_std(encode(obs))``.

        Args:
            obs: ``(B, W, 20)`` windows.

        Returns:
            ``(mean, log_std, {})``, both ``(B, 12)``.
        """
        cfg = self.gain_transformer.cfg
        flat = self.extract_features(obs, self.features_extractor)
        z = self.gain_transformer.encode(flat.view(-1, cfg.window, cfg.features))
        mean = self.gain_transformer.head(z)
        log_std = torch.clamp(self.log_std(z), LOG_STD_MIN, LOG_STD_MAX)
        return mean, log_std, {}


class GainTransformerSACPolicy(SACPolicy):
    """A ``SACPolicy`` whose deterministic action is exactly ``GainTransformer(obs)``.

    Extra keyword arguments (all optional; everything else is ``SACPolicy``'s except
    ``net_arch``, ``use_sde`` and ``share_features_extractor``, which are fixed):

    | Parameter       | Type      | Default    | Description                                   |
    |-----------------|-----------|------------|-----------------------------------------------|
    | model           | dict      | Table 2    | ``ModelConfig`` fields (window = the env's)   |
    | model_seed      | int       | 0          | seed of ``build_model`` (Xavier init)         |
    | head_init_scale | float     | 0.01       | head weight scale: alpha starts near 0        |
    | critic_arch     | list[int] | [256, 256] | hidden sizes of each Q-network MLP            |
    | log_std_init    | float     | -3         | initial log-std (pre-tanh units), SB3's       |

    The actor is :class:`GainTransformerActor`; the ``n_critics`` Q-networks (SB3's
    ``ContinuousCritic``) are MLPs on the flattened window concatenated with the action, with
    their own features extractor (``share_features_extractor=False``) and optimizer, so the
    critic loss never updates the regulator (the actor loss reaches the critics' parameters
    only as gradients that the critic optimizer zeroes before its own step). The regulator is
    :attr:`gain_transformer`.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Callable[[float], float],
        *args: Any,
        model: dict[str, Any] | None = None,
        model_seed: int = 0,
        head_init_scale: float = 0.01,
        critic_arch: Sequence[int] = (256, 256),
        **kwargs: Any,
    ) -> None:
        """Build the policy (see the class docstring for the extra arguments)."""
        cfg = ModelConfig(**(model or {}))
        check_spaces(cfg, observation_space, action_space)
        for fixed in ("net_arch", "use_sde", "share_features_extractor"):
            if kwargs.get(fixed):
                raise ValueError(
                    f"GainTransformerSACPolicy sets {fixed} itself (got {kwargs[fixed]!r}); "
                    "use critic_arch for the Q-networks"
                )
            kwargs.pop(fixed, None)
        self._gt_spec = {
            "model": dict(model or {}),
            "model_seed": int(model_seed),
            "head_init_scale": float(head_init_scale),
        }
        self.critic_arch = [int(w) for w in critic_arch]
        kwargs.setdefault("features_extractor_class", FlattenExtractor)
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            *args,
            net_arch={"pi": [], "qf": self.critic_arch},
            use_sde=False,
            share_features_extractor=False,
            **kwargs,
        )

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> Actor:
        """A :class:`GainTransformerActor` (SB3 calls this from ``_build``)."""
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return GainTransformerActor(**actor_kwargs, **self._gt_spec).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.pop("net_arch", None)
        data.pop("use_sde", None)
        data.update(self._gt_spec, critic_arch=self.critic_arch)
        return data

    @property
    def gain_transformer(self) -> GainTransformer:
        """The actor's Table-2 network that :func:`training.export.export` writes."""
        return self.actor.gain_transformer
