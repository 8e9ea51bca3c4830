"""Train the Table-2 regulator with stable-baselines3 PPO or SAC on the Rust ``QuadgainVecEnv``.

Usage::

    python training/train_sb3.py --out runs/ppo [--algo ppo|sac]
        [--hyperparams-file training/hyperparams/<algo>.yml] [--env quadgain/Track-v0]
        [--init DIR] [--seed 0] [--eval-seed 1000000] [--hyperparams n_timesteps:20000 ...]

Either way the policy's actor **is** :class:`training.model.GainTransformer`
(``training/sb3_policies.py``):

* ``--algo ppo`` (default): the deterministic action (the Gaussian's mean) is
  ``GainTransformer(obs)`` with nothing after it (its ``tanh`` already bounds alpha to
  ``(-1, 1)``); the exploration noise is a learned, state-independent log-std, and the critic is
  a separate small MLP on the flattened window, so value-loss gradients never reach the
  regulator.
* ``--algo sac``: SB3's tanh-squashed Gaussian whose mean is the transformer's pre-tanh head
  output, so the deterministic action ``tanh(mean)`` is ``GainTransformer(obs)``; a linear
  log-std head on the transformer's last token; two Q-network MLPs with their own optimizer.

The trained actor is exported with :func:`training.export.export` and flies in Rust
(``quadgain.load_regulator`` / ``quadgain fly --controller hybrid --regulator DIR``).

Hyper-parameters come from an RL-Zoo-style YAML keyed by env id (default
``training/hyperparams/<algo>.yml``); ``--hyperparams key:value ...`` overrides entries (values
parsed as YAML), as RL Zoo's ``--hyperparams``.

Seeds: training env ``i`` is seeded ``seed + i`` (``i < n_envs``); the held-out evaluation env
``j`` is seeded ``eval_seed + j`` (``j < n_eval_episodes``) and is **reseeded before every
evaluation**, so each evaluation flies the same held-out episodes. The two ranges are checked
to be disjoint.

Outputs under ``--out``: ``checkpoints/`` (SB3 zips ``<algo>_<steps>_steps.zip``), ``best/``
(best eval model zip and its export ``best/regulator``), ``regulator/`` (final export),
``<algo>_final.zip``, ``logs/progress.csv`` (SB3 logger), ``train_monitor.monitor.csv`` /
``eval_monitor.monitor.csv`` (per-episode returns), ``evaluations.npz``,
``learning_curve.png``, ``heldout.json`` (RMSE ratio vs alpha = 0 on the held-out seeds,
regulator flown by the Rust forward pass; ``training/sb3_heldout.py``) and ``config.json``
(everything used).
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

import torch
import yaml
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
)
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecMonitor

if __package__ in (None, ""):
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))

from training.export import export, load  # noqa: E402
from training.files import write_text_atomic  # noqa: E402
from training.model import GainTransformer, ModelConfig  # noqa: E402
from training.sb3_heldout import (  # noqa: E402,F401  (re-exported: the PPO API before the split)
    heldout_flights,
    heldout_report,
    plot_learning_curve,
    rmse_summary,
)
from training.sb3_policies import (  # noqa: E402,F401  (re-exported, and pickled by SB3 zips)
    GainTransformerActor,
    GainTransformerPolicy,
    GainTransformerSACPolicy,
    TransformerActorMlpCritic,
    WindowExtractor,
    build_actor_critic,
)

#: Hyper-parameter folder (RL-Zoo layout: ``<algo>.yml``, ``{env_id: {n_envs, n_timesteps, ...}}``).
HYPERPARAMS_DIR = pathlib.Path(__file__).resolve().parent / "hyperparams"
#: Default PPO hyper-parameter file.
DEFAULT_HYPERPARAMS = HYPERPARAMS_DIR / "ppo.yml"
#: Default SAC hyper-parameter file.
DEFAULT_SAC_HYPERPARAMS = HYPERPARAMS_DIR / "sac.yml"
#: Keys of a YAML entry that are not algorithm constructor arguments.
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


@dataclasses.dataclass(frozen=True)
class AlgoSpec:
    """What differs between the algorithms: class, policy, accepted YAML keys, defaults.

    Attributes:
        cls: The SB3 algorithm.
        policy: The policy class (its name is the YAML's ``policy``).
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
#: PPO constructor arguments accepted from the YAML (kept for callers of the PPO-only API).
_PPO_KEYS = ALGOS["ppo"].keys


def _algo(algo: str) -> AlgoSpec:
    """``ALGOS[algo]``, or a ValueError naming the choices."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r} (choices: {sorted(ALGOS)})")
    return ALGOS[algo]


def default_hyperparams(algo: str) -> pathlib.Path:
    """``training/hyperparams/<algo>.yml``."""
    _algo(algo)
    return HYPERPARAMS_DIR / f"{algo}.yml"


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
    path: str | os.PathLike[str],
    env_id: str,
    overrides: dict[str, Any] | None = None,
    algo: str = "ppo",
) -> dict[str, Any]:
    """Read the entry for ``env_id`` of an RL-Zoo-style YAML and apply overrides.

    ``env_kwargs`` and ``policy_kwargs`` overrides are merged into the file's dicts.

    Args:
        path: The YAML file.
        env_id: Top-level key (a registered quadgain id).
        overrides: Entries replacing the file's.
        algo: ``"ppo"`` or ``"sac"``: which constructor keys and policy name are accepted.

    Returns:
        The merged entry.

    Raises:
        ValueError: If the id is missing, a key is unknown or ``policy`` is not the
            algorithm's (naming the file, the id and the key).
    """
    spec = _algo(algo)
    doc = yaml.safe_load(pathlib.Path(path).read_text())
    if not isinstance(doc, dict) or env_id not in doc:
        raise ValueError(f"{path}: no entry for env id {env_id!r} (has {sorted(doc or {})})")
    hp = dict(doc[env_id])
    for key, value in (overrides or {}).items():
        if key in ("env_kwargs", "eval_env_kwargs", "policy_kwargs") and isinstance(value, dict):
            hp[key] = {**(hp.get(key) or {}), **value}
        else:
            hp[key] = value
    unknown = set(hp) - set(_RUN_KEYS) - set(spec.keys)
    if unknown:
        raise ValueError(f"{path}[{env_id}]: unknown keys {sorted(unknown)} for {algo}")
    name = spec.policy.__name__
    if hp.get("policy", name) != name:
        raise ValueError(
            f"{path}[{env_id}]: policy must be {name} for {algo}, got {hp['policy']!r}"
        )
    return hp


def _schedule(value: Any) -> float | Callable[[float], float]:
    """RL Zoo's ``lin_<x>`` linear schedule (from x to 0), or a constant."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return float(value)


def algo_kwargs(hp: dict[str, Any], algo: str = "ppo") -> dict[str, Any]:
    """The constructor arguments of a hyper-parameter entry (schedules resolved).

    ``train_freq`` given as a YAML list (RL Zoo's ``[1, "episode"]``) becomes SB3's tuple.

    Args:
        hp: An entry of :func:`load_hyperparams`.
        algo: ``"ppo"`` or ``"sac"``.

    Returns:
        Keyword arguments for ``PPO(...)`` / ``SAC(...)`` besides policy, env, seed, device.
    """
    spec = _algo(algo)
    kw = {k: hp[k] for k in spec.keys if k in hp}
    for key in spec.schedules:
        if key in kw:
            kw[key] = _schedule(kw[key])
    if isinstance(kw.get("train_freq"), list):
        kw["train_freq"] = tuple(kw["train_freq"])
    for key in ("buffer_size", "learning_starts"):
        if key in kw:
            kw[key] = int(float(kw[key]))
    kw["policy_kwargs"] = dict(hp.get("policy_kwargs") or {})
    return kw


def ppo_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    """``algo_kwargs(hp, "ppo")``."""
    return algo_kwargs(hp, "ppo")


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
    if "scenarios" in extra or "scenario_json" in extra or "distribution" in extra:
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


# --------------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------------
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
        kw: :func:`algo_kwargs` (its ``policy_kwargs["model"]`` must match ``init_model.cfg``).
        seed: SB3 / torch seed.
        init_model: Weights and normalisation buffers to copy into the actor.
        verbose: SB3 verbosity.

    Returns:
        The algorithm.

    Raises:
        ValueError: If ``init_model``'s architecture is not the policy's.
    """
    spec = _algo(algo)
    model = spec.cls(spec.policy, venv, seed=seed, device="cpu", verbose=verbose, **kw)
    if init_model is not None:
        actor = model.policy.gain_transformer
        if init_model.cfg != actor.cfg:
            raise ValueError(
                f"--init architecture {init_model.cfg} differs from the policy's {actor.cfg}"
            )
        actor.load_state_dict(init_model.state_dict())
    return model


def make_ppo(
    venv: Any,
    kw: dict[str, Any],
    seed: int,
    init_model: GainTransformer | None = None,
    verbose: int = 0,
) -> PPO:
    """``make_model("ppo", ...)`` (see :func:`make_model`)."""
    return make_model("ppo", venv, kw, seed, init_model, verbose)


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
        hp: The hyper-parameter entry.
        seed: Training seed (torch, SB3, env ``i`` = ``seed + i``).
        eval_seed: Master seed of held-out eval env 0.
        init: Optional export folder / stem whose GainTransformer weights start the actor.
        progress: Show a tqdm bar.
        verbose: SB3 verbosity.
        algo: ``"ppo"`` or ``"sac"`` (``hp`` must be a :func:`load_hyperparams` entry for it).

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

    default_eval = _algo(algo).default_eval_freq(kw, n_envs)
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
        "--algo",
        choices=sorted(ALGOS),
        default="ppo",
        help="stable-baselines3 algorithm (default ppo); ignored with --heldout-only, which "
        "reads the run's config.json",
    )
    parser.add_argument(
        "--hyperparams-file",
        "-f",
        default=None,
        help="RL-Zoo-style YAML (default training/hyperparams/<algo>.yml)",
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
        summary = heldout_report(
            out, env_kw, lo, hi - lo, n_heldout, extra, str(cfg.get("algo", "ppo"))
        )
    else:
        hp_file = args.hyperparams_file or default_hyperparams(args.algo)
        hp = load_hyperparams(hp_file, args.env, parse_override(args.hyperparams), args.algo)
        summary = train(
            pathlib.Path(args.out),
            args.env,
            hp,
            seed=args.seed,
            eval_seed=args.eval_seed,
            init=args.init,
            progress=not args.no_progress,
            verbose=args.verbose,
            algo=args.algo,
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
