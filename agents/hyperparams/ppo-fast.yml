# Fast PPO on MJS-ISM-v0: 1M steps on 256 batched envs, torch on 2 threads. For `mjs-ism train` only:
#   mjs-ism train --hyperparams agents/hyperparams/ppo-fast.yml --eval-freq 0 --out runs/ppo-fast
# `vec_env: batched` and `torch_threads` are ours, not rl-zoo3's: the 256 copies are stepped in one batched
# call (agents.vec_env.MJSISMSB3VecEnv), and torch runs the updates on 2 threads (the weights are the same
# bit for bit as on one: docs/agents.md, "Fast PPO").
# ppo-fast-64.yml with the rollout reshaped: 256 envs x 32 steps = the same 8,192 transitions per update,
# minibatches of 1,024 (8 per epoch), 10 epochs, 1M env steps; collecting 256 copies at a time costs a
# quarter of 64 per env step. Chosen on validation seeds 2,000,000..2,000,019 (seed 0, final model: 1.45x
# jump-lq, ppo-fast-64.yml 1.63x) among the probes of docs/agents.md ("Fast PPO"), before any test score.
# Test seeds, training seeds 0, 1000, .., 4000 x 1M steps, final models: see docs/agents.md, "Fast PPO".
MJS-ISM-v0:
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  n_envs: 256
  vec_env: batched
  torch_threads: 2
  normalize: '{''norm_obs'': True, ''norm_reward'': True, ''gamma'': 0.98}'
  n_steps: 32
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
