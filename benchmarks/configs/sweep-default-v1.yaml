# The headline study as the README showed it up to commit 07fcfcf (docs/sweep-default-report.md of
# that commit): PPO from scratch on agents/hyperparams/ppo.yml, SAC 50k, clones of ism and jump-lq, PPO
# after them. Kept so that those figures can be regenerated: mjs-ism sweep configs/sweep-default-v1.yaml
# The current headline is configs/sweep-default.yaml.
# Training seeds are spaced by 1000 because PPO's n_envs training envs use seeds seed..seed+n_envs-1: seeds 0, 1, 2 would share
# episodes.
name: default-v1
output: runs/sweep-default-v1
train:
  scenario: default
  seeds: [0, 1000, 2000, 3000, 4000]
  max_episode_steps: null        # the env's 1000 steps = 10 s
  eval_freq: 10000               # learning curves: every 10k env steps ...
  eval_episodes: 5               # ... on 5 fixed validation seeds (2,000,000..)
  expert: ism
  bc_episodes: 16
  bc_epochs: 30
  agents:
    - {label: ppo, algo: ppo, start: scratch, timesteps: 300000}   # = mjs-ism train's default
    - {label: bc, algo: ppo, start: bc, timesteps: 0}
    - {label: bc+ppo, algo: ppo, start: bc, timesteps: 300000}
    - {label: sac, algo: sac, start: scratch, timesteps: 50000, eval_freq: 5000}
    # Cloning the jump-aware LQ, the strongest causal model-based policy (docs/jump-lq.md), as well as
    # the ISM expert shows what imitation of each gives, and what PPO does to it.
    - {label: bc-lq, algo: ppo, start: bc, timesteps: 0, expert: jump-lq}
    - {label: bc-lq+ppo, algo: ppo, start: bc, timesteps: 300000, expert: jump-lq}
evaluate:
  baselines: [ism, ism-feasibility, ism-printed, ism-lq, jump-lq, lqr-per-mode, zero]
  scenarios: [default, fast-switching, large-disturbance, y_h-10, y_h-50, random-x0, perturbed-plant,
              disturbance-dominant, disturbance-switching]
  seeds: {first: 1000000, count: 20}
  max_episode_steps: null
  batch_size: 10
  transient: 2.0                 # s; must be shorter than an evaluation episode (10 s here)
  # scenario_files: [my-scenario.yaml]   # your own scenarios (paths relative to this file)
report:
  references: [ism, jump-lq]
  n_boot: 2000
  level: 0.95
  seed: 0
