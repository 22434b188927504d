"""The one progress-bar helper every long-running loop uses (tqdm on stderr, only for people).

A bar is drawn only when the caller enables it (commands: not ``--quiet``), its stream (stderr by
default) is a terminal, and the environment does not set ``TQDM_DISABLE`` to a true value
(``1``/``true``/``yes``); otherwise the returned object is a disabled tqdm that iterates and counts
without writing anything, so logs, pipes and CI output stay clean.
"""

from __future__ import annotations

import os
import sys
from typing import Any

_TRUE = {"1", "true", "yes", "on"}


def bars_allowed(stream: Any = None) -> bool:
    """True when a bar may be drawn on ``stream`` (default stderr): a TTY and no ``TQDM_DISABLE``."""
    if os.environ.get("TQDM_DISABLE", "").strip().lower() in _TRUE:
        return False
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def tqdm(*args: Any, disable: bool | None = False, **kwargs: Any) -> Any:
    """``tqdm.tqdm(*args, **kwargs)``, disabled unless :func:`bars_allowed` (and ``disable`` is falsy)."""
    from tqdm import tqdm as _tqdm

    off = bool(disable) or not bars_allowed(kwargs.get("file"))
    return _tqdm(*args, disable=off, **kwargs)
