"""The parsers of ``mjs-ism``'s subcommands and of the ``python -m`` tools: one module per command.

Each module holds the command's ``argparse`` arguments and a thin ``run(args)`` that turns the
parsed :class:`argparse.Namespace` into the library's typed call (a config dataclass, or plain
keywords), so the library modules (``agents``, ``baselines``, ``benchmarks``) know no ``argparse``.

A subcommand of ``mjs-ism`` (:data:`mjs_ism.cli.COMMANDS`) exposes::

    add_arguments(parser: argparse.ArgumentParser) -> None
    run(args: argparse.Namespace) -> dict      # the dict goes to --json
    exit_code(result: dict) -> int             # optional

A ``python -m PKG.MODULE`` tool exposes ``main(argv=None) -> int``; the library module's
``if __name__ == "__main__":`` block calls it, so the command users type stays the same. The
``--json``/``--force`` handling and the exit status 2 on an error they share live in
:mod:`mjs_ism.commands._common`.
"""
