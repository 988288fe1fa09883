"""The compilation of the kernels: ``numba.njit`` with the machine code cached on disk, and
the small helpers they share."""

from __future__ import annotations

import numba
import numpy as np


def njit_cached(signature=None):
    """``numba.njit`` with the machine code cached on disk; compiled in memory for each process
    when no cache directory is writable (numba then refuses ``cache=True``)."""

    def decorate(fn):
        try:
            return numba.njit(signature, nogil=True, cache=True)(fn)
        except RuntimeError as exc:
            if "cannot cache" not in str(exc):
                raise
            return numba.njit(signature, nogil=True)(fn)

    return decorate


@njit_cached()
def grown(a, n, size):
    """A new array of ``size`` entries that starts with ``a[:n]``."""
    out = np.empty(size, dtype=a.dtype)
    for i in range(n):
        out[i] = a[i]
    return out
