# PPO on MJS-ISM-v0 (rl-zoo3 format: rl_zoo3 train --algo ppo --env MJS-ISM-v0 --gym-packages mjs_env -conf agents/hyperparams/ppo.yml).
# Why these values: see docs/agents.md ("Hyperparameters").
MJS-ISM-v0:
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  n_envs: 8
  # Observation normalization matters: e, xi and x live on very different scales. Rewards are
  # normalized too (their magnitude spans 1e-6 to 1 per step between steady state and transient).
  normalize: "{'norm_obs': True, 'norm_reward': True, 'gamma': 0.995}"
  n_steps: 512
  batch_size: 256
  gamma: 0.995
  gae_lambda: 0.95
  n_epochs: 10
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
