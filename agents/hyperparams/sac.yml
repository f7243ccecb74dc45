# SAC on MJS-ISM-v0 (rl-zoo3 format). Off-policy: far fewer env steps per second than PPO on our
# 2-core machine, but more sample-efficient. Observations normalized, rewards not (SAC's entropy
# temperature adapts to the reward scale).
# Measured 2026-12-16 (docs/offpolicy.md, one training seed): these settings do not converge within 100k
# steps (best validation cost at 10k, 11.5x jump-lq, then 70-200x); target_entropy -3 did not help.
MJS-ISM-v0:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  n_envs: 1
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0)"
