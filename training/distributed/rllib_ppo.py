"""PPO on RLlib (Ray's RL library, new API stack) with the Table-2 GainTransformer as the actor.

The command line is ``quadgain-rllib-ppo`` (:mod:`training.cli.rllib_ppo`)::

    quadgain-rllib-ppo --out runs/rllib_ppo                       # local Ray, 2 env runners
    quadgain-rllib-ppo --out runs/rllib_ppo --ray auto --env-runners 16 --iterations 200
    target/release/quadgain fly --controller hybrid --regulator runs/rllib_ppo/regulator

The env is registered with ``ray.tune.register_env`` (:data:`ENV_NAME`, created by
:func:`make_env` from the quadgain Gymnasium id and ``env_kwargs``), and sampled by
``--env-runners`` remote EnvRunner actors. The policy is :class:`GainTransformerRLModule`, a
``TorchRLModule`` built by the same :func:`training.rl.policies.build_actor_critic` as the SB3
policy: the action distribution is a diagonal Gaussian whose mean **is**
``GainTransformer(obs)`` (already in ``(-1, 1)`` by its tanh) with a learned state-independent
log-std, and the critic is a separate MLP, so the trained actor exports with
:func:`training.export.export` and flies in Rust unchanged. RLlib's greedy action
(``forward_inference`` + the distribution's deterministic sample) is the Gaussian's mean, the
actor exactly.

Hyper-parameters come from the SB3 YAML (``training/hyperparams/ppo.yml``; ``--hyperparams
key:value`` overrides) mapped to RLlib's names: ``n_steps * n_envs`` -> ``train_batch_size``,
``batch_size`` -> ``minibatch_size``, ``n_epochs`` -> ``num_epochs``, ``gae_lambda`` -> ``lambda_``,
``clip_range`` -> ``clip_param``, ``ent_coef`` -> ``entropy_coeff``, ``vf_coef`` ->
``vf_loss_coeff``, ``max_grad_norm`` -> ``grad_clip``; ``learning_rate`` must be a constant.

Outputs under ``--out``: ``regulator/`` (the export), ``checkpoint/`` (RLlib's
``Algorithm.save_to_path``), ``progress.json`` (per iteration: env steps, mean episode return)
and ``config.json``.
"""

from __future__ import annotations

import json
import pathlib
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from training.distributed.shards import init_ray, require_ray
from training.export import export
from training.files import write_text_atomic
from training.model import GainTransformer, ModelConfig
from training.rl.hyperparams import env_kwargs_for
from training.rl.policies import build_actor_critic

ray = require_ray()

from ray.rllib.algorithms.ppo import PPOConfig  # noqa: E402
from ray.rllib.core import DEFAULT_MODULE_ID  # noqa: E402
from ray.rllib.core.columns import Columns  # noqa: E402
from ray.rllib.core.rl_module.apis import ValueFunctionAPI  # noqa: E402
from ray.rllib.core.rl_module.rl_module import RLModuleSpec  # noqa: E402
from ray.rllib.core.rl_module.torch import TorchRLModule  # noqa: E402
from ray.tune.registry import register_env  # noqa: E402

#: The name the env is registered under with ``ray.tune.register_env``.
ENV_NAME = "quadgain-rllib"


class SeedInfoAsUint64(gym.Wrapper):
    """``info["seed"]`` of ``reset`` as ``np.uint64`` instead of a Python int.

    The episode seed is a full u64; Gymnasium's ``SyncVectorEnv`` (which RLlib's EnvRunner
    uses) batches an int info into an ``int64`` array and overflows on a seed >= 2**63. A
    ``np.uint64`` gets a ``uint64`` array. Nothing else changes.
    """

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        """The wrapped env's reset, with the seed info as ``np.uint64``."""
        obs, info = self.env.reset(**kwargs)
        if "seed" in info:
            info = {**info, "seed": np.uint64(info["seed"])}
        return obs, info


def make_env(env_config: dict[str, Any]) -> Any:
    """The env creator given to ``register_env``: ``gymnasium.make(env_id, **env_kwargs)``.

    Args:
        env_config: ``{"env_id": ..., "env_kwargs": {...}}`` (RLlib's ``EnvContext``).
    """
    import gymnasium as gym
    import quadgain  # noqa: F401  (registers the ids)

    kwargs = dict(env_config.get("env_kwargs") or {})
    if isinstance(kwargs.get("wind_scale"), list):
        kwargs["wind_scale"] = tuple(kwargs["wind_scale"])
    return SeedInfoAsUint64(gym.make(env_config.get("env_id", "quadgain/Track-v0"), **kwargs))


register_env(ENV_NAME, make_env)


class GainTransformerRLModule(TorchRLModule, ValueFunctionAPI):
    """An RLModule whose action mean is exactly ``GainTransformer(obs)``.

    ``model_config`` keys (all optional; the SB3 policy's ``policy_kwargs``):

    | Key             | Type      | Default  | Description                                  |
    |-----------------|-----------|----------|----------------------------------------------|
    | model           | dict      | Table 2  | ``ModelConfig`` fields (window = the env's)  |
    | model_seed      | int       | 0        | seed of ``build_model`` (Xavier init)        |
    | head_init_scale | float     | 0.01     | head weight scale: alpha starts near 0       |
    | critic_arch     | list[int] | [64, 64] | hidden sizes of the critic MLP               |
    | log_std_init    | float     | -1.5     | initial log-std of the Gaussian (12 values)  |

    ``ACTION_DIST_INPUTS`` is ``[mean, log_std]`` for RLlib's default ``TorchDiagGaussian``.
    """

    def setup(self) -> None:
        """Build the actor-critic body, the critic's value head and the log-std."""
        mc = dict(self.model_config or {})
        cfg = ModelConfig(**(mc.get("model") or {}))
        shape = tuple(self.observation_space.shape)
        if shape != (cfg.window, cfg.features):
            raise ValueError(f"observation space {self.observation_space} does not match the model's "
                             f"(window={cfg.window}, features={cfg.features}) input")
        if tuple(self.action_space.shape) != (cfg.outputs,):
            raise ValueError(f"action space {self.action_space} does not match the model's {cfg.outputs} outputs")
        self.body = build_actor_critic(cfg, int(mc.get("model_seed", 0)), float(mc.get("head_init_scale", 0.01)),
                                       tuple(mc.get("critic_arch", (64, 64))), nn.Tanh)
        self.value_head = nn.Linear(self.body.latent_dim_vf, 1)
        self.log_std = nn.Parameter(torch.full((cfg.outputs,), float(mc.get("log_std_init", -1.5))))

    @property
    def gain_transformer(self) -> GainTransformer:
        """The actor: the Table-2 network that :func:`training.export.export` writes."""
        return self.body.policy_net

    def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        """Gaussian inputs ``[GainTransformer(obs), log_std]`` for every phase."""
        mean = self.body.forward_actor(batch[Columns.OBS].float())
        return {Columns.ACTION_DIST_INPUTS: torch.cat([mean, self.log_std.expand_as(mean)], dim=-1)}

    def compute_values(self, batch: dict[str, Any], embeddings: Any = None) -> torch.Tensor:
        """The critic's value estimates, shape ``(B,)``."""
        return self.value_head(self.body.forward_critic(batch[Columns.OBS].float())).squeeze(-1)


def rllib_config(
    hp: dict[str, Any], env_id: str, env_runners: int = 2, seed: int = 0, envs_per_runner: int | None = None,
) -> PPOConfig:
    """The ``PPOConfig`` of a hyper-parameter entry (:func:`training.rl.hyperparams.load_hyperparams`).

    Args:
        hp: The YAML entry with overrides.
        env_id: The quadgain Gymnasium id.
        env_runners: Remote EnvRunner actors (``num_env_runners``).
        seed: RLlib's seed (env runners and module init).
        envs_per_runner: Vectorised envs per runner (default: ``n_envs`` split over the runners).

    Returns:
        The config.
    """
    n_envs = int(hp.get("n_envs", 1))
    per_runner = envs_per_runner or max(1, n_envs // max(env_runners, 1))
    train_batch = int(hp.get("n_steps", 256)) * n_envs
    lr = hp.get("learning_rate", 3e-4)
    if isinstance(lr, str):
        raise ValueError(f"learning_rate {lr!r}: rllib_ppo.py takes a constant learning rate")
    policy_kwargs = dict(hp.get("policy_kwargs") or {})
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config={"env_id": env_id, "env_kwargs": env_kwargs_for(env_id, hp)})
        .framework("torch")
        .env_runners(num_env_runners=env_runners, num_envs_per_env_runner=per_runner,
                     num_cpus_per_env_runner=1, rollout_fragment_length="auto")
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=train_batch,
            minibatch_size=int(hp.get("batch_size", 256)),
            num_epochs=int(hp.get("n_epochs", 5)),
            gamma=float(hp.get("gamma", 0.98)),
            lambda_=float(hp.get("gae_lambda", 0.95)),
            lr=float(lr),
            clip_param=float(hp.get("clip_range", 0.2)),
            entropy_coeff=float(hp.get("ent_coef", 0.0)),
            vf_loss_coeff=float(hp.get("vf_coef", 0.5)),
            grad_clip=float(hp.get("max_grad_norm", 0.5)),
            use_kl_loss=False,
        )
        .rl_module(rl_module_spec=RLModuleSpec(module_class=GainTransformerRLModule, model_config=policy_kwargs))
        .debugging(seed=seed)
    )


def trained_module(algo: Any) -> GainTransformerRLModule:
    """A fresh :class:`GainTransformerRLModule` holding the learner's current weights."""
    env = make_env(algo.config.env_config)
    spec = RLModuleSpec(module_class=GainTransformerRLModule, observation_space=env.observation_space,
                        action_space=env.action_space, model_config=algo.config.rl_module_spec.model_config)
    env.close()
    module = spec.build()
    module.set_state(algo.learner_group.get_weights()[DEFAULT_MODULE_ID])
    return module.eval()


def train(
    out: pathlib.Path, env_id: str, hp: dict[str, Any], *, iterations: int, env_runners: int = 2, seed: int = 0,
    address: str | None = None,
) -> dict[str, Any]:
    """Train for ``iterations`` PPO iterations, export the actor; returns the run summary."""
    init_ray(address)
    out.mkdir(parents=True, exist_ok=True)
    config = rllib_config(hp, env_id, env_runners, seed)
    algo = config.build_algo()
    progress = []
    try:
        for i in range(iterations):
            result = algo.train()
            runners = result.get("env_runners", {})
            progress.append({
                "iteration": i + 1,
                "env_steps": int(result.get("num_env_steps_sampled_lifetime", runners.get("num_env_steps_sampled_lifetime", 0))),
                "episode_return_mean": runners.get("episode_return_mean"),
            })
        module = trained_module(algo)
        export(module.gain_transformer, out / "regulator")
        algo.save_to_path(str((out / "checkpoint").resolve()))
    finally:
        algo.stop()
    summary = {"env_id": env_id, "iterations": iterations, "env_runners": env_runners, "seed": seed,
               "hyperparams": hp, "progress": progress}
    write_text_atomic(out / "progress.json", json.dumps(progress, indent=2) + "\n")
    write_text_atomic(out / "config.json", json.dumps(summary, indent=2, default=str) + "\n")
    return summary
