r"""PPO that stays near an anchor policy: a behaviour-cloning term in every minibatch's loss.

PPO fine-tuned from the imitation regulator drifted (benchmarks/RESULTS.md: 2.09x worse than
alpha = 0 on nominal flight). :class:`AnchoredPPO` adds to SB3's PPO loss, on every minibatch
of every epoch, the term

.. math::

    L_\text{anchor} = c \; \frac{1}{12 B} \sum_{b=1}^{B} \lVert \mu_\theta(o_b) - \mu_a(o_b) \rVert^2

where :math:`\mu_\theta` is the actor (the GainTransformer: the Gaussian's mean),
:math:`\mu_a` the frozen anchor and :math:`o_b` the minibatch's observations (the states the
current policy visits, as in DAgger). For PPO's Gaussian with the state-independent std
:math:`\sigma` shared by both, :math:`\mathrm{KL}(\pi_\theta \Vert \pi_a) = \sum_j (\mu_j -
\mu_{a,j})^2 / 2\sigma_j^2`, so the term is the KL penalty toward the anchor at a fixed std
(:math:`c = 12 / 2\sigma^2` per sample gives it exactly). The anchor is

* ``"init"``: a frozen copy of the actor as it starts (the ``--init`` export: the imitation
  regulator), or
* ``"zero"``: alpha = 0, the certified fixed gains.

How it enters SB3's ``PPO.train`` without copying it: during :meth:`AnchoredPPO.train` the
policy's ``evaluate_actions`` records the minibatch's observations, and the optimizer's
``zero_grad`` (which SB3 calls once per minibatch, after the loss and before
``loss.backward()``) zeroes the gradients and then back-propagates :math:`L_\text{anchor}`, so
``loss.backward()`` accumulates onto it: the step (after SB3's gradient clipping) is that of
``loss + L_anchor``. Both are restored afterwards. ``tests/test_anchor.py`` pins the
behaviour: with a huge ``c`` the fine-tuned actor equals its anchor on a fixed batch, and
``c = 0`` is SB3's PPO bit for bit.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO

#: The anchors :meth:`AnchoredPPO.set_anchor` accepts.
ANCHORS = ("init", "zero")


class AnchoredPPO(PPO):
    """SB3's PPO plus the anchor term of the module docs (``anchor_coef = 0``: plain PPO)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        """As ``PPO``; the anchor is set afterwards with :meth:`set_anchor` (none at first)."""
        super().__init__(*args, **kwargs)
        self.anchor_coef = 0.0
        self.anchor_kind: str | None = None
        self.anchor_model: torch.nn.Module | None = None

    def _excluded_save_params(self) -> list[str]:
        """The anchor network is not saved in the zip (its kind and weight are)."""
        return [*super()._excluded_save_params(), "anchor_model"]

    def set_anchor(self, kind: str | None, coef: float) -> None:
        """Anchor the actor to ``kind`` (:data:`ANCHORS`) with weight ``coef`` (``>= 0``).

        ``"init"`` copies the actor as it is now (call it after loading ``--init``).

        Raises:
            ValueError: An unknown kind, a negative or non-finite weight, or a weight without a kind.
        """
        coef = float(coef)
        if not np.isfinite(coef) or coef < 0:
            raise ValueError(f"anchor_coef must be finite and >= 0, got {coef}")
        if kind is not None and kind not in ANCHORS:
            raise ValueError(f"anchor must be one of {ANCHORS} or none, got {kind!r}")
        if coef > 0 and kind is None:
            raise ValueError("anchor_coef > 0 needs an anchor ('init' or 'zero')")
        self.anchor_kind, self.anchor_coef = kind, coef
        self.anchor_model = None
        if kind == "init":
            self.anchor_model = copy.deepcopy(self.policy.gain_transformer).eval()
            for p in self.anchor_model.parameters():
                p.requires_grad_(False)

    def anchor_loss(self, obs: torch.Tensor) -> torch.Tensor:
        """:math:`\\frac{1}{12B}\\sum_b \\lVert\\mu_\\theta(o_b) - \\mu_a(o_b)\\rVert^2` (without ``c``)."""
        mean = self.policy.gain_transformer(self.policy.extract_features(obs, self.policy.features_extractor))
        if self.anchor_model is None:
            target = torch.zeros_like(mean)
        else:
            with torch.no_grad():
                target = self.anchor_model(obs)
        return torch.mean((mean - target) ** 2)

    def train(self) -> None:
        """SB3's PPO update with the anchor term in every minibatch's gradient."""
        if self.anchor_coef <= 0:
            super().train()
            return
        policy, optimizer = self.policy, self.policy.optimizer
        evaluate_actions, zero_grad = policy.evaluate_actions, optimizer.zero_grad
        pending: list[torch.Tensor] = []
        losses: list[float] = []

        def recording_evaluate_actions(obs: torch.Tensor, actions: torch.Tensor):
            pending[:] = [obs]
            return evaluate_actions(obs, actions)

        def anchored_zero_grad(set_to_none: bool = True) -> None:
            zero_grad(set_to_none=set_to_none)
            if pending:
                loss = self.anchor_coef * self.anchor_loss(pending.pop())
                loss.backward()
                losses.append(float(loss.detach()))

        policy.evaluate_actions = recording_evaluate_actions
        optimizer.zero_grad = anchored_zero_grad
        try:
            super().train()
        finally:
            del policy.evaluate_actions
            del optimizer.zero_grad
        if losses:
            self.logger.record("train/anchor_loss", float(np.mean(losses)))
