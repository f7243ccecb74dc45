"""Network pieces a hyperparameter file can name in ``policy_kwargs`` (``agents.hyperparameters``).

:class:`LayerNormReLU` is layer normalization without learned gain or bias, then ReLU: as SB3's
``activation_fn``, every hidden layer of the actor and of the critics becomes ``Linear -> LayerNorm ->
ReLU``. Normalizing the critics' hidden features is one of the off-policy literature's remedies for
critic error; with it TD3 (``agents/hyperparams/td3-ln.yml``) learns much closer to ``jump-lq``, SAC
does not (docs/offpolicy.md, "Layer norm"). SB3 calls ``activation_fn()`` with no
arguments, so the module cannot know its width: the normalization is over the last axis of whatever
it gets and has no parameters, which is why it is one module and not ``nn.LayerNorm`` plus ``nn.ReLU``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["LayerNormReLU"]


class LayerNormReLU(nn.Module):
    """``relu((x - mean(x)) / sqrt(var(x) + eps))`` over the last axis of ``x``, per sample.

    Parameters
    ----------
    eps : float
        Added to the variance (torch's ``layer_norm`` default 1e-5), so a constant row maps to 0.
    """

    def __init__(self, eps: float = 1e-5) -> None:
        super().__init__()
        if isinstance(eps, bool) or not isinstance(eps, (int, float)) or not eps > 0:
            raise ValueError(f"eps: expected a float > 0, got {eps!r}")
        self.eps = float(eps)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(F.layer_norm(x, x.shape[-1:], eps=self.eps))

    def extra_repr(self) -> str:
        return f"eps={self.eps}"
