"""``python -m benchmarks.compare``: the ``compare`` subcommand of ``mjs-ism`` (same flags, exits)."""

import sys

from mjs_ism.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["compare", *sys.argv[1:]]))
