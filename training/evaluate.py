"""RMSE of the oracle and of learned regulators against fixed gains (alpha = 0), in Rust.

Every behaviour flies the *same* episodes (same scenario, perturbation, wind, fault and seed)
of a split of the training distribution: the evaluation is **paired** against alpha = 0 on the
same draw. Per behaviour (``evaluate(...)["behaviours"][name]``):

* ``mean_ratio``, ``median_ratio``: mean and median over episodes of ``RMSE / RMSE(alpha = 0)``
  of the same episode; ``ratio_of_means`` the ratio of the mean RMSEs; ``worst_ratio``.
* ``share_of_oracle_reduction`` (on the mean ratio) and ``share_of_oracle_reduction_median``
  (on the median ratio), ``(1 - r) / (1 - r_oracle)``: the fraction of the oracle's reduction a
  regulator captures (present where the oracle reduces, ``r_oracle < 1``).
* ``crashes``, and ``crashes_where_zero_flies``: episodes where this behaviour crashed and
  alpha = 0 did not (the goal is 0). A crash ends an episode early, so its RMSE is over the
  periods flown; such episodes are listed in ``crashed_episodes``.
* on the nominal splits (``nominal``, ``nominal_test``): ``within_1pct``, every episode's ratio
  at most 1.01 (the "never worse than fixed gains" goal), and the ratios per sequence.

``oracle`` is the receding-horizon expert of the labels (:mod:`training.data.labels`, the
non-clairvoyant teacher with privileged state, ``rust/env/src/oracle.rs``): its ratio is the
**headroom** of the loop on that split. The command line is ``quadgain-eval-regulators``
(:mod:`training.cli.evaluate`).

**Length.** ``length="full"`` (the default) flies synthetic paths :data:`FULL_LENGTH_S` (60 s)
and EuRoC paths whole (84-182 s), as ``DistributionSpec::at_length(Length::Full)`` does in
Rust; a number flies every path that many seconds (the 12 s of the labels: ``length=12``).
The draws (path, perturbation, wind, fault motor and efficiency, seed) do not depend on the
length; the fault's onset window scales with it.

**The test split is flown once.** Selection (epochs, models, RL or not) looks at the validation
split and the nominal set only; the test split and the test path's nominal flights
(``nominal_test``) are flown by ``quadgain-make-regulator``'s last stage, whose command and flight
count the manifest's provenance records. ``quadgain-eval-regulators`` refuses them without
``--final-test``. The test indices start at :data:`TEST_FIRST_EPISODE`: indices below it were
flown in reports before issue 19 (0:12 and 0:32), or by the issue-19 regulator before its
deployment box (1000:1032), and are retired.
"""

from __future__ import annotations

import json

import numpy as np
from quadgain import _core

from training.data.labels import regulator_manifest

#: seconds a synthetic path flies at full length (Rust ``distribution::FULL_LENGTH_S``)
FULL_LENGTH_S = 60.0
#: the splits only the final test stage flies
FINAL_SPLITS = ("test", "nominal_test")
#: the splits judged against "within +1 % of alpha = 0"
NOMINAL_SPLITS = ("nominal", "nominal_test")
#: first test-split index not yet flown by any report: 0:999 were flown before issue 19, 1000:1032
#: by the issue-19 regulator before its deployment box (``make_regulator.OUTPUT_BOUNDS``)
TEST_FIRST_EPISODE = 1032
#: the nominal tolerance of the goals: a regulator's RMSE at most 1 % above alpha = 0's
NOMINAL_TOLERANCE = 0.01


def at_length(spec: dict, length: str | float) -> dict:
    """``spec`` flying ``length``: ``"full"`` or seconds (see the module docs); a copy."""
    out = json.loads(json.dumps(spec))
    if length == "full":
        out["duration_s"] = FULL_LENGTH_S
        out["euroc_whole_path"] = True
    else:
        seconds = float(length)
        if not (np.isfinite(seconds) and seconds > 0):
            raise ValueError(f"length must be 'full' or a positive number of seconds, got {length!r}")
        out["duration_s"] = seconds
        out["euroc_whole_path"] = False
    return out


def parse_length(text: str) -> str | float:
    """A ``--length`` argument: ``full`` or seconds."""
    return "full" if text == "full" else float(text)


def fly(split, episodes, behaviour, regulator, settings, spec, threads) -> dict:
    """Per-episode RMSE, crash flags and periods of one behaviour (no labels kept)."""
    r = _core.oracle_episodes(json.dumps(spec), split, episodes, json.dumps(settings), threads, behaviour,
                              None if regulator is None else regulator_manifest(regulator), False)
    return {"rmse": np.asarray(r["ep_rmse_m"]), "crashed": np.asarray(r["ep_crashed"], dtype=bool),
            "periods": np.asarray(r["ep_periods"]), "scenario": list(r["ep_scenario"])}


def _share(r: float, r_oracle: float) -> float | None:
    return float((1 - r) / (1 - r_oracle)) if r_oracle < 1 else None


def compare(zero: dict, runs: dict[str, dict], episodes: list[int], split: str) -> dict:
    """The paired figures of each behaviour in ``runs`` against ``zero`` (module docs)."""
    out: dict = {}
    r_oracle = None
    keys = [f"{s}#{e}" for s, e in zip(zero["scenario"], episodes)]
    for name, r in runs.items():
        ratios = r["rmse"] / zero["rmse"]
        entry = {
            "mean_ratio": float(ratios.mean()),
            "median_ratio": float(np.median(ratios)),
            "ratio_of_means": float(r["rmse"].mean() / zero["rmse"].mean()),
            "worst_ratio": float(ratios.max()),
            "crashes": int(r["crashed"].sum()),
            "crashes_where_zero_flies": int((r["crashed"] & ~zero["crashed"]).sum()),
            "crashed_episodes": [k for k, c in zip(keys, r["crashed"]) if c],
            "per_episode": {k: round(float(x), 4) for k, x in zip(keys, ratios)},
        }
        if split in NOMINAL_SPLITS:
            entry["within_1pct"] = bool(np.all(ratios <= 1 + NOMINAL_TOLERANCE))
        if name == "oracle":
            r_oracle = entry
        elif r_oracle is not None:
            for key, share in (("mean_ratio", "share_of_oracle_reduction"),
                               ("median_ratio", "share_of_oracle_reduction_median"),
                               ("ratio_of_means", "share_of_oracle_reduction_of_means")):
                s = _share(entry[key], r_oracle[key])
                if s is not None:
                    entry[share] = s
        out[name] = entry
    return out


def evaluate(split: str, episodes: list[int], regulators: dict[str, str], *, threads: int = 2,
             settings: dict | None = None, spec: dict | None = None, oracle: bool = True,
             length: str | float = "full") -> dict:
    """Fly zero, the oracle (optional) and each regulator on the episodes; paired ratios against zero.

    Args:
        split: ``train``, ``validation``, ``test``, ``nominal`` or ``nominal_test``.
        episodes: Episode indices of the split.
        regulators: ``name -> export`` of the learned regulators to fly.
        threads: Rust threads (the figures do not depend on it).
        settings: Oracle settings over the defaults.
        spec: Distribution spec (default: the built-in one); ``length`` is applied over it.
        oracle: Also fly the oracle (costly: about 250 lookahead periods per period flown).
        length: ``"full"`` or seconds (module docs).

    Returns:
        ``split``, ``episodes``, ``length``, ``flights`` (episodes flown, all behaviours),
        ``periods_alpha0`` (outer periods alpha = 0 flew), alpha = 0's mean / median RMSE and crashes, and ``behaviours`` (:func:`compare`).
    """
    full = json.loads(_core.default_oracle_settings())
    full.update(settings or {})
    spec = at_length(spec if spec is not None else json.loads(_core.default_distribution()), length)
    zero = fly(split, episodes, "zero", None, full, spec, threads)
    runs = {}
    if oracle:
        runs["oracle"] = fly(split, episodes, "oracle", None, full, spec, threads)
    for name, path in regulators.items():
        runs[name] = fly(split, episodes, "learner", path, full, spec, threads)
    return {
        "split": split, "episodes": episodes, "length": length,
        "flights": len(episodes) * (1 + len(runs)),
        "periods_alpha0": int(zero["periods"].sum()),
        "zero_rmse_m": float(zero["rmse"].mean()), "zero_median_rmse_m": float(np.median(zero["rmse"])),
        "zero_crashes": int(zero["crashed"].sum()),
        "behaviours": compare(zero, runs, episodes, split),
    }
