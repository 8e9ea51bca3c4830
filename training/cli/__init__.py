"""The command lines of the training package, one module per command.

Each is a ``[project.scripts]`` entry point (``pyproject.toml``) and runs as
``python -m training.cli.<module>`` in a checkout without installing:

| command | module | what |
|---|---|---|
| ``quadgain-label`` | :mod:`training.cli.label` | oracle labels -> ``.npz`` dataset; ``--report``; ``--ray`` |
| ``quadgain-imitate`` | :mod:`training.cli.imitate` | imitation + DAgger, resume, export |
| ``quadgain-eval-regulators`` | :mod:`training.cli.evaluate` | RMSE ratio against alpha = 0 of the oracle and of exports |
| ``quadgain-export`` | :mod:`training.cli.export` | random export, Rust parity fixtures, the actor of an SB3 zip |
| ``quadgain-train-sb3`` | :mod:`training.cli.train_sb3` | PPO / SAC with stable-baselines3 |
| ``quadgain-rllib-ppo`` | :mod:`training.cli.rllib_ppo` | PPO on RLlib (Ray) |
| ``quadgain-study`` | :mod:`training.cli.study` | the evaluation study in one process or on Ray |
| ``quadgain-make-regulator`` | :mod:`training.cli.make_regulator` | the shipped regulator end to end (``make regulator``) |
| ``quadgain-figures`` | :mod:`training.figures` | the study's figures (its own module: numpy + matplotlib only, ``make demo``) |
"""
