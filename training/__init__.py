"""Training of the regulator network (Table 2): data, imitation, RL, scale-out, the study's figures.

Importing the package imports nothing else: each part brings its own dependencies (torch and
stable-baselines3 for :mod:`training.model` and :mod:`training.rl`, Ray for
:mod:`training.distributed.rllib_ppo`, numpy and matplotlib only for :mod:`training.figures`).
The modules, by concern (``training/README.md`` has the details):

| module | what |
|---|---|
| :mod:`training.model` | ``GainTransformer``, the Table-2 network in PyTorch |
| :mod:`training.export` | its safetensors + JSON export for the Rust forward pass, and back |
| :mod:`training.files` | atomic writes, errors naming a file's field |
| :mod:`training.data` | the label dataset format, oracle labels (single process or Ray), its report |
| :mod:`training.imitate` | supervised imitation with DAgger rounds, exact resume |
| :mod:`training.evaluate` | RMSE ratio against alpha = 0 of the oracle and of exports |
| :mod:`training.rl` | stable-baselines3 PPO / SAC: policies, algorithms, hyper-parameters, callbacks, held-out report |
| :mod:`training.distributed` | Ray tasks with resumable shards; PPO on RLlib |
| :mod:`training.study` | the evaluation study's flights in one process or on Ray |
| :mod:`training.figures` | the study's figures (numpy + matplotlib only) |
| :mod:`training.cli` | the command lines (``quadgain-label``, ``quadgain-imitate``, ...; ``[project.scripts]``) |
"""
