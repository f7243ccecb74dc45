"""``mjs-ism sweep``: its arguments and run."""

from benchmarks.sweep import add_arguments, run

__all__ = ["add_arguments", "run"]
