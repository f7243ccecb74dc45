# SAC as sac-log.yml, its 5,000 warm-up steps acting as jump-lq plus Gaussian noise of std 0.1
# (normalized action units) instead of uniformly at random (`expert_warmup`, our key: agents.expert_warmup):
# the replay buffer starts with a good policy's transitions and their neighbourhood. For `mjs-ism train` only:
#   mjs-ism train --algo sac --hyperparams agents/hyperparams/sac-expert.yml --out runs/sac-expert
# Chosen on validation seeds (docs/offpolicy.md, "Expert warm-up"). Measured there (python -m benchmarks.offpolicy_seeds
# --algo sac --hyperparams this file): final models of training seeds 0, 1000, .., 4000 at 200k steps on the
# test seeds, median 1.14x jump-lq (1.08-1.29x); 141-225 s a run on a loaded 2-core machine.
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
  expert_warmup: 'jump-lq:5000:0.1'
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0)"
