"""The stable-baselines3 algorithms that train the Table-2 regulator: what differs between them.

Each :class:`AlgoSpec` names the SB3 class, its policy (:mod:`training.rl.policies`, whose
actor is the :class:`~training.model.GainTransformer`), the constructor arguments accepted
from a hyper-parameter file (:mod:`training.rl.hyperparams`) and the default evaluation
interval. :func:`make_model` builds one, optionally starting its actor from an export.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from typing import Any

from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm

from training.model import GainTransformer
from training.rl.policies import GainTransformerPolicy, GainTransformerSACPolicy


@dataclasses.dataclass(frozen=True)
class AlgoSpec:
    """What differs between the algorithms: class, policy, accepted YAML keys, defaults.

    Attributes:
        cls: The SB3 algorithm.
        policy: The policy class (the YAML's ``policy``: its dotted path or its name).
        keys: Constructor arguments accepted from the YAML.
        schedules: Keys that accept RL Zoo's ``lin_<x>``.
        default_eval_freq: ``eval_freq`` (env steps over all envs) when the YAML has none, as a
            function of the constructor kwargs and ``n_envs``.
    """

    cls: type[BaseAlgorithm]
    policy: type
    keys: tuple[str, ...]
    schedules: tuple[str, ...]
    default_eval_freq: Callable[[dict[str, Any], int], int]

    @property
    def policy_path(self) -> str:
        """The policy's dotted import path (what RL Zoo's ``policy`` entry names)."""
        return f"{self.policy.__module__}.{self.policy.__qualname__}"


ALGOS: dict[str, AlgoSpec] = {
    "ppo": AlgoSpec(
        PPO,
        GainTransformerPolicy,
        (
            "learning_rate",
            "n_steps",
            "batch_size",
            "n_epochs",
            "gamma",
            "gae_lambda",
            "clip_range",
            "clip_range_vf",
            "normalize_advantage",
            "ent_coef",
            "vf_coef",
            "max_grad_norm",
            "target_kl",
        ),
        ("learning_rate", "clip_range"),
        lambda kw, n_envs: 4 * kw.get("n_steps", 2048) * n_envs,
    ),
    "sac": AlgoSpec(
        SAC,
        GainTransformerSACPolicy,
        (
            "learning_rate",
            "buffer_size",
            "learning_starts",
            "batch_size",
            "tau",
            "gamma",
            "train_freq",
            "gradient_steps",
            "n_steps",
            "ent_coef",
            "target_update_interval",
            "target_entropy",
            "optimize_memory_usage",
        ),
        ("learning_rate",),
        lambda kw, n_envs: 10_000,
    ),
}


def get_algo(algo: str) -> AlgoSpec:
    """``ALGOS[algo]``, or a ValueError naming the choices."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r} (choices: {sorted(ALGOS)})")
    return ALGOS[algo]


def make_model(
    algo: str,
    venv: Any,
    kw: dict[str, Any],
    seed: int,
    init_model: GainTransformer | None = None,
    verbose: int = 0,
) -> BaseAlgorithm:
    """``PPO(GainTransformerPolicy, ...)`` or ``SAC(GainTransformerSACPolicy, ...)``.

    The actor is optionally started from a model (an export, e.g. the imitation regulator).

    Args:
        algo: ``"ppo"`` or ``"sac"``.
        venv: The training env.
        kw: :func:`training.rl.hyperparams.algo_kwargs` (its ``policy_kwargs["model"]`` must
            match ``init_model.cfg``).
        seed: SB3 / torch seed.
        init_model: Weights and normalisation buffers to copy into the actor.
        verbose: SB3 verbosity.

    Returns:
        The algorithm.

    Raises:
        ValueError: If ``init_model``'s architecture is not the policy's.
    """
    spec = get_algo(algo)
    model = spec.cls(spec.policy, venv, seed=seed, device="cpu", verbose=verbose, **kw)
    if init_model is not None:
        actor = model.policy.gain_transformer
        if init_model.cfg != actor.cfg:
            raise ValueError(
                f"--init architecture {init_model.cfg} differs from the policy's {actor.cfg}"
            )
        actor.load_state_dict(init_model.state_dict())
    return model


def load_actor(path: str | os.PathLike[str], algo: str = "ppo") -> GainTransformer:
    """The actor of a saved SB3 model whose policy is one of :mod:`training.rl.policies`.

    The zip may come from ``quadgain-train-sb3`` (``<algo>_final.zip``, ``best/best_model.zip``,
    checkpoints) or from the stock RL Zoo trained on ``training/hyperparams/<algo>.yml``
    (``logs/<algo>/quadgain-Track-v0_1/quadgain-Track-v0.zip``).

    Args:
        path: The SB3 zip.
        algo: ``"ppo"`` or ``"sac"``: the algorithm that saved it.

    Returns:
        The :class:`~training.model.GainTransformer` (eval mode), ready for
        :func:`training.export.export`.

    Raises:
        ValueError: If the policy is not a GainTransformer policy (an RL Zoo ``MlpPolicy``
            run, say: its network cannot fly in Rust).
    """
    model = get_algo(algo).cls.load(path, device="cpu")
    actor = getattr(model.policy, "gain_transformer", None)
    if not isinstance(actor, GainTransformer):
        raise ValueError(
            f"{path}: the policy is {type(model.policy).__name__}, not a GainTransformer policy "
            f"({get_algo(algo).policy_path}): its network cannot be exported for Rust"
        )
    return actor.eval()
