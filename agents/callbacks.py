"""Training callbacks: evaluation on fixed validation seeds (on the project's one episode runner),
saving ``VecNormalize`` with the best model, and turning SIGTERM into a clean, checkpointed stop."""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from mjs_env.rollout import run_episodes

__all__ = ["ProgressLinesCallback", "SaveVecNormalizeCallback", "Terminated", "ValidationCallback",
           "sigterm_as_keyboard_interrupt"]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised as a KeyboardInterrupt (caught where Ctrl-C is) that says which signal it was."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"signal {signum}")
        self.signum = signum


class ProgressLinesCallback(BaseCallback):
    """Plain progress lines of training (:class:`mjs_env.progress.ProgressLines`): the progress bar's
    stand-in when standard error is a file or a pipe, where a bar shows nothing until the end.

    Parameters
    ----------
    total : int
        The run's total env steps (the lines count from the model's own step counter, so a resumed
        run starts where it stopped).
    every_fraction, every_s : float
        A line every this fraction of ``total``, or every this many seconds.
    stream : file, optional
        Where the lines go (default ``sys.stderr``).
    """

    def __init__(self, total: int, every_fraction: float = 0.05, every_s: float = 30.0,
                 stream: Any = None) -> None:
        super().__init__(verbose=0)
        self.total, self.every_fraction, self.every_s, self.stream = total, every_fraction, every_s, stream
        self.lines: Any = None

    def _on_training_start(self) -> None:
        from mjs_env.progress import ProgressLines

        self.lines = ProgressLines(self.total, "training", "steps", self.every_fraction, self.every_s,
                                   stream=self.stream, start=min(int(self.model.num_timesteps), self.total))

    def _on_step(self) -> bool:
        self.lines.set(int(self.model.num_timesteps))
        return True

    def _on_training_end(self) -> None:
        if self.lines is not None:
            self.lines.close()


class SaveVecNormalizeCallback(BaseCallback):
    """Save the training env's ``VecNormalize`` statistics to ``path`` (used on a new best model)."""

    def __init__(self, path: str | Path) -> None:
        super().__init__(verbose=0)
        self.path = Path(path)

    def _on_step(self) -> bool:
        vec_normalize = self.model.get_vec_normalize_env()
        if vec_normalize is not None:
            vec_normalize.save(str(self.path))
        return True


class ValidationCallback(BaseCallback):
    """Every ``eval_freq`` calls, the current model's deterministic episodes on fixed validation seeds,
    run by :func:`mjs_env.rollout.run_episodes` (the runner of every scoring path); the best one saved.

    What SB3's ``EvalCallback`` does, on the project's runner and on the same seeds at every
    evaluation (SB3's resets its eval env from wherever its streams stand, so that the "best" model
    partly reflects easier episodes; here all evaluations are paired). The log keeps SB3's format and
    names: ``log_path/evaluations.npz`` with ``timesteps``, ``results`` (episode returns, one row per
    evaluation) and ``ep_lengths``; ``best_model.zip`` in ``best_model_save_path``; the logger's
    ``eval/mean_reward`` and ``eval/mean_ep_length``. The returns are the runner's exact sums (SB3's
    Monitor rounds them to 6 decimals).

    Parameters
    ----------
    policy_of : callable
        ``policy_of(model)``: the model being trained behind the ``predict`` interface, with the
        training env's current observation statistics (:func:`agents.load.current_policy`).
    seeds : sequence of int
        One validation episode per seed.
    env_kwargs : dict
        ``gym.make("MJS-ISM-v0", **env_kwargs)`` keywords of the validation episodes.
    eval_freq : int
        Calls (training steps of all envs at once) between evaluations; <= 0: none.
    best_model_save_path, log_path : path or None
        Where ``best_model.zip`` and ``evaluations.npz`` go (None: not saved).
    callback_on_new_best : BaseCallback, optional
        Called after a new best model is saved.
    """

    def __init__(self, policy_of: Callable[[Any], Any], seeds: Sequence[int], env_kwargs: dict[str, Any],
                 eval_freq: int, best_model_save_path: str | Path | None = None,
                 log_path: str | Path | None = None,
                 callback_on_new_best: BaseCallback | None = None) -> None:
        super().__init__(verbose=0)
        self.policy_of, self.env_kwargs = policy_of, dict(env_kwargs)
        self.seeds = tuple(int(s) for s in seeds)
        self.eval_freq = int(eval_freq)
        self.best_model_save_path = None if best_model_save_path is None else Path(best_model_save_path)
        self.log_path = None if log_path is None else Path(log_path)
        self.callback_on_new_best = callback_on_new_best
        self.evaluations_timesteps: list[int] = []
        self.evaluations_results: list[list[float]] = []
        self.evaluations_length: list[list[int]] = []
        self.best_mean_reward, self.last_mean_reward = -np.inf, -np.inf

    def _init_callback(self) -> None:
        if self.callback_on_new_best is not None:
            self.callback_on_new_best.init_callback(self.model)

    def _on_step(self) -> bool:
        if self.eval_freq <= 0 or self.n_calls % self.eval_freq:
            return True
        done = run_episodes(self.policy_of(self.model), self.seeds, self.env_kwargs)
        returns, lengths = (-done.costs).tolist(), done.lengths.tolist()
        self.evaluations_timesteps.append(int(self.num_timesteps))
        self.evaluations_results.append(returns)
        self.evaluations_length.append(lengths)
        if self.log_path is not None:
            self.log_path.mkdir(parents=True, exist_ok=True)
            np.savez(self.log_path / "evaluations.npz", timesteps=self.evaluations_timesteps,
                     results=self.evaluations_results, ep_lengths=self.evaluations_length)
        mean = float(np.mean(returns))
        self.last_mean_reward = mean
        self.logger.record("eval/mean_reward", mean)
        self.logger.record("eval/mean_ep_length", float(np.mean(lengths)))
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        if mean > self.best_mean_reward:
            self.best_mean_reward = mean
            if self.best_model_save_path is not None:
                self.best_model_save_path.mkdir(parents=True, exist_ok=True)
                self.model.save(str(self.best_model_save_path / "best_model"))
            if self.callback_on_new_best is not None:
                return bool(self.callback_on_new_best.on_step())
        return True


@contextlib.contextmanager
def sigterm_as_keyboard_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM (``kill PID``) raises KeyboardInterrupt (:class:`Terminated`) like Ctrl-C.

    The training loop catches KeyboardInterrupt and saves a checkpoint, so a killed run can be
    resumed. Outside the main thread signals cannot be handled; the block is then a no-op.
    """

    def handler(signum: int, frame: Any) -> None:
        raise Terminated(signum)

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not in the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
