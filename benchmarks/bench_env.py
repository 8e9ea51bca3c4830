"""Environment throughput: one env, the Rust-batched vector env at 1 and 2 threads, and the
peers (RotorPy, PyFlyt) side by side in the same run, each peer in its own virtualenv.

``python benchmarks/run.py env --json`` -> ``rtf_single``, ``rtf_vec_1thread``,
``rtf_vec_2threads`` (simulated s per wall s; env-steps/s alongside), ``thread_scaling``,
``rtf_rotorpy`` / ``rtf_pyflyt`` (or a ``*_skipped`` message), ``rss_1024_envs_mb`` and
``snapshot_bytes``. Every timed figure is a median over ``--repeats``.

Real-time factor = simulated seconds per wall second. quadgain: one step is one 50 ms control
period (MPC + observer + PID + 50 RK4 physics steps at 1 kHz). The peers' periods are read from
their own envs at run time (RotorPy: ``t_step`` of its ``QuadrotorEnv``; PyFlyt: the aviary's
``elapsed_time`` advance per env step), not assumed.

The peers run in ``.venv-rotorpy`` and ``.venv-pyflyt`` (``make bench-peers`` creates them): PyFlyt
pins numpy<2 and RotorPy brings its own torch/SB3 stack, so neither goes into the project venv.
A missing or failing peer yields a ``<peer>_skipped`` message, never a failure.

Thread scaling is timed on 16 envs (``--num-envs``), 100 batch calls per timing, the 1- and
2-thread batches alternating so load drifts hit both: a call is then about 1-2 ms of env work
against a fixed per-call cost of a few us (``vec_call_fixed_us``), so rayon's dispatch is not
what limits the ratio. Larger batches are not fairer here: the per-env step cost grows with N
(``vec_env_step_us_by_size``: each env's state is about 0.9 MB, so 64+ envs overflow the caches).
``vec_cpu_per_wall_2threads`` is the CPU share the process actually got (2.0 = both cores); on
a shared machine it bounds ``thread_scaling``.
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
SCENARIO = "V1_02_medium"


def add_arguments(parser):
    """Benchmark options."""
    parser.add_argument("--steps", type=int, default=2000, help="single-env steps per timing")
    parser.add_argument("--num-envs", type=int, default=16, help="vector env size (thread scaling)")
    parser.add_argument("--vec-calls", type=int, default=100, help="batch step calls per timing")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--peer-steps", type=int, default=1000, help="peer env steps per timing")
    parser.add_argument("--skip-peers", action="store_true")
    parser.add_argument("--skip-memory", action="store_true")
    parser.add_argument("--rotorpy-python", default=str(ROOT / ".venv-rotorpy/bin/python"))
    parser.add_argument("--pyflyt-python", default=str(ROOT / ".venv-pyflyt/bin/python"))


# ---------------------------------------------------------------- quadgain


def _single(env, steps: int) -> tuple[float, float, int, float]:
    """(steps/s counting step() only, steps/s counting resets too, resets, steps per CPU s)."""
    env.reset(seed=0)
    act = np.zeros(12)
    env.step(act)  # untimed: the env's first step builds solver state lazily (ms)
    stepping = 0.0
    resets = 0
    cpu0 = time.process_time()
    t_all = time.perf_counter()
    for _ in range(steps):
        t = time.perf_counter()
        _, _, term, trunc, _ = env.step(act)
        stepping += time.perf_counter() - t
        if term or trunc:
            env.reset()
            resets += 1
    wall_all = time.perf_counter() - t_all
    return steps / stepping, steps / wall_all, resets, steps / (time.process_time() - cpu0)


def _vector_calls(envs, calls: int) -> tuple[float, float]:
    """(median wall s of one ``step`` of the whole batch, process CPU s per wall s) over ``calls``."""
    act = np.zeros((envs.num_envs, 12))
    envs.step(act)  # the first step of each env builds solver state lazily (ms per env)
    times = []
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for _ in range(calls):
        t = time.perf_counter()
        envs.step(act)
        times.append(time.perf_counter() - t)
    cpu_share = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
    return statistics.median(times), cpu_share


def _call_cost(sizes=(1, 4, 16, 64), calls: int = 40) -> dict:
    """What one batch call costs beyond its envs' steps, and how the per-env cost grows with N.

    ``vec_call_fixed_us``: a 1-env batch call minus a single-env step, both 1 thread, timed
    interleaved over the same episode phase (the binding, info arrays and rayon's dispatch).
    ``vec_env_step_us_by_size``: median per-env cost of a call at each batch size, 1 thread.
    """
    from quadgain.env import QuadgainEnv
    from quadgain.vector import QuadgainVectorEnv

    one = QuadgainVectorEnv(num_envs=1, num_threads=1, scenario=SCENARIO)
    single = QuadgainEnv(scenario=SCENARIO)
    one.reset(seed=0)
    single.reset(seed=0)
    act1, act = np.zeros((1, 12)), np.zeros(12)
    one.step(act1)
    single.step(act)
    tb, ts = [], []
    for _ in range(calls * 4):
        t = time.perf_counter()
        one.step(act1)
        tb.append(time.perf_counter() - t)
        t = time.perf_counter()
        single.step(act)
        ts.append(time.perf_counter() - t)
    per_env = {}
    for n in sizes:
        envs = QuadgainVectorEnv(num_envs=n, num_threads=1, scenario=SCENARIO)
        envs.reset(seed=0)
        per_env[str(n)] = round(_vector_calls(envs, calls)[0] / n * 1e6, 1)
    return {"vec_call_fixed_us": (statistics.median(tb) - statistics.median(ts)) * 1e6,
            "vec_env_step_us_by_size": per_env}


# ---------------------------------------------------------------- memory


RSS = """
import sys, numpy as np
def rss():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS"):
            return int(line.split()[1]) / 1024
import quadgain.vector as v
base = rss()
n = int(sys.argv[1])
e = v.QuadgainVectorEnv(num_envs=n, num_threads=1, scenario=sys.argv[2])
built = rss()
e.reset(seed=0)
for _ in range(20):
    e.step(np.zeros((n, 12)))
print(base, built, rss())
"""


def _rss(num_envs: int) -> tuple[float, float, float]:
    """(RSS after import, after building, after reset + 20 steps) in MiB, fresh process."""
    # the same interpreter and environment: it imports the same installed quadgain
    out = subprocess.run([sys.executable, "-c", RSS, str(num_envs), SCENARIO], capture_output=True, text=True, check=True)
    base, built, stepped = map(float, out.stdout.split())
    return base, built, stepped


def _memory() -> dict:
    b1, _, s1 = _rss(1)
    b, built, stepped = _rss(1024)
    return {
        "rss_1024_envs_mb": stepped,
        "rss_1024_envs_built_mb": built,
        "rss_interpreter_mb": b,
        "rss_1_env_mb": s1,
        "rss_per_env_kb": (stepped - s1) / 1023 * 1024,
    }


# ---------------------------------------------------------------- peers


ROTORPY = r"""
import json, time, warnings
warnings.filterwarnings("ignore")
import numpy as np, torch
torch.set_num_threads(1)
from rotorpy.learning.quadrotor_environments import make_default_vec_env
from rotorpy.vehicles.crazyflie_params import quad_params
steps, repeats = {steps}, {repeats}
mode = "cmd_vel"  # QuadrotorEnv's default action abstraction (its SE3 controller runs inside)
env = make_default_vec_env(1, quad_params, mode, torch.device("cpu"))
inner = env
dt = float(inner.t_step)
obs = env.reset()
act = np.zeros((env.num_envs, env.action_space.shape[-1]))
for _ in range(20):
    env.step(act)
rates = []
for _ in range(repeats):
    t = time.perf_counter()
    dones = 0
    for _ in range(steps):
        obs, rew, done, info = env.step(act)
        dones += int(np.sum(done))
    rates.append(steps * env.num_envs / (time.perf_counter() - t))
print(json.dumps(dict(rates=rates, dt=dt, num_envs=env.num_envs, dones=dones, env=type(inner).__name__, mode=mode,
                      vec=[c.__name__ for c in type(env).__mro__][1])))
"""

PYFLYT = r"""
import json, time, warnings
warnings.filterwarnings("ignore")
import gymnasium as gym, PyFlyt.gym_envs  # noqa: F401
steps, repeats = {steps}, {repeats}
env = gym.make("PyFlyt/QuadX-Hover-v4")
env.reset(seed=0)
aviary = env.unwrapped.env
t0 = aviary.elapsed_time
for _ in range(10):
    env.step(env.action_space.sample())
dt = (aviary.elapsed_time - t0) / 10
env.reset(seed=1)
rates, rates_all = [], []
for _ in range(repeats):
    stepping, resets, t_all = 0.0, 0, time.perf_counter()
    for _ in range(steps):
        a = env.action_space.sample()
        t = time.perf_counter()
        _, _, te, tr, _ = env.step(a)
        stepping += time.perf_counter() - t
        if te or tr:
            env.reset(); resets += 1
    rates.append(steps / stepping)
    rates_all.append(steps / (time.perf_counter() - t_all))
print(json.dumps(dict(rates=rates, rates_all=rates_all, dt=dt, resets=resets,
                      env_step_ratio=env.unwrapped.env_step_ratio)))
"""


def _peer(name: str, python: str, script: str, steps: int, repeats: int) -> dict | str:
    """Run ``script`` in the peer's virtualenv; its JSON line, or a skip message."""
    if not pathlib.Path(python).exists():
        return f"no {name} virtualenv at {python} (make bench-peers creates it)"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env.setdefault("OMP_NUM_THREADS", "1")
    try:
        r = subprocess.run([python, "-c", script.format(steps=steps, repeats=repeats)],
                           capture_output=True, text=True, env=env, timeout=900)
    except subprocess.TimeoutExpired:
        return f"{name} run timed out"
    if r.returncode != 0:
        tail = r.stderr.strip().splitlines()[-1:] or ["(no stderr)"]
        return f"{name} run failed: {tail[0]}"
    try:
        return json.loads(r.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return f"{name} printed no result: {r.stdout[-200:]!r}"


def _rotorpy(args) -> dict:
    r = _peer("rotorpy", args.rotorpy_python, ROTORPY, max(100, args.peer_steps // 4), args.repeats)
    if isinstance(r, str):
        return {"rotorpy_skipped": r}
    sps = statistics.median(r["rates"])
    return {
        "rotorpy_steps_per_s": sps,
        "rotorpy_period_s": r["dt"],
        "rtf_rotorpy": sps * r["dt"],
        "rotorpy_env": f"{r['env']} ({r['vec']} subclass) x{r['num_envs']}, {r['mode']}, auto-reset inside step (timed)",
    }


def _pyflyt(args) -> dict:
    r = _peer("pyflyt", args.pyflyt_python, PYFLYT, args.peer_steps, args.repeats)
    if isinstance(r, str):
        return {"pyflyt_skipped": r}
    sps = statistics.median(r["rates"])
    return {
        "pyflyt_steps_per_s": sps,
        "pyflyt_steps_per_s_with_resets": statistics.median(r["rates_all"]),
        "pyflyt_period_s": r["dt"],
        "rtf_pyflyt": sps * r["dt"],
        "pyflyt_env": f"PyFlyt/QuadX-Hover-v4 at {1 / r['dt']:.0f} Hz (env_step_ratio {r['env_step_ratio']} of its 120 Hz"
        " control), random actions, resets timed apart",
    }


# ---------------------------------------------------------------- run


def _load() -> str:
    try:
        return " ".join(open("/proc/loadavg").read().split()[:3])
    except OSError:
        return "unknown"


def run(args) -> dict:
    """Run every figure ``repeats`` times and report medians."""
    from quadgain.env import QuadgainEnv
    from quadgain.vector import QuadgainVectorEnv

    med = statistics.median
    out: dict = {"load_before": _load(), "cpus": os.cpu_count(), "num_envs": args.num_envs}

    env = QuadgainEnv(scenario=SCENARIO)
    singles = [_single(env, args.steps) for _ in range(args.repeats)]
    single = med(s[0] for s in singles)
    out.update(
        steps_per_s_single=single,
        rtf_single=single * PERIOD_S,
        steps_per_s_single_with_resets=med(s[1] for s in singles),
        single_resets_per_timing=singles[0][2],
        # per CPU second of this process (resets included): what an idle core would give
        rtf_single_per_cpu_s=med(s[3] for s in singles) * PERIOD_S,
    )

    # Thread scaling: both thread counts on the same envs, alternating, so load drifts hit both.
    vecs = {th: QuadgainVectorEnv(num_envs=args.num_envs, num_threads=th, scenario=SCENARIO) for th in (1, 2)}
    for v in vecs.values():
        v.reset(seed=0)
    calls = {1: [], 2: []}
    share = {1: [], 2: []}
    for _ in range(args.repeats):
        for th, v in vecs.items():
            c, sh = _vector_calls(v, args.vec_calls)
            calls[th].append(c)
            share[th].append(sh)
    v1 = args.num_envs / med(calls[1])
    v2 = args.num_envs / med(calls[2])
    out.update(
        steps_per_s_vec_1thread=v1,
        rtf_vec_1thread=v1 * PERIOD_S,
        steps_per_s_vec_2threads=v2,
        rtf_vec_2threads=v2 * PERIOD_S,
        thread_scaling=v2 / v1,
        vec_call_ms_1thread=med(calls[1]) * 1e3,
        vec_call_ms_2threads=med(calls[2]) * 1e3,
        vec_cpu_per_wall_1thread=med(share[1]),
        vec_cpu_per_wall_2threads=med(share[2]),
    )
    out.update(_call_cost())

    env.reset(seed=0)
    sizes = []
    for k in range(600):
        _, _, term, trunc, _ = env.step(np.zeros(12))
        if k in (0, 99, 599) or term or trunc:
            sizes.append(len(env.snapshot()))
        if term or trunc:
            break
    out["snapshot_bytes"] = max(sizes)
    out["snapshot_bytes_first_step"] = sizes[0]

    if not args.skip_memory:
        out.update(_memory())
    if not args.skip_peers:
        out.update(_rotorpy(args))
        out.update(_pyflyt(args))
    out["load_after"] = _load()
    return out
