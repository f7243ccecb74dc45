# TD3 as td3-expert.yml with layer-normalized hidden layers: every hidden layer of the actor and of both
# critics is Linear -> LayerNorm (no learned gain or bias) -> ReLU (`activation_fn=LayerNormReLU`, ours:
# agents.layers). Normalized hidden features are one of the off-policy literature's remedies for critic
# error. For `mjs-ism train` only:
#   mjs-ism train --algo td3 --hyperparams agents/hyperparams/td3-ln.yml --out runs/td3-ln
# Chosen on validation seeds 2,000,000..2,000,019 before any test score of this file: training seeds 0 and
# 1000, final models 1.031x and 1.040x jump-lq against td3-expert.yml's 1.666x and 1.519x (docs/offpolicy.md,
# "Layer norm"). Measured there (python -m benchmarks.offpolicy_seeds --algo td3 --hyperparams this file):
# final models of training seeds 0, 1000, .., 4000 at 200k steps on the test seeds, median 1.044x jump-lq
# (1.010-1.067x; td3-expert.yml 1.483x); 92-172 s a run on a 2-core machine, partly loaded.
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
  expert_warmup: 'jump-lq:5000:0.1'
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=LayerNormReLU)"
