# SAC on MJS-ISM-v0 trained on a log-compressed reward, raw observations, 32 batched envs. For
# `mjs-ism train` only (`reward_transform` and `vec_env` are our keys, not rl-zoo3's):
#   mjs-ism train --algo sac --hyperparams agents/hyperparams/sac-log.yml --out runs/sac-log
# Why: as agents/hyperparams/td3-log.yml (docs/offpolicy.md). One gradient step per 32 env steps:
# 200k env steps are 6.1k gradient steps, too few for SAC's default rate of 3e-4 (training seed 0:
# test 3.84x jump-lq, validation still 3,460x at 60k steps); 1e-3 gave 3.04x (2.9x on validation at 60k).
# Measured (docs/offpolicy.md; python -m benchmarks.offpolicy_seeds --algo sac --hyperparams this file):
# final models of training seeds 0, 1000, 2000, 3000 on the test seeds 3.04, 1.52, 2.04, 2.30x jump-lq,
# median 2.17x (the issue's floor of 1.5x is not met); 280-460 s a run under load 5-10 on 2 cores.
MJS-ISM-v0:
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  n_envs: 32
  vec_env: batched
  reward_transform: 'log1p:1e4'
  normalize: False
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0)"
