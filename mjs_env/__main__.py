"""``python -m mjs_env``: the project's command line (it lives in :mod:`mjs_ism.cli`, the one place
that wires the env, the baselines and the agents together; the env library itself imports none of
them: only this entry point does, when run)."""

if __name__ == "__main__":
    from mjs_ism.cli import main

    raise SystemExit(main())
