"""Reinforcement learning with stable-baselines3, the GainTransformer as the actor.

:mod:`~training.rl.policies` (PPO / SAC policies), :mod:`~training.rl.algos` (what differs
between the algorithms; a saved model's actor), :mod:`~training.rl.hyperparams` (RL Zoo's YAML
layout, overrides), :mod:`~training.rl.callbacks` (held-out evaluation, export, progress),
:mod:`~training.rl.heldout` (the held-out report flown in Rust) and :mod:`~training.rl.train`
(the run). The command line is ``quadgain-train-sb3``.
"""
