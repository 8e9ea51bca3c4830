"""Figures of a label dataset: size, what alpha* gains over 0, spread, a ridge probe, consistency.

``quadgain-label --report TRAIN.npz [--heldout VAL.npz] [--consistency OTHER.npz]`` prints
:func:`report` as JSON. ``ridge_probe_heldout_episodes`` fits on the first three quarters of the
dataset's episodes and scores the last quarter (same paths, unseen seeds); ``ridge_probe``
scores ``--heldout`` (the validation split: unseen paths and seeds).
"""

from __future__ import annotations

import numpy as np

from training.data.dataset import LABEL_ARRAYS, OUTPUTS


def probe_inputs(windows: np.ndarray) -> np.ndarray:
    """Linear-probe inputs: the last token, the window mean and the last-minus-first token."""
    return np.concatenate([windows[:, -1], windows.mean(axis=1), windows[:, -1] - windows[:, 0]], axis=1).astype(np.float64)


def ridge_r2(train: dict, heldout: dict, lam: float = 1.0) -> dict:
    """Fit a ridge probe features -> alpha* on ``train``; R^2 on ``heldout``.

    Returns:
        ``{"r2": pooled R^2 over the 12 outputs, "r2_per_output": [...]}`` (pooled = 1 - total
        SSE / total SST, each output around its own held-out mean).
    """
    x, y = probe_inputs(train["windows"]), train["alpha_star"]
    mu, sd = x.mean(0), x.std(0) + 1e-6
    xs = np.hstack([(x - mu) / sd, np.ones((len(x), 1))])
    reg = lam * np.eye(xs.shape[1])
    reg[-1, -1] = 0.0
    w = np.linalg.solve(xs.T @ xs + reg, xs.T @ y)
    xh = np.hstack([(probe_inputs(heldout["windows"]) - mu) / sd, np.ones((len(heldout["windows"]), 1))])
    yh = heldout["alpha_star"]
    sse = ((xh @ w - yh) ** 2).sum(0)
    sst = ((yh - yh.mean(0)) ** 2).sum(0)
    per = np.where(sst > 0, 1 - sse / np.maximum(sst, 1e-300), 0.0)
    return {"r2": float(1 - sse.sum() / max(sst.sum(), 1e-300)), "r2_per_output": [round(float(v), 3) for v in per]}


#: the plant effectiveness ratios :func:`effectiveness_probe` asks the window for, as functions of
#: the ``perturbation`` columns (mass, inertia, k_f, k_m factors): the attitude channels' control
#: effectiveness k_f / J, the thrust channel's k_f / m, the yaw channel's k_m / J
EFFECTIVENESS = {
    "log_kf_over_inertia": lambda q: np.log(q[:, 2] / q[:, 1]),
    "log_kf_over_mass": lambda q: np.log(q[:, 2] / q[:, 0]),
    "log_km_over_inertia": lambda q: np.log(q[:, 3] / q[:, 1]),
}


def effectiveness_inputs(windows: np.ndarray) -> np.ndarray:
    """Probe inputs for the plant's effectiveness: :func:`probe_inputs` plus, per channel, the
    window covariance of the output ``u`` (features 16-19) with ``d_hat`` (12-15) and with the
    error rate (8-11), and the variance of ``u``: where ``u`` varies, the part of ``d_hat`` and of
    the rate that moves with it carries the effectiveness mismatch (training/README.md)."""
    u, d, r = windows[:, :, 16:20], windows[:, :, 12:16], windows[:, :, 8:12]
    uc = u - u.mean(1, keepdims=True)
    cov = lambda x: (uc * (x - x.mean(1, keepdims=True))).mean(1)  # noqa: E731
    return np.concatenate([probe_inputs(windows), cov(d), cov(r), (uc * uc).mean(1)], axis=1).astype(np.float64)


def effectiveness_probe(train: dict, heldout: dict, lam: float = 1.0) -> dict:
    """Ridge probes window -> plant effectiveness (:data:`EFFECTIVENESS`), fit on ``train``, R^2 on ``heldout``.

    Says how much of what the teacher knows (the true perturbed parameters) a student could read
    from its window, linearly; the labels' windows are taken at every K-th period of flights of
    the oracle itself. R^2 per target (1 - SSE / SST around the held-out mean); ``r2_static``
    uses :func:`probe_inputs` alone (no covariances).
    """
    out = {}
    for name, f in EFFECTIVENESS.items():
        row = {}
        for key, inputs in (("r2", effectiveness_inputs), ("r2_static", probe_inputs)):
            x, y = inputs(train["windows"]), f(train["perturbation"])
            mu, sd = x.mean(0), x.std(0) + 1e-6
            xs = np.hstack([(x - mu) / sd, np.ones((len(x), 1))])
            reg = lam * np.eye(xs.shape[1])
            reg[-1, -1] = 0.0
            w = np.linalg.solve(xs.T @ xs + reg, xs.T @ y)
            xh = np.hstack([(inputs(heldout["windows"]) - mu) / sd, np.ones((len(heldout["windows"]), 1))])
            yh = f(heldout["perturbation"])
            sst = float(((yh - yh.mean()) ** 2).sum())
            row[key] = round(1 - float(((xh @ w - yh) ** 2).sum()) / max(sst, 1e-300), 3)
        out[name] = row
    return out


def consistency(a: dict, b: dict) -> dict:
    """Correlation of ``alpha*`` between two labellings of the same episodes (search seeds).

    Only the expert's *first* decision of each episode sees the same state in both runs
    (afterwards each run flies its own labels), so the comparison uses the decisions with
    identical windows.
    """
    same = {}
    for i, (e, p) in enumerate(zip(a["ep_seed"][a["episode"]], a["period"])):
        same[(int(e), int(p))] = i
    pairs = []
    for j, (e, p) in enumerate(zip(b["ep_seed"][b["episode"]], b["period"])):
        i = same.get((int(e), int(p)))
        if i is not None and np.array_equal(a["windows"][i], b["windows"][j]):
            pairs.append((i, j))
    if len(pairs) < 2:
        return {"pairs": len(pairs), "corr": None}
    ia, ib = (np.array(x) for x in zip(*pairs))
    ya, yb = a["alpha_star"][ia], b["alpha_star"][ib]
    per = [float(np.corrcoef(ya[:, k], yb[:, k])[0, 1]) if ya[:, k].std() > 0 and yb[:, k].std() > 0 else None
           for k in range(OUTPUTS)]
    return {
        "pairs": len(pairs),
        "corr": float(np.corrcoef(ya.ravel(), yb.ravel())[0, 1]),
        "corr_per_output": [None if c is None else round(c, 3) for c in per],
    }


def report(train: dict, heldout: dict | None = None, other: dict | None = None) -> dict:
    """Summary figures of a dataset: size, gain of alpha* over 0, spread, probe, consistency."""
    a = train["alpha_star"]
    out = {
        "labels": int(len(a)),
        "episodes": int(len(train["ep_seed"])),
        "lookahead_mse_ratio": float(train["mse_star"].mean() / max(train["mse_zero"].mean(), 1e-300)),
        "mean_abs_alpha_per_output": [round(float(v), 3) for v in np.abs(a).mean(0)],
        "std_alpha_per_output": [round(float(v), 3) for v in a.std(0)],
        "zero_labels_fraction": float(np.mean(np.all(a == 0, axis=1))),
        "expert_rmse_m_mean": float(train["ep_rmse_m"].mean()),
    }
    n_ep = len(train["ep_seed"])
    if n_ep >= 4:
        # held-out *episodes* of the same dataset (same paths, unseen seeds): the last quarter
        cut = n_ep - n_ep // 4
        first = train["episode"] < cut
        pick = lambda mask: {k: v[mask] for k, v in train.items() if k in LABEL_ARRAYS}  # noqa: E731
        out["ridge_probe_heldout_episodes"] = ridge_r2(pick(first), pick(~first))
    if heldout is not None:
        out["ridge_probe"] = ridge_r2(train, heldout)
        out["effectiveness_probe"] = effectiveness_probe(train, heldout)
    if other is not None:
        out["consistency"] = consistency(train, other)
    return out
