# The two fast PPO recipes on MJS-Bench v1: agents/hyperparams/ppo-fast.yml (256 batched envs x 32 steps,
# torch on 2 threads when trained alone; a sweep's trainings run on one thread each, with the same weights)
# and the first one, ppo-fast-64.yml (64 envs x 128 steps; the `ppo-fast` row of configs/sweep-suite.yaml),
# both 1M env steps from scratch, on the training seeds of configs/sweep-suite.yaml, scored as that sweep
# scores (each task's causal yardstick, 20 test seeds, the hindsight bound), so that the tables compare
# with its headline and its time-to-quality table.
#   mjs-ism sweep configs/sweep-ppo-fast-suite.yaml     # docs/agents.md, "Fast PPO"
name: ppo-fast-suite
output: runs/sweep-ppo-fast-suite
train:
  scenario: default
  seeds: [0, 1000, 2000, 3000, 4000]
  max_episode_steps: null        # the env's 1000 steps = 10 s
  eval_freq: 100000              # learning curves every 100k env steps (one evaluation of 5 episodes
  eval_episodes: 5               # costs about as much as 15k training steps) on 5 validation seeds
  expert: ism                    # unused here (no bc start)
  agents:
    - {label: ppo-fast, algo: ppo, start: scratch, timesteps: 1000000,
       hyperparams: ../../agents/hyperparams/ppo-fast.yml}
    - {label: ppo-fast-64, algo: ppo, start: scratch, timesteps: 1000000,
       hyperparams: ../../agents/hyperparams/ppo-fast-64.yml}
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
