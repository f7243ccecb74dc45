"""Exceptions raised by the model-based synthesis in :mod:`baselines`."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["SynthesisError"]


class SynthesisError(RuntimeError):
    """An LMI was infeasible, or the solver's answer failed its numpy re-check.

    The exception carries its data, so callers branch on attributes, never on the message text; the
    message is built from them: ``"<theorem>: <reason>. <solver>: <outcome>; .... Try <hints>."``.

    Parameters
    ----------
    theorem : str
        Which conditions were solved (equations, errata, form, decay, lambdas, ...).
    reason : str
        What went wrong, e.g. ``"no certified solution"``.
    tries : sequence of (solver, status, detail)
        One entry per solver tried: its name, cvxpy's status (``"solver error"`` when it raised,
        ``"recheck failed"`` when the status was acceptable but the numpy re-check was not) and a detail
        (the solver's first error line or the failing margins; may be empty).
    hints : sequence of str
        What to try, most useful first (built from the data by the raiser).

    Attributes
    ----------
    theorem, reason : str
    tries : tuple of (str, str, str)
    hints : tuple of str
    """

    def __init__(self, theorem: str, reason: str, tries: Sequence[tuple[str, str, str]] = (),
                 hints: Sequence[str] = ()) -> None:
        self.theorem = str(theorem)
        self.reason = str(reason)
        self.tries = tuple((str(s), str(st), str(d)) for s, st, d in tries)
        self.hints = tuple(str(h) for h in hints)
        super().__init__(self._message())

    @property
    def solvers_tried(self) -> tuple[str, ...]:
        """Names of the solvers tried, in order."""
        return tuple(s for s, _, _ in self.tries)

    @property
    def statuses(self) -> tuple[str, ...]:
        """Outcome of each try (cvxpy status, ``"solver error"`` or ``"recheck failed"``)."""
        return tuple(st for _, st, _ in self.tries)

    def _message(self) -> str:
        msg = f"{self.theorem}: {self.reason}."
        if self.tries:
            parts = []
            for solver, status, detail in self.tries:
                if status == "solver error":
                    parts.append(f"{solver}: solver error ({detail})")
                elif status == "recheck failed":
                    parts.append(f"{solver}: status acceptable but the numpy re-check failed ({detail})")
                else:
                    parts.append(f"{solver}: status {status!r}" + (f" ({detail})" if detail else ""))
            msg += " " + "; ".join(parts) + "."
        if self.hints:
            h = list(self.hints)
            msg += " Try " + (h[0] if len(h) == 1 else ", ".join(h[:-1]) + " or " + h[-1]) + "."
        return msg
