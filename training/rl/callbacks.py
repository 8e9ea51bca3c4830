"""stable-baselines3 callbacks of ``quadgain-train-sb3``: held-out evaluation, export, progress."""

from __future__ import annotations

import pathlib
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import VecEnv

from training.export import export


class HeldOutEvalCallback(EvalCallback):
    """``EvalCallback`` that reseeds the held-out env before each evaluation (same episodes).

    SB3's plain ``EvalCallback`` (and RL Zoo's) continues the eval env's seed streams, so each
    evaluation flies other episodes.
    """

    def __init__(self, eval_env: VecEnv, eval_seed: int, **kwargs: Any) -> None:
        """Args are ``EvalCallback``'s plus ``eval_seed`` (master seed of eval env 0)."""
        super().__init__(eval_env, **kwargs)
        self.eval_seed = int(eval_seed)

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.eval_seed)
        return super()._on_step()


class ExportBestCallback(BaseCallback):
    """On a new best eval reward, export the actor to ``<dir>/regulator``."""

    def __init__(self, directory: pathlib.Path) -> None:
        """Args: directory: where ``regulator/`` is written."""
        super().__init__()
        self.directory = directory

    def _on_step(self) -> bool:
        export(self.model.policy.gain_transformer, self.directory / "regulator")
        return True


class TqdmCallback(BaseCallback):
    """A tqdm bar over environment steps (SB3's own bar needs ``rich``)."""

    def __init__(self, total: int) -> None:
        """Args: total: ``n_timesteps``."""
        super().__init__()
        self.total = total
        self.bar: Any = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, unit="step", dynamic_ncols=True, mininterval=2.0)

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()
