"""Command-line plumbing shared by the three programs: one-line errors and logging setup."""

from __future__ import annotations

import argparse
import logging
import sys
from typing import NoReturn


class OneLineArgumentParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one readable line on stderr and exit status 2."""

    def error(self, message: str) -> NoReturn:  # noqa: D102
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def fail(prog: str, message: str, status: int = 2) -> NoReturn:
    """Print ``prog: error: message`` as one line and exit with ``status``."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    raise SystemExit(status)


def setup_logging(name: str, verbose: bool = False) -> logging.Logger:
    """Log to stderr as ``time name level message``; return the program's logger."""
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    return logging.getLogger(name)


READY_MARKER = "ready:"
"""Each long-running program logs one line containing this once its sockets are bound; the launcher
waits for it instead of sleeping."""
