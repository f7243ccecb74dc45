# TQC (sb3-contrib: SAC with truncated quantile critics, 2 critics x 25 quantiles, the top 2 of each
# dropped from the target against overestimation) on sac-expert.yml's recipe: log-compressed training
# reward, raw observations, 32 batched envs, the 5,000 warm-up steps acting as jump-lq plus noise of std
# 0.1 (`expert_warmup`, agents.expert_warmup), 200k env steps. For `mjs-ism train` only:
#   mjs-ism train --algo tqc --out runs/tqc
# Chosen on validation seeds: one probe on SAC's worst training seed (4000) before any test score of TQC
# (docs/offpolicy.md, "TQC"). Measured there (python -m benchmarks.offpolicy_seeds --algo tqc --hyperparams
# this file): final models of training seeds 0, 1000, .., 4000 at 200k steps on the test seeds, median
# 1.099x jump-lq (1.076-1.131x; sac-expert.yml 1.143x); 285-517 s a run on a loaded 2-core machine.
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
  top_quantiles_to_drop_per_net: 2
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0, n_quantiles=25, n_critics=2)"
