r"""Hyper-parameter files in RL Zoo's layout, read by ``quadgain-train-sb3`` and the stock Zoo.

A file (``training/hyperparams/<algo>.yml``) has one entry per env id holding only what RL Zoo
(rl-baselines3-zoo) reads itself: the SB3 constructor arguments beside ``n_envs``,
``n_timesteps``, ``policy`` (the policy's dotted import path) and ``policy_kwargs`` /
``env_kwargs`` (YAML mappings; never ``eval``'d here). So the stock Zoo trains from it as it is::

    python -m rl_zoo3.train --algo ppo --env quadgain/Track-v0 --gym-packages quadgain \
        -conf training/hyperparams/ppo.yml

What only ``quadgain-train-sb3`` does (its held-out evaluation and checkpoints:
:data:`TRAIN_SB3_KEYS`) sits under the top-level ``train_sb3:`` section, keyed by env id, which
the Zoo never reads. :func:`load_hyperparams` merges the two and applies ``key:value``
overrides (:func:`parse_override`, values parsed as YAML, as RL Zoo's ``--hyperparams``).
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Callable, Sequence
from typing import Any

import yaml

from training.rl.algos import get_algo

#: Hyper-parameter folder (RL Zoo's layout: ``<algo>.yml``, ``{env_id: {n_envs, n_timesteps, ...}}``).
HYPERPARAMS_DIR = pathlib.Path(__file__).resolve().parents[1] / "hyperparams"
#: Default PPO hyper-parameter file.
DEFAULT_HYPERPARAMS = HYPERPARAMS_DIR / "ppo.yml"
#: Default SAC hyper-parameter file.
DEFAULT_SAC_HYPERPARAMS = HYPERPARAMS_DIR / "sac.yml"
#: Keys of an env id's entry that RL Zoo reads beside the constructor arguments.
ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "policy_kwargs", "env_kwargs")
#: Keys only ``quadgain-train-sb3`` reads (in the file's ``train_sb3`` section, or overrides).
TRAIN_SB3_KEYS = (
    "eval_env_kwargs",
    "eval_freq",
    "n_eval_episodes",
    "n_heldout_episodes",
    "checkpoint_freq",
)
#: The top-level section of :data:`TRAIN_SB3_KEYS` entries.
TRAIN_SB3_SECTION = "train_sb3"
#: Keys whose dict overrides are merged into the file's dict instead of replacing it.
_MERGED_KEYS = ("env_kwargs", "eval_env_kwargs", "policy_kwargs")


def default_hyperparams(algo: str) -> pathlib.Path:
    """``training/hyperparams/<algo>.yml``."""
    get_algo(algo)
    return HYPERPARAMS_DIR / f"{algo}.yml"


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
    """Read the entry for ``env_id`` (and its ``train_sb3`` section) and apply overrides.

    ``env_kwargs``, ``eval_env_kwargs`` and ``policy_kwargs`` overrides are merged into the
    file's dicts.

    Args:
        path: The YAML file.
        env_id: Top-level key (a registered quadgain id).
        overrides: Entries replacing the file's.
        algo: ``"ppo"`` or ``"sac"``: which constructor keys and policy are accepted.

    Returns:
        The merged entry.

    Raises:
        ValueError: If the id is missing, a key is unknown or misplaced, or ``policy`` is not
            the algorithm's (naming the file, the id and the key).
    """
    spec = get_algo(algo)
    doc = yaml.safe_load(pathlib.Path(path).read_text())
    if not isinstance(doc, dict) or env_id not in doc:
        ids = sorted(k for k in (doc or {}) if k != TRAIN_SB3_SECTION)
        raise ValueError(f"{path}: no entry for env id {env_id!r} (has {ids})")
    hp = dict(doc[env_id])
    misplaced = sorted(set(hp) & set(TRAIN_SB3_KEYS))
    if misplaced:
        raise ValueError(
            f"{path}[{env_id}]: {misplaced} are quadgain-train-sb3's own keys, which RL Zoo would "
            f"pass to {spec.cls.__name__}(): put them under {TRAIN_SB3_SECTION}: {env_id}:"
        )
    own = dict((doc.get(TRAIN_SB3_SECTION) or {}).get(env_id) or {})
    foreign = sorted(set(own) - set(TRAIN_SB3_KEYS))
    if foreign:
        raise ValueError(f"{path}[{TRAIN_SB3_SECTION}][{env_id}]: unknown keys {foreign}")
    hp.update(own)
    for key, value in (overrides or {}).items():
        if key in _MERGED_KEYS and isinstance(value, dict):
            hp[key] = {**(hp.get(key) or {}), **value}
        else:
            hp[key] = value
    unknown = set(hp) - set(ZOO_KEYS) - set(TRAIN_SB3_KEYS) - set(spec.keys)
    if unknown:
        raise ValueError(f"{path}[{env_id}]: unknown keys {sorted(unknown)} for {algo}")
    if hp.get("policy", spec.policy_path) not in (spec.policy_path, spec.policy.__name__):
        raise ValueError(
            f"{path}[{env_id}]: policy must be {spec.policy.__name__} ({spec.policy_path}) for "
            f"{algo}, got {hp['policy']!r}"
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
    spec = get_algo(algo)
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
