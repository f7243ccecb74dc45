# Smoke test of the sweep machinery (minutes on 2 cores): tiny budgets, short episodes, 2 seeds.
# Its numbers mean nothing about the agents; configs/sweep-default.yaml is the study.
name: quick
output: runs/sweep-quick
train:
  scenario: default
  seeds: [0, 1000]
  max_episode_steps: 100          # 1 s episodes (the env's default is 1000 = 10 s)
  eval_freq: 256
  eval_episodes: 2
  expert: ism
  bc_episodes: 2
  bc_epochs: 2
  agents:
    - {label: ppo, algo: ppo, start: scratch, timesteps: 512, n_envs: 2,
       params: {n_steps: 64, batch_size: 64, n_epochs: 2}}
    - {label: bc, algo: ppo, start: bc, timesteps: 0}
    - {label: bc+ppo, algo: ppo, start: bc, timesteps: 512, n_envs: 2,
       params: {n_steps: 64, batch_size: 64, n_epochs: 2}}
    - {label: sac, algo: sac, start: scratch, timesteps: 512,
       params: {learning_starts: 128, batch_size: 64, buffer_size: 10000}}
evaluate:
  baselines: [jump-lqg, ism, ism-printed, jump-lq, lqr-per-mode, zero]
  scenarios: [default, fast-switching]
  seeds: {first: 1000000, count: 2}
  max_episode_steps: 100
  batch_size: 2
  transient: 0.5
report:
  references: [yardstick, ism, jump-lq]
  n_boot: 200
  level: 0.95
  seed: 0
