"""Oracle labels per second: the Rust batch generator at 1 and 2 threads vs a Python loop.

``python benchmarks/run.py labels --json`` -> ``labels_per_s`` ``{"1": ..., "2": ...}`` (the
Rust generator, ``quadgain._core.oracle_episodes``, over ``--episodes`` training episodes of
``--duration`` s, medians of ``--repeats``), ``python_labels_per_s`` (the same search, K, H,
population, iterations and M futures on the same episodes, driven from Python through
``Env.snapshot()`` / ``Env.restore()`` of the same scenario and seed) and ``speedup_2_threads``.

A label is one oracle decision (one CEM search: ``(1 + population x iterations + up to 4) x M``
rollouts of H periods). The Python env cannot reseed a restored snapshot's noise streams, so
its M futures replay the same noise (clairvoyant); the simulation work per label is the same,
the label values are not compared.
"""

from __future__ import annotations

import json
import statistics
import time

import numpy as np

from quadgain import _core


def add_arguments(parser):
    """Benchmark options."""
    parser.add_argument("--episodes", type=int, default=4, help="training episodes per Rust run")
    parser.add_argument("--duration", type=float, default=3.0, help="episode length, s")
    parser.add_argument("--repeats", type=int, default=3)


def python_labels(scenario_json: str, seed: int, s: dict) -> int:
    """The oracle's receding-horizon CEM through the Python env's snapshot / restore."""
    env = _core.Env(json.dumps({"scenario_json": json.loads(scenario_json), "controller": s["controller"]}), seed)
    rng = np.random.default_rng(s["seed"])
    alpha = np.zeros(12)
    labels, period, done = 0, 0, False

    def rollout(snap, a):
        total = 0.0
        for _ in range(s["futures"]):
            env.restore(snap)
            sq, k = 0.0, 0
            for _ in range(s["horizon"]):
                _, _, term, trunc, info = env.step(a)
                sq += info["position_error_m"] ** 2
                k += 1
                if term:
                    sq += s["crash_cost_m2"] * (s["horizon"] - k + 1)
                    k = s["horizon"]
                if term or trunc:
                    break
            total += sq / k
        mse = total / s["futures"]
        return mse + s["lambda_du"] * np.sum((a - alpha) ** 2) + s["lambda_a"] * np.sum(a**2)

    while not done:
        if period % s["every"] == 0:
            snap = env.snapshot()
            best = (rollout(snap, np.zeros(12)), np.zeros(12))
            mu, sigma = alpha.copy(), np.full(12, s["sigma0"])
            for it in range(s["iterations"]):
                cands = [alpha.copy() if it == 0 and j == 0 else np.clip(mu + sigma * rng.standard_normal(12), -1, 1)
                         for j in range(s["population"])]
                costs = [rollout(snap, c) for c in cands]
                order = np.argsort(costs)
                if costs[order[0]] < best[0]:
                    best = (costs[order[0]], cands[order[0]])
                elite = np.array([cands[i] for i in order[: s["elite"]]])
                mu, sigma = elite.mean(0), np.maximum(elite.std(0), s["sigma_min"])
            for c in range(4):  # the Rust oracle's pruning: zero each channel's Kp, Ki, Kd
                cand = best[1].copy()
                if not cand[[c, c + 4, c + 8]].any():
                    continue
                cand[[c, c + 4, c + 8]] = 0.0
                cost = rollout(snap, cand)
                if cost <= best[0]:
                    best = (cost, cand)
            env.restore(snap)
            alpha = best[1]
            labels += 1
        _, _, term, trunc, _ = env.step(alpha)
        done = term or trunc
        period += 1
    return labels


def run(args) -> dict:
    """Time the Rust generator (1 and 2 threads) and the Python loop."""
    spec = json.loads(_core.default_distribution())
    spec["duration_s"] = args.duration
    settings = json.loads(_core.default_oracle_settings())
    eps = list(range(args.episodes))
    rates: dict[str, float] = {}
    n_labels = 0
    for threads in (1, 2):
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            out = _core.oracle_episodes(json.dumps(spec), "train", eps, json.dumps(settings), threads)
            times.append(time.perf_counter() - t0)
            n_labels = len(out["cost_star"])
        rates[str(threads)] = n_labels / statistics.median(times)
    flown = _core.oracle_episodes(json.dumps(spec), "train", eps, json.dumps(settings), 1, "zero", None, False)
    times, py_labels = [], 0
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        py_labels = sum(python_labels(str(sc), int(seed), settings)
                        for sc, seed in zip(flown["ep_scenario_json"], flown["ep_seed"]))
        times.append(time.perf_counter() - t0)
    py_rate = py_labels / statistics.median(times)
    return {
        "labels_per_s": {k: round(v, 2) for k, v in rates.items()},
        "python_labels_per_s": round(py_rate, 2),
        "speedup_2_threads": round(rates["2"] / py_rate, 2),
        "speedup_1_thread": round(rates["1"] / py_rate, 2),
        "labels_per_run": n_labels,
        "episodes": args.episodes,
        "duration_s": args.duration,
        "settings": {k: settings[k] for k in ("every", "horizon", "population", "iterations", "futures")},
    }
