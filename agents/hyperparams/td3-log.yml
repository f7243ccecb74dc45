# TD3 on MJS-ISM-v0 trained on a log-compressed reward, raw observations, 32 batched envs. For
# `mjs-ism train` only (`reward_transform` and `vec_env` are our keys, not rl-zoo3's):
#   mjs-ism train --algo td3 --hyperparams agents/hyperparams/td3-log.yml --out runs/td3-log
# Why (docs/offpolicy.md): the env's per-step reward spans about 1e-6..1 and the critic must resolve
# about 1e-4 on returns up to about 100; -log(1 + 1e4 step_cost) is of order one over that range.
# Running observation normalization is dominated by the random warm-up and the early bad policies, so
# near the reference the networks saw inputs of order 1e-3: the raw observations (of order one) are used.
# 32 envs stepped in one batched call, one gradient step per 32 env steps with minibatches of 1024
# (on 1 core a 1024-minibatch step costs about as much as a 256 one): 200k env steps are 6.1k
# gradient steps, a few minutes on a loaded 2-core machine.
# Measured (docs/offpolicy.md; python -m benchmarks.offpolicy_seeds --algo td3 --hyperparams this file):
# final models of training seeds 0, 1000, .., 4000 on the test seeds 1.79, 2.59, 18.3, 2.16, 121x jump-lq,
# median 2.59x (the issue's floor of 1.5x is not met); 180-353 s a run under load 5-10 on 2 cores.
MJS-ISM-v0:
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  n_envs: 32
  vec_env: batched
  reward_transform: 'log1p:1e4'
  normalize: False
  noise_type: 'normal'
  noise_std: 0.1
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 1024
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[64, 64])"
