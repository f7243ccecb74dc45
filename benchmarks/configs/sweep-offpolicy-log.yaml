# Off-policy agents on a log-compressed training reward: SAC and TD3 from scratch with
# agents/hyperparams/sac-log.yml and td3-log.yml (reward_transform log1p:1e4, raw observations, 32
# batched envs, 200k env steps), on the training seeds, validation curves, scenarios, evaluation seeds
# and references of configs/sweep-offpolicy.yaml, so that its tables compare with that sweep's and the
# default sweep's. Not run as a sweep yet: the default-scenario numbers of its training runs are
# docs/offpolicy.md's (python -m benchmarks.offpolicy_seeds, same seeds and files).
#   mjs-ism sweep configs/sweep-offpolicy-log.yaml --dry-run
name: offpolicy-log
output: runs/sweep-offpolicy-log
train:
  scenario: default
  seeds: [0, 1000, 2000, 3000, 4000]
  max_episode_steps: null        # the env's 1000 steps = 10 s
  eval_freq: 10000               # learning curves: every 10k env steps ...
  eval_episodes: 5               # ... on 5 fixed validation seeds (2,000,000..)
  expert: ism                    # unused here (no bc start); kept as in the default sweep
  agents:
    - {label: sac-log, algo: sac, start: scratch, timesteps: 200000, eval_freq: 20000,
       hyperparams: ../../agents/hyperparams/sac-log.yml}
    - {label: td3-log, algo: td3, start: scratch, timesteps: 200000, eval_freq: 20000,
       hyperparams: ../../agents/hyperparams/td3-log.yml}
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
