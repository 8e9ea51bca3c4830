"""One SB3 ``VecEnv`` over several ``QuadgainVecEnv`` batches: a share of nominal flight in RL.

PPO and SAC fine-tuned on the perturbed, windy training split alone drift toward gains that
help in hard episodes and cost on calm flight (benchmarks/RESULTS.md: PPO from imitation 2.09x
on nominal). ``train_sb3``'s ``nominal_share`` (:mod:`training.rl.train`) gives that share of
the ``n_envs`` envs to **nominal flight on the training paths**: the training split's EuRoC
paths (MH_01_easy, V1_02_medium, V2_02_medium) as shipped, no perturbation, the preset
disturbance (``NOMINAL_TRAIN_KWARGS``). The validation and test EuRoC paths (V1_01_easy,
V2_03_difficult) are never flown in training.

:class:`MixedVecEnv` concatenates the parts in order: env ``i`` of the whole is env ``i -
offset_k`` of part ``k``; :meth:`MixedVecEnv.seed` seeds part ``k`` with ``seed + offset_k``,
so env ``i`` is still seeded ``seed + i`` (the seeding rule of ``QuadgainVecEnv``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

#: nominal flight on the training split's EuRoC paths (never a validation or test path)
NOMINAL_TRAIN_KWARGS: dict[str, Any] = {
    "distribution": None,
    "scenarios": ["MH_01_easy", "V1_02_medium", "V2_02_medium"],
    "perturbation": 0.0,
    "wind_scale": 1.0,
}


class MixedVecEnv(VecEnv):
    """The concatenation of VecEnvs with the same spaces (see the module docs)."""

    def __init__(self, parts: Sequence[VecEnv]) -> None:
        """Args: parts: the batches, in order (the same observation and action spaces).

        Raises:
            ValueError: No parts, or parts with other spaces.
        """
        if not parts:
            raise ValueError("MixedVecEnv needs at least one part")
        first = parts[0]
        for p in parts[1:]:
            if p.observation_space != first.observation_space or p.action_space != first.action_space:
                raise ValueError("MixedVecEnv parts must share their observation and action spaces")
        self.parts = list(parts)
        self.offsets = np.cumsum([0] + [p.num_envs for p in self.parts]).tolist()
        super().__init__(self.offsets[-1], first.observation_space, first.action_space)

    def _split(self, indices: VecEnvIndices) -> list[tuple[VecEnv, list[int]]]:
        """``indices`` of the whole -> per part, its own indices (parts with none left out)."""
        idx = list(range(self.num_envs)) if indices is None else (
            [int(indices)] if np.isscalar(indices) else [int(i) for i in indices])
        out = []
        for k, p in enumerate(self.parts):
            own = [i - self.offsets[k] for i in idx if self.offsets[k] <= i < self.offsets[k + 1]]
            if own:
                out.append((p, own))
        return out

    def reset(self) -> np.ndarray:
        """Reset every part; the observations and ``reset_infos`` concatenated."""
        obs = np.concatenate([p.reset() for p in self.parts])
        self.reset_infos = [info for p in self.parts for info in p.reset_infos]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Hand each part its rows of ``actions``."""
        actions = np.asarray(actions)
        for k, p in enumerate(self.parts):
            p.step_async(actions[self.offsets[k]:self.offsets[k + 1]])

    def step_wait(self) -> VecEnvStepReturn:
        """Step every part; observations, rewards, dones and infos concatenated in order."""
        results = [p.step_wait() for p in self.parts]
        self.reset_infos = [info for p in self.parts for info in p.reset_infos]
        return (np.concatenate([r[0] for r in results]), np.concatenate([r[1] for r in results]),
                np.concatenate([r[2] for r in results]), [i for r in results for i in r[3]])

    def close(self) -> None:
        """Close every part."""
        for p in self.parts:
            p.close()

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Part ``k`` seeded ``seed + offset_k`` (env ``i`` of the whole: ``seed + i``)."""
        out: list[int | None] = []
        for k, p in enumerate(self.parts):
            out += p.seed(None if seed is None else seed + self.offsets[k])
        return out

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Each selected env's attribute, in order."""
        return [v for p, own in self._split(indices) for v in p.get_attr(attr_name, own)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set on every part that holds a selected env."""
        for p, own in self._split(indices):
            p.set_attr(attr_name, value, None if len(own) == p.num_envs else own)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        """Call on each selected env, in order."""
        return [v for p, own in self._split(indices)
                for v in p.env_method(method_name, *method_args, indices=own, **method_kwargs)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """Per selected env."""
        return [v for p, own in self._split(indices) for v in p.env_is_wrapped(wrapper_class, own)]
