# Off-policy agents at their own budget: SAC and TD3 from scratch, on the training seeds, validation
# curves, scenarios, evaluation seeds and references of configs/sweep-default.yaml, so that its tables
# compare with the default sweep's. Budgets from the learning curves of docs/offpolicy.md (one training
# seed each): neither converges there. SAC's validation cost has no trend from 20k to 100k steps; TD3's
# drifts down slowly up to 250k (about 100x jump-lq at 100k, 80x over 150k-250k). SAC 100k and TD3 250k
# also take about the same wall time per run (about 600 s and 890 s).
#   mjs-ism sweep configs/sweep-offpolicy.yaml          (2 local workers; --backend ray for a cluster)
# Run once at commit 1e488ea: 59.3 min wall on the 2-core development machine, 2 workers (SAC 100k
# 519-563 s a run, TD3 250k 808-829 s); final models 67.6x (SAC) and 60.1x (TD3) jump-lq, none within
# 2x of it on validation (docs/sweep-offpolicy-report.md). It does not fit the default sweep's hour,
# hence this file. Its scenarios are the 9 of the earlier default (the default now adds y_h-range and
# mode-hidden).
name: offpolicy
output: runs/sweep-offpolicy
train:
  scenario: default
  seeds: [0, 1000, 2000, 3000, 4000]
  max_episode_steps: null        # the env's 1000 steps = 10 s
  eval_freq: 10000               # learning curves: every 10k env steps ...
  eval_episodes: 5               # ... on 5 fixed validation seeds (2,000,000..)
  expert: ism                    # unused here (no bc start); kept as in the default sweep
  agents:
    - {label: sac, algo: sac, start: scratch, timesteps: 100000}
    - {label: td3, algo: td3, start: scratch, timesteps: 250000}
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
