# Off-policy agents at a fair budget: SAC and TD3 from scratch, with the training seeds, validation
# curves, scenarios, evaluation seeds and references of configs/sweep-default.yaml, at the budget their
# learning curves need (docs/offpolicy.md). They do not fit the default sweep's hour, hence this file.
#   mjs-ism sweep configs/sweep-offpolicy.yaml          (2 local workers; --backend ray for a cluster)
# Budget provisional (100k steps each) until the learning curves of docs/offpolicy.md are in.
name: offpolicy
output: runs/sweep-offpolicy
train:
  scenario: default
  seeds: [0, 1000, 2000, 3000, 4000]
  max_episode_steps: null        # the env's 1000 steps = 10 s
  eval_freq: 10000               # learning curves: every 10k env steps ...
  eval_episodes: 5               # ... on 5 fixed validation seeds (2,000,000..)
  expert: ism
  agents:
    - {label: sac, algo: sac, start: scratch, timesteps: 100000}
    - {label: td3, algo: td3, start: scratch, timesteps: 100000}
evaluate:
  baselines: [ism, ism-feasibility, ism-printed, ism-lq, jump-lq, lqr-per-mode, zero]
  scenarios: [default, fast-switching, large-disturbance, y_h-10, y_h-50, random-x0, perturbed-plant,
              disturbance-dominant, disturbance-switching]
  seeds: {first: 1000000, count: 20}
  max_episode_steps: null
  batch_size: 10
  transient: 2.0                 # s; must be shorter than an evaluation episode (10 s here)
report:
  references: [ism, jump-lq]
  n_boot: 2000
  level: 0.95
  seed: 0
