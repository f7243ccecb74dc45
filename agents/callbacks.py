"""Training callbacks: evaluation on fixed held-out seeds, saving ``VecNormalize`` with the best model,
and turning SIGTERM into a clean, checkpointed stop."""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

__all__ = ["ProgressLinesCallback", "SaveVecNormalizeCallback", "SeededEvalCallback", "Terminated",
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


class SeededEvalCallback(EvalCallback):
    """:class:`EvalCallback` that replays the same seeds at every evaluation.

    SB3's callback resets the eval env from wherever its random streams stand, so successive
    evaluations see different episodes and the "best" model partly reflects easier episodes. Here
    the eval env (one sub-env per episode) is reseeded with ``seed, seed + 1, ...`` before each
    evaluation, so all evaluations are paired and the best model is chosen on like terms.
    """

    def __init__(self, eval_env: Any, seed: int, **kwargs: Any) -> None:
        super().__init__(eval_env, **kwargs)
        self.seed = int(seed)

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.seed)
        return super()._on_step()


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
