"""``python -m benchmarks.sweep``: the same arguments as ``mjs-ism sweep``."""

from __future__ import annotations

import sys

from mjs_ism.cli import main as cli_main


def main(argv: list[str] | None = None) -> int:
    return cli_main(["sweep", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
