"""``python -m gcs`` / the ``gcs`` console script."""

from __future__ import annotations

import sys

from gcs.cli import main as cli_main


def main() -> int:
    """Run the command line with ``sys.argv``; returns the exit status."""
    return cli_main(sys.argv[1:])


if __name__ == "__main__":
    raise SystemExit(main())
