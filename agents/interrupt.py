"""How an interrupted ``mjs-ism train`` ends: the signal in the result, the exit status, and a stop
during the warm start (behaviour cloning, the critic's warm-up) saved as far as it got.

Exit status (:func:`exit_code`, read by the CLI): 0 done, 130 (128 + SIGINT) after Ctrl-C, 143
(128 + SIGTERM) after ``kill PID``; the result's ``interrupted`` is True and ``signal`` names it. A
stop during PPO's own steps saves a checkpoint that ``--resume`` continues. A stop during the warm
start saves the model as it stands to ``model.zip`` (no checkpoint: a half-done clone is no start to
resume from; run again with ``--force``) and records ``interrupted_in: "warm_start"``.
"""

from __future__ import annotations

import signal
from typing import Any

__all__ = ["exit_code", "save_warm_start_stop", "signal_of"]


def signal_of(exc: BaseException) -> str:
    """``"SIGTERM"`` for :class:`agents.callbacks.Terminated`, else ``"SIGINT"`` (Ctrl-C)."""
    from agents.callbacks import Terminated  # SB3 loads only once a run is interrupted, not for --help

    return "SIGTERM" if isinstance(exc, Terminated) else "SIGINT"


def exit_code(result: dict[str, Any]) -> int:
    """Exit status of ``mjs-ism train``: 130 (Ctrl-C) or 143 (SIGTERM) when interrupted, else 0."""
    if not result.get("interrupted"):
        return 0
    signum = signal.SIGTERM if result.get("signal") == "SIGTERM" else signal.SIGINT
    return 128 + int(signum)


def save_warm_start_stop(plan: Any, model: Any, venv: Any, record: dict[str, Any], exc: BaseException,
                         wall: float) -> dict[str, Any]:
    """Save ``model`` as it stands (``model.zip``, no checkpoint), record the stop; the run's result."""
    from agents.runs import save_model, write_run

    out = plan.out
    save_model(model, out / "model.zip")
    venv.close()
    result: dict[str, Any] = {"algo": plan.config.algo, "timesteps": int(model.num_timesteps),
                              "seed": plan.seed, "model_path": str(out / "model.zip"), "env_steps_per_s": 0.0,
                              "eval_cost_mean": None, "eval_costs": None, "final_model_cost_mean": None,
                              "out": str(out), "interrupted": True, "wall_s": wall, "signal": signal_of(exc)}
    record.update(result=result, status="interrupted", interrupted_in="warm_start")
    record.pop("error", None)
    write_run(out, record)
    print(f"{plan.config.algo} interrupted ({result['signal']}) during the warm start: model as it stands "
          f"in {out / 'model.zip'}, no checkpoint to resume (run again with --force)")
    return result
