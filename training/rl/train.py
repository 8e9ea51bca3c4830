"""Train the Table-2 regulator with stable-baselines3 PPO or SAC on the Rust ``QuadgainVecEnv``.

The policy's actor **is** :class:`training.model.GainTransformer` (:mod:`training.rl.policies`):

* PPO: the deterministic action (the Gaussian's mean) is ``GainTransformer(obs)`` with nothing
  after it (its ``tanh`` already bounds alpha to ``(-1, 1)``); the exploration noise is a
  learned, state-independent log-std, and the critic is a separate small MLP on the flattened
  window, so value-loss gradients never reach the regulator.
* SAC: SB3's tanh-squashed Gaussian whose mean is the transformer's pre-tanh head output, so
  the deterministic action ``tanh(mean)`` is ``GainTransformer(obs)``; a linear log-std head on
  the transformer's last token; two Q-network MLPs with their own optimizer.

The trained actor is exported with :func:`training.export.export` and flies in Rust
(``quadgain.load_regulator`` / ``quadgain fly --controller hybrid --regulator DIR``).

Seeds: training env ``i`` is seeded ``seed + i`` (``i < n_envs``); the held-out evaluation env
``j`` is seeded ``eval_seed + j`` (``j < n_eval_episodes``) and is **reseeded before every
evaluation**, so each evaluation flies the same held-out episodes. The two ranges are checked
to be disjoint.

Outputs under ``out``: ``checkpoints/`` (SB3 zips ``<algo>_<steps>_steps.zip``), ``best/``
(best eval model zip and its export ``best/regulator``), ``regulator/`` (final export),
``<algo>_final.zip``, ``logs/progress.csv`` (SB3 logger), ``train_monitor.monitor.csv`` /
``eval_monitor.monitor.csv`` (per-episode returns), ``evaluations.npz``,
``learning_curve.png``, ``heldout.json`` (RMSE ratio vs alpha = 0 on the held-out seeds,
regulator flown by the Rust forward pass; :mod:`training.rl.heldout`) and ``config.json``
(everything used).
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys
import time
from typing import Any

import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecMonitor

from training.export import export, load
from training.files import write_text_atomic
from training.model import ModelConfig
from training.rl.algos import get_algo, make_model
from training.rl.callbacks import ExportBestCallback, HeldOutEvalCallback, TqdmCallback
from training.rl.heldout import heldout_report
from training.rl.hyperparams import algo_kwargs, env_kwargs_for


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


def train(
    out: pathlib.Path,
    env_id: str,
    hp: dict[str, Any],
    seed: int = 0,
    eval_seed: int = 1_000_000,
    init: str | None = None,
    progress: bool = True,
    verbose: int = 0,
    algo: str = "ppo",
) -> dict[str, Any]:
    """Train PPO or SAC, evaluate on held-out seeds, export, plot; returns the run summary.

    Args:
        out: Run folder (created).
        env_id: The YAML entry / registered id.
        hp: The hyper-parameter entry (:func:`training.rl.hyperparams.load_hyperparams`).
        seed: Training seed (torch, SB3, env ``i`` = ``seed + i``).
        eval_seed: Master seed of held-out eval env 0.
        init: Optional export folder / stem whose GainTransformer weights start the actor.
        progress: Show a tqdm bar.
        verbose: SB3 verbosity.
        algo: ``"ppo"`` or ``"sac"`` (``hp`` must be an entry loaded for it).

    Returns:
        The summary also written to ``out/heldout.json``.

    Raises:
        ValueError: If the seed ranges overlap or ``init`` does not match the architecture.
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
    kw = algo_kwargs(hp, algo)
    init_model = None if init is None else load(init)
    if init_model is not None:
        kw["policy_kwargs"]["model"] = dataclasses.asdict(init_model.cfg)
    env_kw.setdefault("window", ModelConfig(**kw["policy_kwargs"].get("model", {})).window)

    # the held-out env: the training env's kwargs, then eval_env_kwargs (e.g. the validation
    # split of the training distribution, so that evaluation also holds out the paths)
    eval_kw = {**env_kw, **dict(hp.get("eval_env_kwargs") or {})}
    venv = make_venv(env_kw, n_envs, seed, str(out / "train_monitor"))
    eval_env = make_venv(eval_kw, n_eval, eval_seed, str(out / "eval_monitor"))
    model = make_model(algo, venv, kw, seed, init_model, verbose)
    fmt = ["csv"]
    try:
        import tensorboard  # noqa: F401

        fmt.append("tensorboard")
    except ImportError:
        pass
    model.set_logger(configure(str(out / "logs"), fmt))

    default_eval = get_algo(algo).default_eval_freq(kw, n_envs)
    eval_freq = max(int(hp.get("eval_freq", default_eval)) // n_envs, 1)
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
            save_freq=ckpt_freq, save_path=str(out / "checkpoints"), name_prefix=algo
        ),
    ]
    if progress:
        callbacks.append(TqdmCallback(n_timesteps))
    config = {
        "algo": algo,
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
    write_text_atomic(out / "config.json", json.dumps(config, indent=2, default=str) + "\n")

    t0 = time.perf_counter()
    try:
        model.learn(total_timesteps=n_timesteps, callback=CallbackList(callbacks))
    finally:
        venv.close()
        eval_env.close()
        model.logger.close()
    wall = time.perf_counter() - t0
    model.save(out / f"{algo}_final")
    export(model.policy.gain_transformer, out / "regulator")

    summary = {
        "steps": model.num_timesteps,
        "wall_s": wall,
        "steps_per_s": model.num_timesteps / wall,
    }
    return heldout_report(out, eval_kw, eval_seed, n_eval, n_heldout, summary, algo)
