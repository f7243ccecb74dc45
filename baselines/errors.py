"""Exceptions raised by the model-based synthesis in :mod:`baselines`."""

from __future__ import annotations

__all__ = ["SynthesisError"]


class SynthesisError(RuntimeError):
    """An LMI was infeasible, or the solver's answer failed its numpy re-check.

    The message names the theorem, the mode(s) concerned, the solver and its status, and what to try
    (a smaller decay rate, other lambdas, another solver).
    """
