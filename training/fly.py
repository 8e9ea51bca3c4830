"""Fly any PyTorch regulator on exact episodes of the training distribution, in the Python loop.

:mod:`training.evaluate` flies regulators in Rust (``_core.oracle_episodes``, behaviour
``learner``), which runs only the Table-2 transformer's export. The small networks of issue 19
(:class:`~training.model.WindowMLP`, :class:`~training.model.WindowGRU`) have no Rust forward
pass, so they fly here: one :class:`quadgain.QuadgainEnv` per episode, stepped in lockstep,
one batched forward pass per 50 ms period (``torch.no_grad``, float32), and alpha = 0 flown the
same way on the same episodes for the ratio.

Episode ``k`` of a split is pinned exactly: the env is given a copy of the spec whose split's
seed range is ``[s0 + k, s0 + k + 1)``, so its one episode index (0) has master seed
``s0 + k`` and draws the path, perturbation, wind, fault and flight seed that
``quadgain-label`` / ``quadgain-eval-regulators`` fly for index ``k`` (``rust/env``
``DistributionSpec::episode``; the path list is unchanged, so the path draw is the same).
The RMSE is over the env's per-period position errors (``info["position_error_m"]`` at the
end of each period), which is not the Rust evaluation's sampling: compare ratios within one
method, never a Python-loop RMSE with a Rust one. :func:`evaluate_torch` flies the
transformer too, so the two methods can be checked against each other on one model
(benchmarks/RESULTS.md, issue 19).
"""

from __future__ import annotations

import copy
import json
from collections.abc import Callable, Sequence

import numpy as np
import torch

Policy = Callable[[np.ndarray], np.ndarray]


def pinned_spec(spec: dict, split: str, index: int) -> dict:
    """A copy of ``spec`` whose ``split`` holds only episode ``index`` (as its index 0).

    Raises:
        ValueError: ``index`` past the split's seed range.
    """
    lo, hi = spec[split]["seeds"]
    if not 0 <= index < hi - lo:
        raise ValueError(f"episode {index} is past {split}.seeds [{lo}, {hi})")
    out = copy.deepcopy(spec)
    out[split]["seeds"] = [lo + index, lo + index + 1]
    return out


def torch_policy(model: torch.nn.Module) -> Policy:
    """``(N, W, 20)`` float32 windows -> ``(N, 12)`` alpha of a network (eval mode, no grad)."""
    model = model.eval()

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return model(torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32))).numpy().astype(np.float64)

    return act


def zero_policy(obs: np.ndarray) -> np.ndarray:
    """alpha = 0 (the certified fixed gains)."""
    return np.zeros((len(obs), 12))


def fly(policy: Policy, split: str, episodes: Sequence[int], spec: dict | None = None,
        window: int = 16) -> dict[str, np.ndarray]:
    """Fly ``policy`` on episodes ``episodes`` of ``split``; per-episode RMSE and crashes.

    Args:
        policy: Batched windows -> alpha (clipped to [-1, 1] and projected into the
            certified box by the env, as in Rust).
        split: ``"train"``, ``"validation"`` or ``"test"``.
        episodes: Episode indices of the split.
        spec: The distribution spec (default ``_core.default_distribution()``).
        window: Observation window ``W``.

    Returns:
        ``rmse_m``, ``crashed`` (bool), ``steps``, ``mean_abs_alpha`` (as applied) per episode,
        and ``scenario`` (the path's name).
    """
    from quadgain import _core
    from quadgain.env import QuadgainEnv

    spec = json.loads(_core.default_distribution()) if spec is None else spec
    envs = [QuadgainEnv(window=window, distribution={"split": split, "spec": pinned_spec(spec, split, k)})
            for k in episodes]
    n = len(envs)
    obs = np.zeros((n, window, 20), dtype=np.float32)
    names = []
    for i, env in enumerate(envs):
        obs[i], info = env.reset(seed=0)
        if info.get("distribution_episode") != 0:
            raise RuntimeError(f"pinned episode {episodes[i]} flew index {info.get('distribution_episode')}")
        names.append(info["scenario"])
    sq, steps, abs_a = np.zeros(n), np.zeros(n, dtype=np.int64), np.zeros(n)
    crashed = np.zeros(n, dtype=bool)
    live = np.ones(n, dtype=bool)
    while live.any():
        idx = np.flatnonzero(live)
        alpha = np.asarray(policy(obs[idx]), dtype=np.float64)
        for j, i in enumerate(idx):
            o, _, terminated, truncated, info = envs[i].step(alpha[j])
            obs[i] = o
            sq[i] += info["position_error_m"] ** 2
            steps[i] += 1
            abs_a[i] += float(np.mean(np.abs(info["alpha"])))
            if terminated or truncated:
                live[i] = False
                crashed[i] = info.get("crash_reason") is not None
    for env in envs:
        env.close()
    return {"rmse_m": np.sqrt(sq / np.maximum(steps, 1)), "crashed": crashed, "steps": steps,
            "mean_abs_alpha": abs_a / np.maximum(steps, 1), "scenario": names}


def ratios(r: dict, zero: dict) -> dict:
    """Mean / median per-episode RMSE ratio against alpha = 0, ratio of means, worst, crashes,
    and the episodes where the policy crashed and alpha = 0 did not."""
    x = r["rmse_m"] / zero["rmse_m"]
    return {"mean_ratio": float(x.mean()), "median_ratio": float(np.median(x)),
            "ratio_of_means": float(r["rmse_m"].mean() / zero["rmse_m"].mean()), "worst_ratio": float(x.max()),
            "crashes": int(r["crashed"].sum()), "crashes_where_zero_flies": int((r["crashed"] & ~zero["crashed"]).sum()),
            "mean_abs_alpha": float(r["mean_abs_alpha"].mean())}


def evaluate_torch(models: dict[str, torch.nn.Module], split: str, episodes: Sequence[int],
                   spec: dict | None = None) -> dict:
    """Fly alpha = 0 and each network on the same episodes (Python loop); ratios against zero.

    Returns:
        ``{"split", "episodes", "method": "python-loop", "zero_rmse_m", "zero_crashes",
        "behaviours": {name: ratios(...) + per_episode}}``.
    """
    torch.set_num_threads(1)
    windows = {m.cfg.window for m in models.values()} or {16}
    if len(windows) != 1:
        raise ValueError(f"the networks have different windows {sorted(windows)}")
    window = windows.pop()
    zero = fly(zero_policy, split, episodes, spec, window)
    out = {"split": split, "episodes": list(episodes), "method": "python-loop",
           "zero_rmse_m": float(zero["rmse_m"].mean()), "zero_crashes": int(zero["crashed"].sum()), "behaviours": {}}
    for name, model in models.items():
        r = fly(torch_policy(model), split, episodes, spec, window)
        entry = ratios(r, zero)
        entry["per_episode"] = {f"{s}#{e}": round(float(v), 4)
                                for s, e, v in zip(zero["scenario"], episodes, r["rmse_m"] / zero["rmse_m"])}
        out["behaviours"][name] = entry
    return out
