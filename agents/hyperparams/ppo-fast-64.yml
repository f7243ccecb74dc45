# The first fast PPO (ppo-fast.yml until 2026-12-21; the sweeps' `ppo-fast` and the README's figures of it):
# 1M steps on 64 batched envs, about 80 s of one core measured (over the 60 s floor). For `mjs-ism train` only:
#   mjs-ism train --hyperparams agents/hyperparams/ppo-fast-64.yml --eval-freq 0 --out runs/ppo-fast-64
# `vec_env: batched` is ours, not rl-zoo3's: the 64 copies are stepped in one batched call
# (agents.vec_env.MJSISMSB3VecEnv); rl-zoo3 would hand the key to PPO, which refuses it.
# The values of agents/hyperparams/ppo-tuned-lin.yml (study 'tune-ppo', docs/tuning.md) with the rollout and
# the minibatch scaled up: 64 envs x 128 steps = 8,192 transitions per update, minibatches of 1,024 (8 per
# epoch), 10 epochs, 1M env steps. Chosen on validation seeds 2,000,000..2,000,019 (seed 0, final model)
# among the short probes of docs/agents.md ("Fast PPO"), before any test score of this file.
# Test seeds, training seeds 0, 1000, .., 4000 x 1M steps, final models: median 1.47x jump-lq [IQR 1.40, 1.69]
# (ppo-tuned-lin.yml: 1.64x at 300k steps on 8 envs); 89.6 s wall, 80 s of learn, idle (docs/agents.md, "Fast PPO").
# The Adam is the fused one (torch >= 2.4; the same update in fewer kernels); `--params "policy_kwargs=..."`
# without optimizer_kwargs gives the file of 2026-12-20 (the same ratios to within 0.03).
MJS-ISM-v0:
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  n_envs: 64
  vec_env: batched
  normalize: '{''norm_obs'': True, ''norm_reward'': True, ''gamma'': 0.98}'
  n_steps: 128
  batch_size: 1024
  gamma: 0.98
  gae_lambda: 0.99
  n_epochs: 10
  learning_rate: lin_5.0e-4
  clip_range: 0.3
  ent_coef: 6.994312984712314e-07
  vf_coef: 0.6417109677248211
  max_grad_norm: 2.0
  policy_kwargs: dict(net_arch=dict(pi=[32, 32], vf=[32, 32]), log_std_init=-0.14609242971301195, optimizer_kwargs=dict(fused=True))
