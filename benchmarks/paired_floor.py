"""How many paired outcomes does a tiny change of alpha flip near a controller's limit?

The study pairs every learned flight with alpha = 0's flight of the same draw and counts the
draws where one failed and the other flew. Near the limit (the urban canyon, where fixed gains
fail about three flights in four) some of those flips are not the learned schedule's doing:
any change of the trajectory moves a marginal flight to the other side. This measures that
floor on the same draws, in the Gymnasium env (``controller="hybrid"``, the action is alpha):

- ``zero``: alpha = 0, the reference;
- ``eps_const``: alpha = +0.01 on all twelve factors, the whole flight;
- ``eps_noise``: alpha drawn uniformly in [-0.01, 0.01]^12 each period (``numpy`` generator
  seeded with the flight's seed, so a rerun is bit-identical);
- ``learned``: the regulator (``--regulator``, default the shipped one, with its manifest's
  ``output_bounds``) on the env's window;
- ``rp_kp_floor``: the learned alpha with ``kp_roll``, ``kp_pitch`` raised to >= 0 (what the
  shipped regulator's ``output_bounds`` do; for an export without them);
- ``--guard-saturation TAU`` adds ``guard``: the learned alpha, set to 0 in any period whose
  window has the roll or pitch SMDOB feature saturated (``|x| > 0.999``) in more than TAU of
  its tokens (a guard issue 19 tried, benchmarks/RESULTS.md).

The issue-19 regulator before its deployment box is the export of commit ad2c5b1::

    mkdir -p /tmp/r19 && for f in regulator.json regulator.safetensors; do git show ad2c5b1:tuned/$f > /tmp/r19/$f; done
    .venv/bin/python benchmarks/paired_floor.py --regulator /tmp/r19/regulator.json --seeds 10000:10200 --out f.json

Each arm's discordant pairs against ``zero`` and the exact two-sided McNemar p
(``scipy.stats.binomtest``) are printed and written as JSON.

    .venv/bin/python benchmarks/paired_floor.py --scenario urban_canyon --seeds 200:400 --out floor.json
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from collections.abc import Callable

import numpy as np
from scipy.stats import binomtest

from quadgain.env import QuadgainEnv
from quadgain.regulator import load_regulator

Policy = Callable[[np.ndarray, np.random.Generator], np.ndarray]


def saturation_share(obs: np.ndarray) -> float:
    """Share of the window's tokens whose roll or pitch ``d_hat`` feature is saturated."""
    return float(((np.abs(obs[:, 12]) > 0.999) | (np.abs(obs[:, 13]) > 0.999)).mean())


def arms(guard: float | None, regulator: str | None) -> dict[str, Policy]:
    """The policies flown, by name."""
    reg = load_regulator(regulator)

    def floored(o: np.ndarray) -> np.ndarray:
        a = np.array(reg(o))
        a[:2] = np.maximum(a[:2], 0.0)
        return a
    out: dict[str, Policy] = {
        "zero": lambda o, rng: np.zeros(12),
        "eps_const": lambda o, rng: np.full(12, 0.01),
        "eps_noise": lambda o, rng: rng.uniform(-0.01, 0.01, 12),
        "learned": lambda o, rng: reg(o),
        "rp_kp_floor": lambda o, rng: floored(o),
    }
    if guard is not None:
        out["guard"] = lambda o, rng: reg(o) if saturation_share(o) <= guard else np.zeros(12)
    return out


def fly(env: QuadgainEnv, policy: Policy, seed: int) -> bool:
    """One flight from ``env.reset(seed=seed)`` to its end; whether it crashed."""
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    while True:
        obs, _, terminated, truncated, _ = env.step(policy(obs, rng))
        if terminated or truncated:
            return bool(terminated)


def mcnemar(b: int, c: int) -> float:
    """Exact two-sided McNemar p on ``b`` and ``c`` discordant pairs (1 when there are none)."""
    return 1.0 if b + c == 0 else float(binomtest(b, b + c, 0.5).pvalue)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="urban_canyon")
    ap.add_argument("--seeds", default="200:400", help="env reset seeds LO:HI (the study's canyon seeds are 200:400)")
    ap.add_argument("--guard-saturation", type=float, default=None, metavar="TAU")
    ap.add_argument("--regulator", default=None, help="an export (default: the shipped regulator)")
    ap.add_argument("--wind-scale", type=float, default=None, metavar="X",
                    help="the env's wind_scale (X, X): the scenario's disturbance intensity times X (the ramp's x)")
    ap.add_argument("--arms", default=None, metavar="A,B,...",
                    help="fly only these arms (zero is always flown: every arm is paired against it); default all")
    ap.add_argument("--out", required=True, help="JSON file (written atomically; must not exist)")
    a = ap.parse_args()
    if os.path.exists(a.out):
        raise SystemExit(f"--out {a.out}: exists; pick a new file (outputs never replace anything)")
    lo, hi = (int(x) for x in a.seeds.split(":"))
    if not 0 <= lo < hi:
        raise SystemExit(f"--seeds {a.seeds}: want LO:HI with 0 <= LO < HI")
    kw = {} if a.wind_scale is None else {"wind_scale": (a.wind_scale, a.wind_scale)}
    env = QuadgainEnv(scenario=a.scenario, controller="hybrid", **kw)
    policies = arms(a.guard_saturation, a.regulator)
    if a.arms is not None:
        wanted = ["zero", *(x for x in a.arms.split(",") if x != "zero")]
        unknown = [x for x in wanted if x not in policies]
        if unknown:
            raise SystemExit(f"--arms: unknown {', '.join(unknown)} (choices: {', '.join(policies)})")
        policies = {name: policies[name] for name in wanted}
    crashed = {name: [fly(env, p, s) for s in range(lo, hi)] for name, p in policies.items()}
    zero = np.array(crashed["zero"])
    report = {"scenario": a.scenario, "seeds": [lo, hi], "wind_scale": a.wind_scale, "guard_saturation": a.guard_saturation,
              "regulator": a.regulator or "shipped", "arms": {}}
    for name, c in crashed.items():
        c = np.array(c)
        b, d = int((c & ~zero).sum()), int((~c & zero).sum())
        report["arms"][name] = {"crashes": int(c.sum()), "crashed_where_zero_flew": b, "flew_where_zero_crashed": d,
                                "mcnemar_p": mcnemar(b, d), "crashed": c.tolist()}
        print(f"{name:10s} crashes {int(c.sum()):4d}/{hi - lo}  crashed where zero flew {b:3d}  "
              f"flew where zero crashed {d:3d}  McNemar p {mcnemar(b, d):.3f}", flush=True)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(a.out)) or ".", suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(report, f)
    os.replace(tmp, a.out)


if __name__ == "__main__":
    main()
