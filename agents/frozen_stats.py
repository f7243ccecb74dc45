"""Observation statistics held fixed while ``VecNormalize`` trains (``TrainConfig.freeze_obs_stats``)."""

from __future__ import annotations

from typing import Any

__all__ = ["frozen"]


def frozen(rms: Any) -> Any:
    """A copy of the running statistics ``rms`` that ignores updates, saved as SB3's plain ones.

    ``VecNormalize`` updates ``obs_rms`` on every training step; the copy keeps its values, and
    pickles (and deep-copies) as a plain ``RunningMeanStd``, so saved statistics load without this module.
    """
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    class FrozenRunningMeanStd(RunningMeanStd):  # type: ignore[misc]
        def update(self, arr: Any) -> None:  # noqa: ARG002 - frozen: the statistics stay as loaded
            return None

        def __reduce_ex__(self, protocol: Any) -> Any:  # RunningMeanStd(epsilon, shape), then its state
            state = {"mean": self.mean.copy(), "var": self.var.copy(), "count": self.count}
            return RunningMeanStd, (1e-4, self.mean.shape), state

    frozen = FrozenRunningMeanStd(shape=rms.mean.shape)
    frozen.mean, frozen.var, frozen.count = rms.mean.copy(), rms.var.copy(), rms.count
    return frozen
