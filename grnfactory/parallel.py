"""Process-pool helpers shared by generate and annotate."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

#: Thread-count variables of the numeric libraries a worker may load (BLAS, OpenMP, numba).
THREAD_ENV_KEYS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@contextlib.contextmanager
def single_threaded_children() -> Iterator[None]:
    """Run a block that starts worker processes with every numeric library limited to one thread.

    Workers are one process per core; threaded BLAS/OpenMP in every worker oversubscribes the cores
    (it made 2 generate workers slower than 1). The variables must be set before the workers start
    (forkserver and spawned children read them at start-up); the parent's values are restored after.
    """
    old = {k: os.environ.get(k) for k in THREAD_ENV_KEYS}
    os.environ.update({k: "1" for k in THREAD_ENV_KEYS})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
