"""Train the Table-2 regulator with stable-baselines3 PPO on the Rust batch (``QuadgainVecEnv``).

Usage::

    python training/train_sb3.py --out runs/ppo [--hyperparams-file training/hyperparams/ppo.yml]
        [--env quadgain/Track-v0] [--init DIR] [--seed 0] [--eval-seed 1000000]
        [--hyperparams n_timesteps:20000 n_envs:4 ...]

The policy's actor **is** :class:`training.model.GainTransformer`: the deterministic action
(the Gaussian's mean) is ``GainTransformer(obs)`` with nothing after it (its ``tanh`` already
bounds alpha to ``(-1, 1)``); the exploration noise is a learned, state-independent log-std,
and the critic is a separate small MLP on the flattened window, so value-loss gradients never
reach the regulator. The trained actor is exported with :func:`training.export.export` and flies
in Rust (``quadgain.load_regulator`` / ``quadgain fly --controller hybrid --regulator DIR``).

Hyper-parameters come from an RL-Zoo-style YAML keyed by env id (see
``training/hyperparams/ppo.yml``); ``--hyperparams key:value ...`` overrides entries (values
parsed as YAML), as RL Zoo's ``--hyperparams``.

Seeds: training env ``i`` is seeded ``seed + i`` (``i < n_envs``); the held-out evaluation env
``j`` is seeded ``eval_seed + j`` (``j < n_eval_episodes``) and is **reseeded before every
evaluation**, so each evaluation flies the same held-out episodes. The two ranges are checked
to be disjoint.

Outputs under ``--out``: ``checkpoints/`` (SB3 zips), ``best/`` (best eval model zip and its
export ``best/regulator``), ``regulator/`` (final export), ``logs/progress.csv`` (SB3 logger),
``train_monitor.monitor.csv`` / ``eval_monitor.monitor.csv`` (per-episode returns),
``evaluations.npz``, ``learning_curve.png``, ``heldout.json`` (RMSE ratio vs alpha = 0 on the
held-out seeds, regulator flown by the Rust forward pass) and ``config.json`` (everything used).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import pathlib
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
import yaml
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
)
from stable_baselines3.common.logger import configure
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecMonitor
from torch import nn

if __package__ in (None, ""):
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))

from training.export import export, load  # noqa: E402
from training.model import GainTransformer, ModelConfig, build_model  # noqa: E402

#: Default hyper-parameter file (RL-Zoo layout: ``{env_id: {n_envs, n_timesteps, ...}}``).
DEFAULT_HYPERPARAMS = pathlib.Path(__file__).resolve().parent / "hyperparams" / "ppo.yml"
#: Keys of a YAML entry that are not PPO constructor arguments.
_RUN_KEYS = (
    "n_envs",
    "n_timesteps",
    "policy",
    "policy_kwargs",
    "env_kwargs",
    "eval_env_kwargs",
    "eval_freq",
    "n_eval_episodes",
    "n_heldout_episodes",
    "checkpoint_freq",
)
#: PPO constructor arguments accepted from the YAML.
_PPO_KEYS = (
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
)


# --------------------------------------------------------------------------------------------
# Policy: the actor is the GainTransformer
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
        gt = build_model(cfg, seed=seed).train()
        with torch.no_grad():
            gt.head.weight.mul_(head_scale)
        self.mlp_extractor = TransformerActorMlpCritic(gt, critic_arch, self.activation_fn).to(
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
# Hyper-parameters (RL-Zoo-style YAML)
# --------------------------------------------------------------------------------------------
def parse_override(items: Sequence[str]) -> dict[str, Any]:
    """``["n_envs:4", "env_kwargs:{max_episode_steps: 64}"]`` -> dict (values parsed as YAML).

    Args:
        items: ``key:value`` strings.

    Returns:
        The overrides.

    Raises:
        ValueError: If an item has no ``:``.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition(":")
        if not sep or not key:
            raise ValueError(f"--hyperparams entries are key:value, got {item!r}")
        out[key.strip()] = yaml.safe_load(value)
    return out


def load_hyperparams(
    path: str | os.PathLike[str], env_id: str, overrides: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Read the entry for ``env_id`` of an RL-Zoo-style YAML and apply overrides.

    ``env_kwargs`` and ``policy_kwargs`` overrides are merged into the file's dicts.

    Args:
        path: The YAML file.
        env_id: Top-level key (a registered quadgain id).
        overrides: Entries replacing the file's.

    Returns:
        The merged entry.

    Raises:
        ValueError: If the id is missing, a key is unknown or ``policy`` is not ours.
    """
    doc = yaml.safe_load(pathlib.Path(path).read_text())
    if not isinstance(doc, dict) or env_id not in doc:
        raise ValueError(f"{path}: no entry for env id {env_id!r} (has {sorted(doc or {})})")
    hp = dict(doc[env_id])
    for key, value in (overrides or {}).items():
        if key in ("env_kwargs", "eval_env_kwargs", "policy_kwargs") and isinstance(value, dict):
            hp[key] = {**(hp.get(key) or {}), **value}
        else:
            hp[key] = value
    unknown = set(hp) - set(_RUN_KEYS) - set(_PPO_KEYS)
    if unknown:
        raise ValueError(f"{path}[{env_id}]: unknown keys {sorted(unknown)}")
    if hp.get("policy", "GainTransformerPolicy") != "GainTransformerPolicy":
        raise ValueError(f"policy must be GainTransformerPolicy, got {hp['policy']!r}")
    return hp


def _schedule(value: Any) -> float | Callable[[float], float]:
    """RL Zoo's ``lin_<x>`` linear schedule (from x to 0), or a constant."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return float(value)


def ppo_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    """The PPO constructor arguments of a hyper-parameter entry (schedules resolved).

    Args:
        hp: An entry of :func:`load_hyperparams`.

    Returns:
        Keyword arguments for ``PPO(...)`` besides policy, env, seed, device.
    """
    kw = {k: hp[k] for k in _PPO_KEYS if k in hp}
    for key in ("learning_rate", "clip_range"):
        if key in kw:
            kw[key] = _schedule(kw[key])
    kw["policy_kwargs"] = dict(hp.get("policy_kwargs") or {})
    return kw


def env_kwargs_for(env_id: str, hp: dict[str, Any]) -> dict[str, Any]:
    """``QuadgainVecEnv`` kwargs: the registered id's kwargs and step limit, then ``env_kwargs``.

    Args:
        env_id: A registered quadgain id.
        hp: The hyper-parameter entry.

    Returns:
        Keyword arguments (without ``num_envs`` / ``seed``).
    """
    import gymnasium as gym
    import quadgain  # noqa: F401  (registers the ids)

    spec = gym.spec(env_id)
    kw: dict[str, Any] = dict(spec.kwargs)
    kw["max_episode_steps"] = spec.max_episode_steps
    extra = dict(hp.get("env_kwargs") or {})
    if "scenarios" in extra or "scenario_json" in extra:
        kw.pop("scenario", None)
    kw.update(extra)
    if isinstance(kw.get("wind_scale"), list):
        kw["wind_scale"] = tuple(kw["wind_scale"])
    return kw


# --------------------------------------------------------------------------------------------
# Envs, callbacks, evaluation
# --------------------------------------------------------------------------------------------
def make_venv(env_kw: dict[str, Any], n: int, seed: int, monitor: str | None = None) -> VecMonitor:
    """A seeded ``QuadgainVecEnv`` (env ``i`` seeded ``seed + i``) in a ``VecMonitor``.

    Args:
        env_kw: Env keyword arguments.
        n: Number of envs.
        seed: Master seed of env 0.
        monitor: Optional ``VecMonitor`` CSV path.

    Returns:
        The wrapped env.
    """
    from quadgain.sb3 import QuadgainVecEnv

    return VecMonitor(
        QuadgainVecEnv(num_envs=n, seed=seed, num_threads=1, **env_kw), filename=monitor
    )


class HeldOutEvalCallback(EvalCallback):
    """``EvalCallback`` that reseeds the held-out env before each evaluation (same episodes)."""

    def __init__(self, eval_env: VecMonitor, eval_seed: int, **kwargs: Any) -> None:
        """Args are ``EvalCallback``'s plus ``eval_seed`` (master seed of eval env 0)."""
        super().__init__(eval_env, **kwargs)
        self.eval_seed = int(eval_seed)

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.eval_seed)
        return super()._on_step()


class ExportBestCallback(BaseCallback):
    """On a new best eval reward, export the actor to ``<dir>/regulator``."""

    def __init__(self, directory: pathlib.Path) -> None:
        """Args: directory: where ``regulator/`` is written."""
        super().__init__()
        self.directory = directory

    def _on_step(self) -> bool:
        export(self.model.policy.gain_transformer, self.directory / "regulator")
        return True


class TqdmCallback(BaseCallback):
    """A tqdm bar over environment steps (SB3's own bar needs ``rich``)."""

    def __init__(self, total: int) -> None:
        """Args: total: ``n_timesteps``."""
        super().__init__()
        self.total = total
        self.bar: Any = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, unit="step", dynamic_ncols=True, mininterval=2.0)

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


def heldout_flights(
    act: Callable[[np.ndarray], np.ndarray], env_kw: dict[str, Any], seeds: Sequence[int]
) -> dict[str, list[float]]:
    """Fly the first episode of each master seed with ``act`` and report per-episode metrics.

    Args:
        act: ``(N, W, 20) float32 -> (N, 12)`` (the Rust regulator, a policy, or zeros).
        env_kw: Env keyword arguments.
        seeds: One master seed per episode (consecutive, as ``QuadgainVecEnv`` seeds them).

    Returns:
        ``rmse_m`` (position RMSE over the flown steps), ``return`` (sum of rewards),
        ``steps``, ``crashed`` (0/1) and ``mean_abs_alpha`` (mean |alpha| as applied), one
        entry per seed.
    """
    from quadgain.sb3 import QuadgainVecEnv

    seeds = list(seeds)
    if seeds != list(range(seeds[0], seeds[0] + len(seeds))):
        raise ValueError("heldout_flights needs consecutive seeds")
    n = len(seeds)
    venv = QuadgainVecEnv(num_envs=n, seed=seeds[0], num_threads=1, **env_kw)
    obs = venv.reset()
    sq = np.zeros(n)
    ret = np.zeros(n)
    steps = np.zeros(n, dtype=int)
    crashed = np.zeros(n)
    abs_alpha = np.zeros(n)
    live = np.ones(n, dtype=bool)
    while live.any():
        venv.step_async(np.asarray(act(obs), dtype=np.float32))
        obs, rew, dones, infos = venv.step_wait()
        for i in np.flatnonzero(live):
            sq[i] += infos[i]["position_error_m"] ** 2
            ret[i] += float(rew[i])
            steps[i] += 1
            abs_alpha[i] += float(np.mean(np.abs(infos[i]["alpha"])))
            if dones[i]:
                live[i] = False
                crashed[i] = float(bool(infos[i]["crashed"]))
    return {
        "rmse_m": np.sqrt(sq / np.maximum(steps, 1)).tolist(),
        "return": ret.tolist(),
        "steps": steps.tolist(),
        "crashed": crashed.tolist(),
        "mean_abs_alpha": (abs_alpha / np.maximum(steps, 1)).tolist(),
    }


def rmse_summary(policy: dict[str, list[float]], zero: dict[str, list[float]]) -> dict[str, Any]:
    """Mean RMSE of both and their ratio (policy / alpha = 0), plus per-seed ratios.

    A crashed episode's RMSE covers only the steps flown before the crash, so the ratio is
    also given over the seeds where neither crashed (``rmse_ratio_no_crash``), and the crashes
    are counted.

    Args:
        policy: :func:`heldout_flights` of the learned regulator.
        zero: :func:`heldout_flights` of alpha = 0 on the same seeds.

    Returns:
        A JSON-able summary.
    """
    p, z = np.array(policy["rmse_m"]), np.array(zero["rmse_m"])
    ok = (np.array(policy["crashed"]) == 0) & (np.array(zero["crashed"]) == 0)
    return {
        "rmse_policy_m": float(p.mean()),
        "rmse_alpha0_m": float(z.mean()),
        "rmse_ratio": float(p.mean() / z.mean()),
        "rmse_ratio_no_crash": float(p[ok].mean() / z[ok].mean()) if ok.any() else float("nan"),
        "median_per_seed_ratio": float(np.median(p / z)),
        "per_seed_ratio": (p / z).tolist(),
        "mean_abs_alpha_policy": float(np.mean(policy["mean_abs_alpha"])),
        "return_policy": float(np.mean(policy["return"])),
        "return_alpha0": float(np.mean(zero["return"])),
        "crashes_policy": int(sum(policy["crashed"])),
        "crashes_alpha0": int(sum(zero["crashed"])),
    }


def plot_learning_curve(out: pathlib.Path, alpha0_return: float | None) -> pathlib.Path:
    """``learning_curve.png``: held-out eval return (mean +- std) and training episode returns.

    Args:
        out: The run folder (reads ``evaluations.npz`` and ``train_monitor.monitor.csv``).
        alpha0_return: Mean held-out return of alpha = 0 (a reference line), if known.

    Returns:
        The PNG path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    mon = out / "train_monitor.monitor.csv"
    if mon.exists():
        data = np.genfromtxt(mon, delimiter=",", skip_header=2)
        data = data.reshape(-1, 3) if data.size else np.zeros((0, 3))
        if len(data):
            lengths = data[:, 1]
            # episodes end in wall-clock order; their cumulative length approximates the step count
            x = np.cumsum(lengths)
            ax.plot(
                x, data[:, 0], ".", alpha=0.25, ms=3, color="tab:gray", label="training episodes"
            )
    ev = out / "evaluations.npz"
    if ev.exists():
        d = np.load(ev)
        t, r = d["timesteps"], d["results"]
        if len(t):
            m, s = r.mean(axis=1), r.std(axis=1)
            ax.plot(
                t, m, "o-", color="tab:blue", label=f"held-out eval (mean of {r.shape[1]} episodes)"
            )
            ax.fill_between(
                t, m - s, m + s, color="tab:blue", alpha=0.2, label="held-out eval +- 1 std"
            )
    if alpha0_return is not None:
        ax.axhline(
            alpha0_return, color="tab:red", ls="--", label="alpha = 0 (fixed gains), held-out"
        )
    ax.set_xlabel("environment steps (1 step = 50 ms of flight)")
    ax.set_ylabel("episode return (sum of per-step rewards, <= 1 each)")
    ax.set_title("PPO with the Table-2 GainTransformer as actor")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    path = out / "learning_curve.png"
    fig.savefig(path)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------------
def make_ppo(
    venv: Any,
    kw: dict[str, Any],
    seed: int,
    init_model: GainTransformer | None = None,
    verbose: int = 0,
) -> PPO:
    """``PPO(GainTransformerPolicy, venv, ...)``, the actor optionally started from a model.

    Args:
        venv: The training env.
        kw: :func:`ppo_kwargs` (its ``policy_kwargs["model"]`` must match ``init_model.cfg``).
        seed: SB3 / torch seed.
        init_model: Weights and normalisation buffers to copy into the actor.
        verbose: SB3 verbosity.

    Returns:
        The algorithm.

    Raises:
        ValueError: If ``init_model``'s architecture is not the policy's.
    """
    model = PPO(GainTransformerPolicy, venv, seed=seed, device="cpu", verbose=verbose, **kw)
    if init_model is not None:
        if init_model.cfg != model.policy.gain_transformer.cfg:
            raise ValueError(
                f"--init architecture {init_model.cfg} differs from the policy's "
                f"{model.policy.gain_transformer.cfg}"
            )
        model.policy.gain_transformer.load_state_dict(init_model.state_dict())
    return model


def train(
    out: pathlib.Path,
    env_id: str,
    hp: dict[str, Any],
    seed: int = 0,
    eval_seed: int = 1_000_000,
    init: str | None = None,
    progress: bool = True,
    verbose: int = 0,
) -> dict[str, Any]:
    """Train PPO, evaluate on held-out seeds, export, plot; returns the run summary.

    Args:
        out: Run folder (created).
        env_id: The YAML entry / registered id.
        hp: The hyper-parameter entry.
        seed: Training seed (torch, SB3, env ``i`` = ``seed + i``).
        eval_seed: Master seed of held-out eval env 0.
        init: Optional export folder / stem whose GainTransformer weights start the actor.
        progress: Show a tqdm bar.
        verbose: SB3 verbosity.

    Returns:
        The summary also written to ``out/heldout.json``.

    Raises:
        ValueError: If the seed ranges overlap or ``--init`` does not match the architecture.
    """
    torch.set_num_threads(1)
    out.mkdir(parents=True, exist_ok=True)
    n_envs = int(hp.get("n_envs", 8))
    n_timesteps = int(float(hp["n_timesteps"]))
    n_eval = int(hp.get("n_eval_episodes", 8))
    n_heldout = max(int(hp.get("n_heldout_episodes", 32)), n_eval)
    if not (seed + n_envs <= eval_seed or eval_seed + n_heldout <= seed):
        raise ValueError(
            f"training seeds [{seed}, {seed + n_envs}) overlap held-out seeds "
            f"[{eval_seed}, {eval_seed + n_heldout})"
        )
    env_kw = env_kwargs_for(env_id, hp)
    kw = ppo_kwargs(hp)
    init_model = None if init is None else load(init)
    if init_model is not None:
        kw["policy_kwargs"]["model"] = dataclasses.asdict(init_model.cfg)
    env_kw.setdefault("window", ModelConfig(**kw["policy_kwargs"].get("model", {})).window)

    # the held-out env: the training env's kwargs, then eval_env_kwargs (e.g. the validation
    # split of the training distribution, so that evaluation also holds out the paths)
    eval_kw = {**env_kw, **dict(hp.get("eval_env_kwargs") or {})}
    venv = make_venv(env_kw, n_envs, seed, str(out / "train_monitor"))
    eval_env = make_venv(eval_kw, n_eval, eval_seed, str(out / "eval_monitor"))
    model = make_ppo(venv, kw, seed, init_model, verbose)
    fmt = ["csv"]
    try:
        import tensorboard  # noqa: F401

        fmt.append("tensorboard")
    except ImportError:
        pass
    model.set_logger(configure(str(out / "logs"), fmt))

    eval_freq = max(int(hp.get("eval_freq", 4 * kw.get("n_steps", 2048) * n_envs)) // n_envs, 1)
    ckpt_freq = max(int(hp.get("checkpoint_freq", eval_freq * n_envs)) // n_envs, 1)
    (out / "best").mkdir(exist_ok=True)
    callbacks: list[BaseCallback] = [
        HeldOutEvalCallback(
            eval_env,
            eval_seed,
            n_eval_episodes=n_eval,
            eval_freq=eval_freq,
            log_path=str(out),
            best_model_save_path=str(out / "best"),
            deterministic=True,
            verbose=verbose,
            callback_on_new_best=ExportBestCallback(out / "best"),
        ),
        CheckpointCallback(
            save_freq=ckpt_freq, save_path=str(out / "checkpoints"), name_prefix="ppo"
        ),
    ]
    if progress:
        callbacks.append(TqdmCallback(n_timesteps))
    config = {
        "env_id": env_id,
        "env_kwargs": env_kw,
        "eval_env_kwargs": eval_kw,
        "hyperparams": hp,
        "seed": seed,
        "train_seeds": [seed, seed + n_envs],
        "eval_seeds": [eval_seed, eval_seed + n_eval],
        "heldout_seeds": [eval_seed, eval_seed + n_heldout],
        "init": init,
        "torch": torch.__version__,
        "argv": sys.argv,
    }
    (out / "config.json").write_text(json.dumps(config, indent=2, default=str) + "\n")

    t0 = time.perf_counter()
    try:
        model.learn(total_timesteps=n_timesteps, callback=CallbackList(callbacks))
    finally:
        venv.close()
        eval_env.close()
        model.logger.close()
    wall = time.perf_counter() - t0
    model.save(out / "ppo_final")
    export(model.policy.gain_transformer, out / "regulator")

    summary = {
        "steps": model.num_timesteps,
        "wall_s": wall,
        "steps_per_s": model.num_timesteps / wall,
    }
    return heldout_report(out, eval_kw, eval_seed, n_eval, n_heldout, summary)


def heldout_report(
    out: pathlib.Path,
    env_kw: dict[str, Any],
    eval_seed: int,
    n_eval: int,
    n_heldout: int,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Fly ``out/regulator`` (Rust forward pass) and alpha = 0 on the held-out seeds; plot.

    Writes ``out/heldout.json`` and ``out/learning_curve.png``.

    Args:
        out: The run folder.
        env_kw: Env keyword arguments of the run.
        eval_seed: First held-out master seed.
        n_eval: Episodes per ``EvalCallback`` evaluation (seeds ``eval_seed + j``,
            ``j < n_eval``); the curve's alpha = 0 reference line is their mean return.
        n_heldout: Held-out episodes flown here (seeds ``eval_seed + j``, ``j < n_heldout``).
        extra: Entries put first in the summary (steps, wall time).

    Returns:
        The summary.
    """
    from quadgain import load_regulator

    regulator = load_regulator(out / "regulator" / "model.json")
    seeds = list(range(eval_seed, eval_seed + n_heldout))
    flights = heldout_flights(regulator, env_kw, seeds)
    zero = heldout_flights(lambda o: np.zeros((o.shape[0], 12), dtype=np.float32), env_kw, seeds)
    summary = {
        **(extra or {}),
        "heldout_seeds": [seeds[0], seeds[-1] + 1],
        **rmse_summary(flights, zero),
        "return_alpha0_eval_seeds": float(np.mean(zero["return"][:n_eval])),
        "flights_policy": flights,
        "flights_alpha0": zero,
    }
    (out / "heldout.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot_learning_curve(out, summary["return_alpha0_eval_seeds"])
    return summary


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point.

    Args:
        argv: Arguments (``sys.argv[1:]`` if ``None``).

    Returns:
        Process exit code.
    """
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="run folder")
    parser.add_argument("--env", default="quadgain/Track-v0", help="env id = YAML entry")
    parser.add_argument(
        "--hyperparams-file", "-f", default=str(DEFAULT_HYPERPARAMS), help="RL-Zoo-style YAML"
    )
    parser.add_argument(
        "--hyperparams",
        "-params",
        nargs="*",
        default=[],
        metavar="KEY:VALUE",
        help="override YAML entries, values parsed as YAML (e.g. n_timesteps:20000)",
    )
    parser.add_argument("--seed", type=int, default=0, help="training seed (env i = seed + i)")
    parser.add_argument(
        "--eval-seed", type=int, default=1_000_000, help="held-out master seed of eval env 0"
    )
    parser.add_argument(
        "--init", metavar="DIR", help="start the actor from an export (training/export.py)"
    )
    parser.add_argument(
        "--heldout-only",
        action="store_true",
        help="do not train: re-fly --out's regulator/ and alpha = 0 on its held-out seeds "
        "(from its config.json), rewrite heldout.json and learning_curve.png",
    )
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    parser.add_argument("--verbose", type=int, default=0, help="SB3 verbosity")
    args = parser.parse_args(argv)
    if args.heldout_only:
        out = pathlib.Path(args.out)
        cfg = json.loads((out / "config.json").read_text())
        env_kw = dict(cfg.get("eval_env_kwargs") or cfg["env_kwargs"])
        if isinstance(env_kw.get("wind_scale"), list):
            env_kw["wind_scale"] = tuple(env_kw["wind_scale"])
        old = (
            json.loads((out / "heldout.json").read_text())
            if (out / "heldout.json").exists()
            else {}
        )
        extra = {k: old[k] for k in ("steps", "wall_s", "steps_per_s") if k in old}
        lo, hi = cfg["eval_seeds"]
        n_heldout = max(int(cfg["hyperparams"].get("n_heldout_episodes", 32)), hi - lo)
        summary = heldout_report(out, env_kw, lo, hi - lo, n_heldout, extra)
    else:
        hp = load_hyperparams(args.hyperparams_file, args.env, parse_override(args.hyperparams))
        summary = train(
            pathlib.Path(args.out),
            args.env,
            hp,
            seed=args.seed,
            eval_seed=args.eval_seed,
            init=args.init,
            progress=not args.no_progress,
            verbose=args.verbose,
        )
    keys = (
        "steps",
        "wall_s",
        "steps_per_s",
        "heldout_seeds",
        "rmse_policy_m",
        "rmse_alpha0_m",
        "rmse_ratio",
        "rmse_ratio_no_crash",
        "median_per_seed_ratio",
        "mean_abs_alpha_policy",
        "crashes_policy",
        "crashes_alpha0",
    )
    print(json.dumps({k: summary[k] for k in keys if k in summary}, indent=2))
    return 0 if all(math.isfinite(summary[k]) for k in ("rmse_policy_m", "rmse_alpha0_m")) else 1


if __name__ == "__main__":
    raise SystemExit(main())
