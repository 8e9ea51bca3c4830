"""The anchor term of the RL fine-tuning (training/rl/anchor.py).

With a huge weight the fine-tuned actor stays equal to its anchor on a fixed batch (within a
tolerance set by Adam's step size, not by one machine's rounding); with weight 0 the same run
moves the actor away, and is SB3's PPO bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from training.model import ModelConfig  # noqa: E402
from training.rl.anchor import AnchoredPPO  # noqa: E402
from training.rl.policies import GainTransformerPolicy  # noqa: E402

SMALL = {"window": 8, "d_model": 16, "heads": 2, "layers": 1, "ffn": 32}
# Adam moves every parameter by about the learning rate per step whatever the loss's scale, so
# the anchored actor stays on its anchor up to an oscillation set by the step size: a small one
# here (measured: max |d alpha| 0.009 anchored against 0.16 free after 256 steps at 2e-5)
KW = {"n_steps": 32, "batch_size": 32, "n_epochs": 4, "learning_rate": 2e-5, "gamma": 0.98,
      "policy_kwargs": {"model": SMALL, "head_init_scale": 1.0, "log_std_init": -1.0}}


def _venv():
    from quadgain.sb3 import QuadgainVecEnv

    return QuadgainVecEnv(num_envs=2, seed=0, num_threads=1, window=8, distribution="train", max_episode_steps=40)


_BATCH: list[torch.Tensor] = []


def _batch() -> torch.Tensor:
    """A fixed batch of states the training envs visit: 64 windows of the first 32 periods of
    both envs flown at alpha = 0 (the anchor term acts on visited states, not on random inputs)."""
    if not _BATCH:
        venv = _venv()
        obs, windows = venv.reset(), []
        for _ in range(32):
            windows.append(obs.copy())
            venv.step_async(np.zeros((2, 12), dtype=np.float32))
            obs = venv.step_wait()[0]
        _BATCH.append(torch.from_numpy(np.concatenate(windows)))
    return _BATCH[0]


def _fine_tune(cls, coef: float | None):
    model = cls(GainTransformerPolicy, _venv(), seed=0, device="cpu", verbose=0, **KW)
    with torch.no_grad():
        before = model.policy.gain_transformer(_batch()).clone()
    if coef is not None:
        model.set_anchor("init", coef)
    model.learn(total_timesteps=256)
    with torch.no_grad():
        after = model.policy.gain_transformer.eval()(_batch())
    return model, before, after


def test_huge_anchor_weight_keeps_the_actor_at_its_anchor() -> None:
    """c = 1e4: max |alpha - alpha_anchor| on a fixed batch of visited states stays below 0.03
    after 256 steps (32 Adam steps), while the unanchored run moves it more than 3x that."""
    _, before, anchored = _fine_tune(AnchoredPPO, 1e4)
    _, before_free, free = _fine_tune(AnchoredPPO, 0.0)
    assert torch.equal(before, before_free)
    drift_anchored = float((anchored - before).abs().max())
    drift_free = float((free - before).abs().max())
    assert drift_anchored < 0.03, drift_anchored
    assert drift_free > 3 * drift_anchored and drift_free > 0.05, (drift_free, drift_anchored)


def test_zero_weight_is_plain_ppo_bit_for_bit() -> None:
    from stable_baselines3 import PPO

    _, _, a = _fine_tune(AnchoredPPO, 0.0)
    _, _, b = _fine_tune(PPO, None)
    assert torch.equal(a, b)


def test_zero_anchor_pulls_toward_fixed_gains_and_logs(tmp_path) -> None:
    """The "zero" anchor: a huge weight drives alpha toward 0 (the certified fixed gains);
    the anchor loss is logged; bad settings are refused by name; the anchor is not saved."""
    from stable_baselines3.common.logger import configure

    model = AnchoredPPO(GainTransformerPolicy, _venv(), seed=0, device="cpu", verbose=0,
                        **{**KW, "learning_rate": 1e-3})
    model.set_logger(configure(str(tmp_path), ["csv"]))
    with torch.no_grad():
        start = float(model.policy.gain_transformer(_batch()).abs().mean())
    model.set_anchor("zero", 1e4)
    model.learn(total_timesteps=128)
    with torch.no_grad():
        end = float(model.policy.gain_transformer.eval()(_batch()).abs().mean())
    assert end < 0.75 * start, (start, end)  # measured 0.59 -> 0.34 in 16 Adam steps
    model.logger.close()
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    assert "train/anchor_loss" in header
    for kind, coef, match in (("nope", 1.0, "anchor must be"), ("init", -1.0, ">= 0"), (None, 1.0, "needs an anchor")):
        with pytest.raises(ValueError, match=match):
            model.set_anchor(kind, coef)
    model.save(tmp_path / "anchored")
    assert "anchor_model" in model._excluded_save_params()
    assert AnchoredPPO.load(tmp_path / "anchored", device="cpu").anchor_coef == 1e4
