# PPO hyper-parameters for training/train_sb3.py, in RL Zoo's layout (rl-baselines3-zoo
# hyperparams/ppo.yml): one entry per env id, SB3 constructor arguments beside n_envs,
# n_timesteps, policy and policy_kwargs. Differences from the Zoo:
#   * policy_kwargs is a YAML mapping (the Zoo also accepts a "dict(...)" string that it eval()s;
#     we never eval). Its keys are GainTransformerPolicy's (model, model_seed, head_init_scale,
#     critic_arch) plus ActorCriticPolicy's (log_std_init, activation_fn is not settable here).
#   * env_kwargs (the Zoo takes them on the command line) are QuadgainVecEnv keyword arguments,
#     applied over the registered id's kwargs; eval_freq / checkpoint_freq / n_eval_episodes
#     are in environment steps summed over all envs.
# learning_rate / clip_range accept the Zoo's "lin_<x>" (linear decay from x to 0).
# Override any entry on the command line: --hyperparams n_timesteps:20000 n_envs:4

quadgain/Track-v0:
  policy: GainTransformerPolicy
  n_envs: 8
  n_timesteps: 122880        # 60 updates; the measured run of benchmarks/RESULTS.md
  # the regulator's training distribution (rust/env/src/distribution.rs, training/README.md):
  # EuRoC + synthetic paths, perturbation +-25 %, wind 0.5-4x, motor faults; PPO learns on the
  # training split and is evaluated (EvalCallback, heldout.json) on the validation split, whose
  # paths and seeds it never flies; the test split is left to training/evaluate.py, where the
  # oracle flies the same episodes.
  env_kwargs:
    distribution: train
    max_episode_steps: 400    # the distribution's episodes are 12 s (240 steps): they end first
  eval_env_kwargs:
    distribution: validation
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
  eval_freq: 8192
  n_eval_episodes: 8
  checkpoint_freq: 16384
  policy_kwargs:
    model: {}                 # Table 2 (W=16, d=64, 4 heads, 3 layers, FFN 256)
    model_seed: 0
    head_init_scale: 0.01     # alpha starts ~0: the tuned fixed gains
    log_std_init: -1.5        # exploration std ~0.22 in alpha units
    critic_arch: [64, 64]
