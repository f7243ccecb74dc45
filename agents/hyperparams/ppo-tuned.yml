# PPO on MJS-ISM-v0, tuned by `mjs-ism tune` (Optuna TPE, agents/tune.py); rl-zoo3 format:
#   mjs-ism train --algo ppo --hyperparams THIS_FILE   or   rl_zoo3 train --algo ppo --env MJS-ISM-v0 --gym-packages mjs_env -conf THIS_FILE
# study 'tune-ppo': 13 trials complete, 17 pruned, 0 failed (median pruner), 150000 env steps per trial, sampler seed 0
# best: trial 12, mean cost 0.371288 of its final model on the 10 validation seeds 2000000..2000009
# wall time of this call 2175 s; written 2026-12-16 18:20 UTC
# command: mjs-ism tune --algo ppo --trials 30 --timesteps 150000 --seed 0 --timeout 2400 --out agents/hyperparams/ppo-tuned.yml --json runs/tune-ppo.json
# n_timesteps is the per-trial budget the values were tuned at; train longer with --timesteps.
MJS-ISM-v0:
  n_timesteps: 150000.0
  policy: MlpPolicy
  n_envs: 8
  normalize: '{''norm_obs'': True, ''norm_reward'': True, ''gamma'': 0.98}'
  n_steps: 128
  batch_size: 64
  gamma: 0.98
  gae_lambda: 0.99
  n_epochs: 10
  learning_rate: 0.0005018659860508308
  clip_range: 0.3
  ent_coef: 6.994312984712314e-07
  vf_coef: 0.6417109677248211
  max_grad_norm: 2.0
  policy_kwargs: dict(net_arch=dict(pi=[32, 32], vf=[32, 32]), log_std_init=-0.14609242971301195)
