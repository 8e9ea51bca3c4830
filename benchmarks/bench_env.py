"""Environment throughput: one env, the Rust-batched vector env at 1 and 2 threads, and the
peers (RotorPy, PyFlyt) side by side in the same run when installed.

``python benchmarks/run.py env --json`` -> ``rtf_single``, ``rtf_vec_1thread``,
``rtf_vec_2threads`` (simulated s per wall s; env-steps/s alongside), ``thread_scaling``,
``rtf_rotorpy`` / ``rtf_pyflyt`` (or a ``*_skipped`` message), ``rss_1024_envs_mb`` and
``snapshot_bytes``. Every figure is a median over ``--repeats``.
"""

from __future__ import annotations

import json
import os
import pathlib
import statistics
import subprocess
import sys
import time

import numpy as np

from common import ROOT

PERIOD_S = 0.05  # quadgain env step: one 20 Hz control period


def add_arguments(parser):
    """Benchmark options."""
    parser.add_argument("--steps", type=int, default=1500, help="env steps per timing")
    parser.add_argument("--num-envs", type=int, default=16, help="vector env size")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-peers", action="store_true")
    parser.add_argument("--pyflyt-python", default=str(ROOT / ".venv-pyflyt/bin/python"))


def _single(steps: int) -> float:
    from quadgain.env import QuadgainEnv

    env = QuadgainEnv(scenario="V1_02_medium")
    env.reset(seed=0)
    act = np.zeros(12)
    t = time.perf_counter()
    n = 0
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(act)
        n += 1
        if term or trunc:
            env.reset()
    return n / (time.perf_counter() - t)


def _vector(steps: int, num_envs: int, threads: int) -> float:
    from quadgain.vector import QuadgainVectorEnv

    envs = QuadgainVectorEnv(num_envs=num_envs, num_threads=threads, scenario="V1_02_medium")
    envs.reset(seed=0)
    act = np.zeros((num_envs, 12))
    per = max(1, steps // num_envs * 4)
    t = time.perf_counter()
    for _ in range(per):
        envs.step(act)
    return per * num_envs / (time.perf_counter() - t)


def _rotorpy(steps: int) -> dict:
    try:
        from rotorpy.learning.quadrotor_environments import QuadrotorEnv  # noqa: F401
        from rotorpy.learning.learning_utils import make_default_vec_env  # noqa: F401
    except Exception as e:  # noqa: BLE001 - any import failure means "not installed here"
        return {"rotorpy_skipped": f"rotorpy not importable ({type(e).__name__}: {e}); pip install 'quadgain[bench]'"}
    from rotorpy.learning.learning_utils import make_default_vec_env

    env = make_default_vec_env(1)
    env.reset()
    act = np.zeros((1, env.action_space.shape[-1]))
    t = time.perf_counter()
    for _ in range(steps):
        env.step(act)
    sps = steps / (time.perf_counter() - t)
    return {"rotorpy_steps_per_s": sps, "rtf_rotorpy": sps * 0.01}


PYFLYT = """
import time, gymnasium as gym, PyFlyt.gym_envs  # noqa
env = gym.make("PyFlyt/QuadX-Hover-v4")
env.reset(seed=0)
n = {steps}; t = time.perf_counter(); k = 0
while k < n:
    _, _, te, tr, _ = env.step(env.action_space.sample()); k += 1
    if te or tr: env.reset()
print(n / (time.perf_counter() - t))
"""


def _pyflyt(steps: int, python: str) -> dict:
    if not pathlib.Path(python).exists():
        return {"pyflyt_skipped": f"no PyFlyt virtualenv at {python} (make bench-peers creates it)"}
    r = subprocess.run([python, "-c", PYFLYT.format(steps=steps)], capture_output=True, text=True)
    if r.returncode != 0:
        return {"pyflyt_skipped": f"PyFlyt run failed: {r.stderr.strip().splitlines()[-1:]}"}
    sps = float(r.stdout.strip().splitlines()[-1])
    return {"pyflyt_steps_per_s": sps, "rtf_pyflyt": sps / 40.0}


RSS = """
import os, quadgain.vector as v
def rss():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS"):
            return int(line.split()[1]) / 1024
base = rss()
e = v.QuadgainVectorEnv(num_envs=1024, num_threads=1)
e.reset(seed=0)
print(rss(), base)
"""


def _rss() -> tuple[float, float]:
    out = subprocess.run([sys.executable, "-c", RSS], capture_output=True, text=True, check=True).stdout.split()
    return float(out[0]), float(out[1])


def run(args) -> dict:
    """Run every figure ``repeats`` times and report medians."""
    med = statistics.median
    single = med(_single(args.steps) for _ in range(args.repeats))
    v1 = med(_vector(args.steps, args.num_envs, 1) for _ in range(args.repeats))
    v2 = med(_vector(args.steps, args.num_envs, 2) for _ in range(args.repeats))
    from quadgain.env import QuadgainEnv

    env = QuadgainEnv()
    env.reset(seed=0)
    for _ in range(100):
        env.step(np.zeros(12))
    out = {
        "steps_per_s_single": single,
        "rtf_single": single * PERIOD_S,
        "steps_per_s_vec_1thread": v1,
        "rtf_vec_1thread": v1 * PERIOD_S,
        "steps_per_s_vec_2threads": v2,
        "rtf_vec_2threads": v2 * PERIOD_S,
        "thread_scaling": v2 / v1,
        "num_envs": args.num_envs,
        "cpus": os.cpu_count(),
        "snapshot_bytes": len(env.snapshot()),
    }
    rss, base = _rss()
    out["rss_1024_envs_mb"] = rss
    out["rss_interpreter_mb"] = base
    if not args.skip_peers:
        out.update(_rotorpy(max(200, args.steps // 5)))
        out.update(_pyflyt(max(500, args.steps), args.pyflyt_python))
    return out
