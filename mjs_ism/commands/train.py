"""``mjs-ism train``: its arguments and run."""

from agents.train import add_arguments, exit_code, run

__all__ = ["add_arguments", "exit_code", "run"]
