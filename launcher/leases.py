"""Host-wide leases: a CPU or a UDP port held by one stack at a time, whichever process started it.

A lease is an exclusive ``flock`` on a file named after the resource in :data:`LEASE_DIR`, a folder
every process of the host shares. The kernel drops the lock when its holder closes the file or dies,
so a killed launcher or campaign worker never leaves a lease behind, and no process has to clean up.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
from pathlib import Path

LEASE_DIR = Path(tempfile.gettempdir()) / "quad-mpc-sitl-leases"


class Lease:
    """One resource held exclusively until :meth:`release` (or until the holder exits)."""

    def __init__(self, name: str, fd: int) -> None:
        self.name = name
        self._fd: int | None = fd

    @classmethod
    def take(cls, name: str) -> Lease | None:
        """The lease of ``name`` if no other holder has it now (never waits), else None."""
        LEASE_DIR.mkdir(mode=0o1777, exist_ok=True)
        with contextlib.suppress(PermissionError):  # another user's folder: its mode already lets us in
            os.chmod(LEASE_DIR, 0o1777)
        path = LEASE_DIR / name
        try:  # read-only is enough for flock, so another user's lock file works as well as our own
            fd = os.open(path, os.O_RDONLY | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except PermissionError:
            fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        return cls(name, fd)

    def release(self) -> None:
        """Give the resource back (once; later calls do nothing)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __del__(self) -> None:
        self.release()
