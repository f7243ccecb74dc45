# The headline study on MJS-Bench v1: the agents of configs/sweep-default.yaml (same training), scored
# on the suite's tasks against each task's causal yardstick, as `mjs-ism bench` scores them.
#   mjs-ism sweep configs/sweep-suite.yaml             (2 local workers; --backend ray for a cluster)
# evaluate.suite makes the evaluation scenarios the suite's 11 tasks on its 20 test seeds; plant-family
# is evaluated seed by seed (each seed its own plant and designs) and reported as one task; ism is left
# out of plant-family as the suite's default run leaves it out (minutes per plant; evaluate.run_skipped
# runs it). The report's headline is the suite's aggregate (docs/sweep.md, "The suite as the evaluation").
# Its training is sweep-default.yaml's: 2,678 tasks, 55 training runs and 2,623 evaluations, 1,300 of
# them plant-family's one-seed tasks; 87 min on a loaded 2-core machine (2026-12-21; 63.7 min at 9dd9fef,
# without hindsight), the README's "The training study", report in docs/sweep-suite-report.md.
name: suite
output: runs/sweep-suite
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
    # From scratch: mjs-ism train's default hyperparameters, and those tuned on validation seeds
    # (mjs-ism tune; docs/tuning.md). Paths are relative to this file's real folder, benchmarks/configs/
    # (the repository's configs/ links to it), in a checkout and in an installed wheel alike.
    - {label: ppo, algo: ppo, start: scratch, timesteps: 300000}
    - {label: ppo-tuned, algo: ppo, start: scratch, timesteps: 300000,
       hyperparams: ../../agents/hyperparams/ppo-tuned-lin.yml}
    # Fast PPO (docs/agents.md, "Fast PPO"): 64 batched envs, 1M steps; its learning curve
    # every 100k steps (one evaluation of 5 episodes costs about as much as 15k of its training steps).
    - {label: ppo-fast, algo: ppo, start: scratch, timesteps: 1000000, eval_freq: 100000,
       hyperparams: ../../agents/hyperparams/ppo-fast-64.yml}
    # Imitation of the ISM expert and of the jump-aware LQ (the strongest causal model-based policy,
    # docs/jump-lq.md), and plain PPO fine-tuning of the latter (it drifts away from the clone).
    - {label: bc, algo: ppo, start: bc, timesteps: 0}
    - {label: bc-lq, algo: ppo, start: bc, timesteps: 0, expert: jump-lq}
    - {label: bc-lq+ppo, algo: ppo, start: bc, timesteps: 300000, expert: jump-lq}
    # Beating the clone: a residual on jump-lq's action, started at exactly zero (docs/residual.md,
    # recipe F).
    - label: residual-lq
      algo: ppo
      start: scratch
      residual: jump-lq
      timesteps: 150000
      bc_value_warmup: 20000
      params: {learning_rate: 3.0e-5, n_epochs: 1, batch_size: 4096, gae_lambda: 0.9,
               policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-2.0)"}
    # Agents that generalize: the recipes of the shipped bc-pretrained and ppo-pretrained
    # (benchmarks/ship.py), trained on randomized episodes (y_h, x(0), sigma(0), initial mode, rates).
    - {label: bc-lq-rand, algo: ppo, start: bc, timesteps: 0, expert: jump-lq, randomize: true,
       bc_episodes: 128, bc_epochs: 50}
    - {label: bc-lq+ppo-rand, algo: ppo, start: bc, timesteps: 300000, expert: jump-lq, randomize: true,
       bc_episodes: 128, bc_epochs: 50, bc_value_warmup: 20000, params: {learning_rate: 3.0e-5}}
    # Hidden-mode track (docs/hidden-mode-agents.md; scored on mode-hidden only): a frame-stacked DAgger
    # student of jump-lq that never sees the mode (6 iterations; the shipped dagger-hidden has 20, which
    # take ~1000 s a seed), and PPO from that student with its observation statistics kept (the recipe of
    # the shipped ppo-hidden).
    - {label: dagger-hidden, algo: ppo, start: dagger, timesteps: 0, expert: jump-lq, observe_mode: false,
       frame_stack: 4, bc_episodes: 16, bc_epochs: 30, dagger_iterations: 6}
    - label: dagger+ppo-hidden
      algo: ppo
      start: dagger
      timesteps: 150000
      expert: jump-lq
      observe_mode: false
      frame_stack: 4
      bc_episodes: 16
      bc_epochs: 30
      dagger_iterations: 6
      freeze_obs_stats: true
      bc_log_std: -2.0
      bc_value_warmup: 20000
      params: {learning_rate: 3.0e-5, n_epochs: 1, batch_size: 4096, gae_lambda: 0.9}
evaluate:
  suite: "1"                     # MJS-Bench v1 (benchmarks.bench.suite.SUITES): its tasks and test seeds
  baselines: [jump-lqg, jump-lqg-hidden, hindsight, ism, ism-feasibility, ism-printed, ism-lq, jump-lq, lqr-per-mode,
              zero, jump-lq-hidden]
  max_episode_steps: null
  batch_size: 10
  transient: 2.0                 # s; must be shorter than an evaluation episode (10 s here)
report:
  # the first reference scores the aggregate: with a suite it must be yardstick (each task's jump-lqg, or
  # jump-lqg-hidden where the mode is hidden)
  references: [yardstick, ism, jump-lq]
  n_boot: 2000
  level: 0.95
  seed: 0
