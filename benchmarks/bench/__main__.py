"""``python -m benchmarks.bench``: the ``bench`` subcommand of ``mjs-ism`` (same flags, exits)."""

import sys

from mjs_ism.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["bench", *sys.argv[1:]]))
