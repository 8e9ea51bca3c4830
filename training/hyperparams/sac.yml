# SAC hyper-parameters in RL Zoo's layout (rl-baselines3-zoo hyperparams/sac.yml), read as they
# are by quadgain-train-sb3 --algo sac and by the stock Zoo (python -m rl_zoo3.train --algo sac
# --env quadgain/Track-v0 --gym-packages quadgain -conf training/hyperparams/sac.yml).
# The env id's entry holds SB3 SAC constructor arguments (learning_rate, buffer_size,
# batch_size, ent_coef, gamma, tau, train_freq, gradient_steps, learning_starts, ...) beside
# n_envs, n_timesteps, policy (its dotted import path), policy_kwargs and env_kwargs; as in
# ppo.yml:
#   * policy_kwargs is a YAML mapping, never eval'd. Its keys are GainTransformerSACPolicy's
#     (model, model_seed, head_init_scale, critic_arch) plus SACPolicy's (log_std_init,
#     n_critics, ...); net_arch / use_sde / share_features_extractor are fixed by the policy
#     (the actor is the GainTransformer, the critics are critic_arch MLPs).
#   * env_kwargs are env keyword arguments over the registered id's kwargs; the `train_sb3:`
#     section holds what only quadgain-train-sb3 reads (eval_freq / checkpoint_freq /
#     n_eval_episodes in environment steps over all envs).
# learning_rate accepts the Zoo's "lin_<x>"; ent_coef the Zoo's 'auto' / 'auto_<init>' / a float;
# train_freq an int (vec-env steps) or [n, "episode"].
# Override any entry on the command line: --hyperparams n_timesteps:20000 n_envs:4

quadgain/Track-v0:
  policy: training.rl.policies.GainTransformerSACPolicy
  n_envs: 8
  n_timesteps: 40960        # the measured run of benchmarks/RESULTS.md (~20 min on 2 loaded cores)
  # the PPO entry's training distribution (ppo.yml), so the two held-out reports compare
  # the PPO entry's distribution: the training split, held-out env on the validation split
  # (the SAC runs of benchmarks/RESULTS.md predate it: they used the five EuRoC paths,
  # perturbation 0.25, wind_scale [0.5, 4], 400-step episodes; RESULTS.md gives the override)
  env_kwargs:
    distribution: train
    max_episode_steps: 400
  learning_rate: !!float 3e-4
  buffer_size: 100000         # > n_timesteps: nothing is evicted in the measured run
  batch_size: 128            # 0.25 s per update on the shared 2 cores (256: 0.35 s)
  learning_starts: 1000       # uniform-random alpha for the first 1000 steps (SB3's warm-up)
  gamma: 0.98
  tau: 0.02
  train_freq: 1               # one vec-env step = n_envs transitions ...
  gradient_steps: 1           # ... then 1 update: each transition is sampled ~16 times on average
  ent_coef: auto_0.05         # learned, started at 0.05 (SB3's 'auto' starts at 1.0)
  target_entropy: auto        # -12 (minus the action dimension)
  policy_kwargs:
    model: {}                 # Table 2 (W=16, d=64, 4 heads, 3 layers, FFN 256)
    model_seed: 0
    head_init_scale: 0.01     # alpha starts ~0: the tuned fixed gains
    log_std_init: -1.5        # pre-tanh std ~0.22 (= PPO's initial exploration in alpha units)
    critic_arch: [256, 256]   # SB3 SAC's default Q-network

train_sb3:
  quadgain/Track-v0:
    eval_env_kwargs:
      distribution: validation
    eval_freq: 8192
    n_eval_episodes: 8
    checkpoint_freq: 16384
