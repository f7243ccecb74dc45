# TD3 on MJS-ISM-v0 (rl-zoo3 format). Gaussian exploration noise of 0.1 (in action units).
# Measured 2026-12-16 (docs/offpolicy.md, one training seed): these settings do not converge within 100k
# steps (best validation cost at 10k, 17.9x jump-lq, then 100-350x; 250k: still 50-130x); gamma 0.995,
# learning_rate 1e-4, net_arch [256, 256], learning_starts 1000 and normalize False did not help.
MJS-ISM-v0:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  n_envs: 1
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  noise_type: 'normal'
  noise_std: 0.1
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[64, 64])"
