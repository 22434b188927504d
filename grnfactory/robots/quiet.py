"""Silence C-level stdout (file descriptor 1) around calls into chatty C/C++ libraries.

pybullet prints ``b3Warning`` lines and geofik prints ``ERROR: unable to assembly kinematic
chain`` with printf, which ``sys.stdout`` redirection does not catch; a CLI that writes JSON to
stdout would be corrupted. We point fd 1 at /dev/null for the duration of the block.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Redirect fd 1 to /dev/null inside the block (flushing Python's buffer first)."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        try:
            sys.stdout.flush()
        except Exception:  # noqa: BLE001 - a broken Python stdout must not keep fd 1 redirected
            pass
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)
