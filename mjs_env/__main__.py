"""``python -m mjs_env``: the project's command line (it lives in :mod:`mjs_ism.cli`, the one place
that wires the env, the baselines and the agents together; the env library itself imports none of
them)."""

from importlib import import_module

if __name__ == "__main__":
    raise SystemExit(import_module("mjs_ism.cli").main())
