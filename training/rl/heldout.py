"""Held-out evaluation of a ``quadgain-train-sb3`` run (PPO or SAC): flights, RMSE, curve.

After training (:func:`training.rl.train.train`), :func:`heldout_report` flies the run's export ``regulator/`` **in the Rust
forward pass** (``quadgain.load_regulator``) and alpha = 0 (the tuned fixed gains) on the same
held-out seeds, writes ``heldout.json`` and plots ``learning_curve.png``. Shared by both
algorithms; the algorithm only changes the plot's title.
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from training.files import write_text_atomic

#: Plot titles per algorithm.
TITLES = {
    "ppo": "PPO with the Table-2 GainTransformer as actor",
    "sac": "SAC with the Table-2 GainTransformer as actor",
}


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


def plot_learning_curve(
    out: pathlib.Path, alpha0_return: float | None, algo: str = "ppo"
) -> pathlib.Path:
    """``learning_curve.png``: held-out eval return (mean +- std) and training episode returns.

    Args:
        out: The run folder (reads ``evaluations.npz`` and ``train_monitor.monitor.csv``).
        alpha0_return: Mean held-out return of alpha = 0 (a reference line), if known.
        algo: ``"ppo"`` or ``"sac"`` (the title).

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
    ax.set_title(TITLES.get(algo, algo))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    path = out / "learning_curve.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def heldout_report(
    out: pathlib.Path,
    env_kw: dict[str, Any],
    eval_seed: int,
    n_eval: int,
    n_heldout: int,
    extra: dict[str, Any] | None = None,
    algo: str = "ppo",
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
        algo: ``"ppo"`` or ``"sac"`` (the curve's title).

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
    write_text_atomic(out / "heldout.json", json.dumps(summary, indent=2) + "\n")
    plot_learning_curve(out, summary["return_alpha0_eval_seeds"], algo)
    return summary


def rerun_heldout(out: pathlib.Path) -> dict[str, Any]:
    """Re-fly a finished run's ``regulator/`` and alpha = 0 on its held-out seeds.

    Reads ``out/config.json`` (env kwargs, seeds, algorithm), keeps the training figures of an
    earlier ``heldout.json`` (steps, wall time), rewrites ``heldout.json`` and
    ``learning_curve.png`` (``quadgain-train-sb3 --heldout-only``).

    Args:
        out: The run folder.

    Returns:
        The summary.
    """
    cfg = json.loads((out / "config.json").read_text())
    env_kw = dict(cfg.get("eval_env_kwargs") or cfg["env_kwargs"])
    if isinstance(env_kw.get("wind_scale"), list):
        env_kw["wind_scale"] = tuple(env_kw["wind_scale"])
    old = json.loads((out / "heldout.json").read_text()) if (out / "heldout.json").exists() else {}
    extra = {k: old[k] for k in ("steps", "wall_s", "steps_per_s") if k in old}
    lo, hi = cfg["eval_seeds"]
    n_heldout = max(int(cfg["hyperparams"].get("n_heldout_episodes", 32)), hi - lo)
    return heldout_report(out, env_kw, lo, hi - lo, n_heldout, extra, str(cfg.get("algo", "ppo")))
