"""Where a PPO minibatch update of ``ppo-fast.yml`` spends its time: SB3's loop against the network alone.

``python -m benchmarks.speed.update_cost`` builds the ``ppo-fast.yml`` model (64 batched envs, minibatches
of 1,024, the ``[32, 32]`` tanh actor and critic, the fused Adam), collects one rollout, and times per
minibatch, in this process, torch on one thread:

* ``sb3 train``: SB3's ``PPO.train()`` over the rollout (its 10 epochs x 8 minibatches; the second
  call, the first allocating), divided by the number of minibatches: everything the update does;
* ``network``: the policy's own share of it: ``evaluate_actions`` on 1,024 samples, PPO's clipped loss,
  ``backward``, gradient clipping and the optimizer step, in a bare loop;
* the same with the network's activations swapped for ``Identity`` and ``ReLU`` (a throwaway copy of
  the policy), so the difference says what ``tanh`` costs and ``Identity`` what is left with no
  activation at all: the dispatch of the ~40 small torch operations of a forward and backward pass.

The ratio of the first to the second is SB3's per-minibatch bookkeeping (sampling the buffer, the
statistics it logs); the network rows bound what a cheaper activation or another learner on the same
eager torch could win (docs/agents.md, "Fast PPO").
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from typing import Any

__all__ = ["BATCH", "measure_update", "network_step", "report", "with_activation"]

BATCH = 1024


def _per_call(fn: Callable[[], Any], repeats: int) -> float:
    """Seconds per call of ``fn``, after two warm-up calls (the first allocates)."""
    fn()
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats


def network_step(policy: Any, obs: Any, actions: Any, advantages: Any, old_log_prob: Any, returns: Any,
                  clip: float = 0.3, vf_coef: float = 0.64, max_grad_norm: float = 2.0) -> Callable[[], None]:
    """One minibatch update of PPO's loss on ``policy``, without SB3's loop around it."""
    import torch

    def step() -> None:
        values, log_prob, entropy = policy.evaluate_actions(obs, actions)
        ratio = torch.exp(log_prob - old_log_prob)
        clipped = advantages * torch.clamp(ratio, 1 - clip, 1 + clip)
        policy_loss = -torch.min(advantages * ratio, clipped).mean()
        loss = policy_loss + vf_coef * ((returns - values.flatten()) ** 2).mean() - 1e-6 * entropy.mean()
        policy.optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), max_grad_norm)
        policy.optimizer.step()

    return step


def with_activation(policy: Any, activation: type) -> Any:
    """A fresh policy of ``policy``'s class and constructor arguments (its fused Adam included) with
    ``activation`` between the layers instead of ``tanh``, and ``policy``'s learning rate (SB3's saved
    constructor arguments hold a schedule of 0: the algorithm sets the rate before each update)."""
    twin = type(policy)(**{**policy._get_constructor_parameters(), "activation_fn": activation})
    for group in twin.optimizer.param_groups:
        group["lr"] = policy.optimizer.param_groups[0]["lr"]
    return twin


def measure_update(repeats: int = 200, seed: int = 0) -> dict[str, Any]:
    """Milliseconds per minibatch of SB3's update and of the network alone (module docstring); prints
    the table (:func:`report`)."""
    import torch

    from mjs_env._checks import as_int

    repeats = as_int("repeats", repeats, 1)
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.logger import Logger

    from agents.hyperparameters import DEFAULT_HYPERPARAMS_DIR
    from agents.runs import git_commit, versions
    from agents.train import TrainConfig, build_model, resolve_plan

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:  # the model's tensorboard folder: nothing to keep
        plan = resolve_plan(TrainConfig(algo="ppo", hyperparams=DEFAULT_HYPERPARAMS_DIR / "ppo-fast.yml",
                                        seed=seed, out=tmp, validation_freq=0, test_episodes=0))
        model, _, _, _ = build_model(plan)
    model.set_logger(Logger(None, []))  # no output (SB3's default logger makes a folder in the temp dir)
    model._setup_learn(10**6, None)
    callback = CallbackList([])
    callback.init_callback(model)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=model.n_steps)
    n_minibatches = model.n_epochs * (model.n_envs * model.n_steps // model.batch_size)
    model.train()  # the first update allocates (Adam's state): timed is the second, on the same rollout
    t0 = time.perf_counter()
    model.train()
    sb3 = (time.perf_counter() - t0) / n_minibatches
    data = next(model.rollout_buffer.get(BATCH))
    args = (data.observations, data.actions, data.advantages, data.old_log_prob, data.returns)
    rows = {"sb3 train": sb3, "network (tanh)": _per_call(network_step(model.policy, *args), repeats)}
    for name, act in (("network (ReLU)", torch.nn.ReLU), ("network (Identity)", torch.nn.Identity)):
        rows[name] = _per_call(network_step(with_activation(model.policy, act), *args), repeats)
    x = torch.randn(BATCH, 32)
    rows["tanh of (1024, 32)"] = _per_call(lambda: torch.tanh(x), 10 * repeats)
    result = {"batch": BATCH, "minibatches": n_minibatches, "repeats": repeats, "torch": torch.__version__,
              "ms_per_minibatch": {k: 1e3 * v for k, v in rows.items()}, "versions": versions(),
              "commit": git_commit()}
    print(report(result))
    return result


def report(result: dict[str, Any]) -> str:
    """The table :func:`measure_update` measured, one row per variant."""
    ms = result["ms_per_minibatch"]
    lines = [f"ppo-fast.yml update, minibatches of {result['batch']}, torch {result['torch']} on one thread "
             f"(SB3 train: {result['minibatches']} minibatches; the others {result['repeats']} calls)",
             f"{'what':<22} {'ms a call':>10} {'/ network (tanh)':>17}"]
    base = ms["network (tanh)"]
    lines += [f"{k:<22} {v:>10.3f} {v / base:>17.2f}" for k, v in ms.items()]
    return "\n".join(lines)


if __name__ == "__main__":
    from mjs_ism.commands.update_cost import main

    raise SystemExit(main())
