# The headline study: RL agents against the model-based experts, over training seeds and scenarios.
#   mjs-ism sweep configs/sweep-default.yaml            (2 local workers; --backend ray for a cluster)
# Sized for well under an hour on 2 cores (docs/sweep.md, "Budget"). Training seeds are spaced by
# 1000 because PPO's n_envs training envs use seeds seed..seed+n_envs-1: seeds 0, 1, 2 would share
# episodes. SAC and TD3 need more than this hour to converge (docs/offpolicy.md): they have their own
# config, configs/sweep-offpolicy.yaml. The headlines of earlier READMEs: configs/sweep-default-v1.yaml
# and configs/sweep-default-v2.yaml (the README's sweep table up to commit c70104a).
name: default
output: runs/sweep-default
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
  baselines: [jump-lqg, jump-lqg-hidden, ism, ism-feasibility, ism-printed, ism-lq, jump-lq, lqr-per-mode,
              zero, jump-lq-hidden]
  scenarios: [default, fast-switching, large-disturbance, y_h-10, y_h-50, y_h-range, random-x0,
              perturbed-plant, disturbance-dominant, disturbance-switching, mode-hidden]
  seeds: {first: 1000000, count: 20}
  max_episode_steps: null
  batch_size: 10
  transient: 2.0                 # s; must be shorter than an evaluation episode (10 s here)
  # scenario_files: [my-scenario.yaml]   # your own scenarios (paths relative to this file)
report:
  # yardstick: each scenario's causal yardstick (jump-lqg, jump-lqg-hidden where the mode is hidden),
  # as mjs-ism bench scores; the aggregate (IQM, median, P(better)) is over the scenarios against it.
  references: [yardstick, ism, jump-lq]
  n_boot: 2000
  level: 0.95
  seed: 0
