"""``mjs-ism tune``: its arguments and run."""

from agents.tune import add_arguments, exit_code, run

__all__ = ["add_arguments", "exit_code", "run"]
