# The off-policy recipes that learn, on MJS-Bench v1: SAC, TD3, TQC and TD3 with layer norm from scratch
# with agents/hyperparams/sac-expert.yml, td3-expert.yml, tqc.yml and td3-ln.yml (log-compressed training
# reward, raw observations, 32 batched envs, 5,000 warm-up steps acting as jump-lq plus noise, 200k env
# steps; td3-ln.yml's hidden layers layer-normalized), on
# the training seeds of configs/sweep-suite.yaml, scored as that sweep scores (each task's causal
# yardstick, 20 test seeds, the hindsight bound), so that the tables compare with its headline.
#   mjs-ism sweep configs/sweep-offpolicy-suite.yaml     # docs/offpolicy.md, "On the suite"
name: offpolicy-suite
output: runs/sweep-offpolicy-suite
train:
  scenario: default
  seeds: [0, 1000, 2000, 3000, 4000]
  max_episode_steps: null        # the env's 1000 steps = 10 s
  eval_freq: 20000               # learning curves: every 20k env steps ...
  eval_episodes: 5               # ... on 5 fixed validation seeds (2,000,000..)
  expert: ism                    # unused here (no bc start)
  agents:
    - {label: sac-expert, algo: sac, start: scratch, timesteps: 200000,
       hyperparams: ../../agents/hyperparams/sac-expert.yml}
    - {label: td3-expert, algo: td3, start: scratch, timesteps: 200000,
       hyperparams: ../../agents/hyperparams/td3-expert.yml}
    - {label: tqc, algo: tqc, start: scratch, timesteps: 200000,
       hyperparams: ../../agents/hyperparams/tqc.yml}
    - {label: td3-ln, algo: td3, start: scratch, timesteps: 200000,
       hyperparams: ../../agents/hyperparams/td3-ln.yml}
evaluate:
  suite: "1"                     # MJS-Bench v1: its tasks and test seeds
  baselines: [jump-lqg, jump-lqg-hidden, hindsight, ism-lq, jump-lq]
  max_episode_steps: null
  batch_size: 10
  transient: 2.0                 # s; must be shorter than an evaluation episode (10 s here)
report:
  references: [yardstick, jump-lq]
  n_boot: 2000
  level: 0.95
  seed: 0
