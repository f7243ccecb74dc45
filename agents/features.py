"""Features extractors for students of mode-dependent linear experts.

:class:`ModeGatedFeatures` makes a linear actor a *per-mode* linear one: ``jump-lqg`` acts with the
gains of the mode it sees, ``u = K_i x_hat + N_w,i w_hat + N_ff,i y_h``, which no single linear map of
the observations (one-hot mode included) can be; on the gated features ``[1{r = i} (s, 1)]_i`` a
linear map is ``u = A_i s + b_i`` in mode ``i``, fitted by least squares
(``agents.dagger.fit_linear_actor``).
"""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from mjs_env._checks import as_int

__all__ = ["ModeGatedFeatures"]


class ModeGatedFeatures(BaseFeaturesExtractor):  # type: ignore[misc]
    """``[1{r = 0} (s, 1), ..., 1{r = N-1} (s, 1)]`` for a (stacked, normalized) observation ``s``.

    Parameters
    ----------
    observation_space : gymnasium.spaces.Box
        Flat observations of ``d`` entries.
    mode_start : int
        Column of the first one-hot mode entry *of the newest frame* in ``s``.
    n_modes : int
        One-hot entries. The mode is their arg-max: after ``VecNormalize`` the two entries of a
        two-mode one-hot are ``n`` and ``-n`` (equal variances, complementary means), so the arg-max
        is that of the raw one-hot; with more modes the normalization keeps the order only where the
        statistics agree across entries.
    """

    def __init__(self, observation_space: Any, mode_start: int, n_modes: int) -> None:
        d = int(observation_space.shape[0])
        self.mode_start = as_int("mode_start", mode_start, 0, d - 1)
        self.n_modes = as_int("n_modes", n_modes, 1, d - self.mode_start)
        super().__init__(observation_space, self.n_modes * (d + 1))

    def forward(self, observations: Any) -> Any:
        import torch as th

        s = th.flatten(observations, start_dim=1)
        mode = s[:, self.mode_start:self.mode_start + self.n_modes].argmax(dim=1)
        gate = th.nn.functional.one_hot(mode, self.n_modes).to(s.dtype)
        ext = th.cat([s, th.ones_like(s[:, :1])], dim=1)
        return (gate[:, :, None] * ext[:, None, :]).flatten(start_dim=1)
