"""RMSE of the oracle and of learned regulators against fixed gains (alpha = 0), in Rust.

Every behaviour flies the *same* episodes (same scenario, perturbation, wind, fault and seed)
of a split of the training distribution; the figure is the RMSE ratio against alpha = 0 of
the same episode (mean of the per-episode ratios, and ratio of the mean RMSEs). ``oracle`` is
the receding-horizon expert of the labels (:mod:`training.data.labels`, the ceiling);
``share`` is the fraction of the oracle's RMSE reduction a regulator captures,
``(1 - r) / (1 - r_oracle)``. The command line is ``quadgain-eval-regulators``
(:mod:`training.cli.evaluate`).
"""

from __future__ import annotations

import json

import numpy as np
from quadgain import _core

from training.data.labels import regulator_manifest


def fly(split, episodes, behaviour, regulator, settings, spec, threads) -> dict:
    """Per-episode RMSE and crash flags of one behaviour (no labels kept)."""
    r = _core.oracle_episodes(json.dumps(spec), split, episodes, json.dumps(settings), threads, behaviour,
                              None if regulator is None else regulator_manifest(regulator), False)
    return {"rmse": np.asarray(r["ep_rmse_m"]), "crashed": np.asarray(r["ep_crashed"]),
            "scenario": list(r["ep_scenario"])}


def evaluate(split: str, episodes: list[int], regulators: dict[str, str], *, threads: int = 2,
             settings: dict | None = None, spec: dict | None = None, oracle: bool = True) -> dict:
    """Fly zero, the oracle (optional) and each regulator on the episodes; ratios against zero."""
    full = json.loads(_core.default_oracle_settings())
    full.update(settings or {})
    spec = spec if spec is not None else json.loads(_core.default_distribution())
    zero = fly(split, episodes, "zero", None, full, spec, threads)
    runs = {}
    if oracle:
        runs["oracle"] = fly(split, episodes, "oracle", None, full, spec, threads)
    for name, path in regulators.items():
        runs[name] = fly(split, episodes, "learner", path, full, spec, threads)
    out = {"split": split, "episodes": episodes, "zero_rmse_m": float(zero["rmse"].mean()),
           "zero_crashes": int(zero["crashed"].sum()), "behaviours": {}}
    r_oracle = None
    for name, r in runs.items():
        ratios = r["rmse"] / zero["rmse"]
        entry = {
            "mean_ratio": float(ratios.mean()),
            "median_ratio": float(np.median(ratios)),
            "ratio_of_means": float(r["rmse"].mean() / zero["rmse"].mean()),
            "worst_ratio": float(ratios.max()),
            "crashes": int(r["crashed"].sum()),
            "per_episode": {f"{s}#{e}": round(float(x), 4) for s, e, x in zip(zero["scenario"], episodes, ratios)},
        }
        if name == "oracle":
            r_oracle = entry
        elif r_oracle is not None:
            # the share of the oracle's reduction, on each of the three aggregates
            for key, share in (("mean_ratio", "share_of_oracle_reduction"),
                               ("median_ratio", "share_of_oracle_reduction_median"),
                               ("ratio_of_means", "share_of_oracle_reduction_of_means")):
                if r_oracle[key] < 1:
                    entry[share] = float((1 - entry[key]) / (1 - r_oracle[key]))
        out["behaviours"][name] = entry
    return out
