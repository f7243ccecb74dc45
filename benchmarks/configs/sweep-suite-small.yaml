# A small study on MJS-Bench v1 that runs in minutes: three agents of configs/sweep-suite.yaml on 3
# training seeds, scored with the model-based baselines on the suite's 11 tasks x 20 test seeds, against
# each task's causal yardstick (the report's headline is the suite's aggregate, as `mjs-ism bench`
# computes it; docs/sweep.md, "The suite as the evaluation").
#   mjs-ism sweep configs/sweep-suite-small.yaml       (2 local workers)
# The full study is configs/sweep-suite.yaml (hours). The agents train on `default` only, except the
# randomized clone; none has seen the suite's other plants.
name: suite-small
output: runs/sweep-suite-small
train:
  scenario: default
  seeds: [0, 1000, 2000]
  max_episode_steps: null        # the env's 1000 steps = 10 s
  eval_freq: 10000
  eval_episodes: 5
  expert: jump-lq
  bc_episodes: 16
  bc_epochs: 30
  agents:
    # Fast PPO from scratch (docs/agents.md, "Fast PPO"): its learning curve every 100k steps.
    - {label: ppo-fast, algo: ppo, start: scratch, timesteps: 1000000, eval_freq: 100000,
       hyperparams: ../../agents/hyperparams/ppo-fast-64.yml}
    # The clone of jump-lq, on default's episodes and on randomized ones (the shipped bc-pretrained's recipe).
    - {label: bc-lq, algo: ppo, start: bc, timesteps: 0}
    - {label: bc-lq-rand, algo: ppo, start: bc, timesteps: 0, randomize: true, bc_episodes: 128, bc_epochs: 50}
evaluate:
  suite: "1"                     # MJS-Bench v1: its tasks and its 20 test seeds
  baselines: [jump-lqg, jump-lqg-hidden, ism, ism-lq, jump-lq, jump-lq-hidden, zero]
  max_episode_steps: null
  batch_size: 10
  transient: 2.0
report:
  references: [yardstick, ism, jump-lq]
  n_boot: 2000
  level: 0.95
  seed: 0
