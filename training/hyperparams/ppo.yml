# PPO hyper-parameters in RL Zoo's layout (rl-baselines3-zoo hyperparams/ppo.yml), read as they
# are by quadgain-train-sb3 and by the stock Zoo:
#   quadgain-train-sb3 --out runs/ppo
#   python -m rl_zoo3.train --algo ppo --env quadgain/Track-v0 --gym-packages quadgain \
#       -conf training/hyperparams/ppo.yml --eval-env-kwargs distribution:"'validation'"
# The env id's entry holds only what the Zoo reads: SB3 constructor arguments beside n_envs,
# n_timesteps, policy (the policy's dotted import path) and policy_kwargs / env_kwargs.
#   * policy_kwargs is a YAML mapping (the Zoo also accepts a "dict(...)" string that it eval()s;
#     quadgain-train-sb3 never evals). Its keys are GainTransformerPolicy's (model, model_seed,
#     head_init_scale, critic_arch) plus ActorCriticPolicy's (log_std_init; activation_fn is not
#     settable here).
#   * env_kwargs are keyword arguments of the env (QuadgainVecEnv for quadgain-train-sb3,
#     gymnasium.make for the Zoo), applied over the registered id's kwargs.
# learning_rate / clip_range accept the Zoo's "lin_<x>" (linear decay from x to 0).
# What only quadgain-train-sb3 does (the held-out evaluation env and its reseeded episodes,
# checkpoints) is under `train_sb3:` below, which the Zoo never reads; eval_freq /
# checkpoint_freq / n_eval_episodes are in environment steps summed over all envs.
# Override any entry on the command line: --hyperparams n_timesteps:20000 n_envs:4

quadgain/Track-v0:
  policy: training.rl.policies.GainTransformerPolicy
  n_envs: 8
  n_timesteps: 122880        # 60 updates; the measured run of benchmarks/RESULTS.md
  # the regulator's training distribution (rust/env/src/distribution.rs, training/README.md):
  # EuRoC + synthetic paths, perturbation +-25 %, wind 0.5-4x, motor faults; PPO learns on the
  # training split and is evaluated (EvalCallback, heldout.json) on the validation split, whose
  # paths and seeds it never flies; the test split is left to quadgain-eval-regulators, where
  # the oracle flies the same episodes.
  env_kwargs:
    distribution: train
    max_episode_steps: 400    # the distribution's episodes are 12 s (240 steps): they end first
  n_steps: 256                # per env: 2048 samples per update with 8 envs
  batch_size: 256
  n_epochs: 5
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: !!float 3e-4 # 1e-4 barely moved alpha in 41k steps (RESULTS.md)
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    model: {}                 # Table 2 (W=16, d=64, 4 heads, 3 layers, FFN 256)
    model_seed: 0
    head_init_scale: 0.01     # alpha starts ~0: the tuned fixed gains
    log_std_init: -1.5        # exploration std ~0.22 in alpha units
    critic_arch: [64, 64]

train_sb3:
  quadgain/Track-v0:
    eval_env_kwargs:
      distribution: validation
    eval_freq: 8192
    n_eval_episodes: 8
    checkpoint_freq: 16384
