"""The compiler shim every compiled room imports: numba's ``njit`` and ``prange``, or plain Python without numba.

numba is a declared dependency; without it (a stripped-down install) each compiled function runs as Python with the
same source and the same results, slower. Nothing else lives here, so that every math room can import it without
importing another room.
"""

from __future__ import annotations

try:
    from numba import njit, prange
except ImportError:  # pragma: no cover - numba is a declared dependency; the core still runs without it
    def njit(*args, **kwargs):
        return args[0] if args and callable(args[0]) else (lambda f: f)

    prange = range

__all__ = ["PARALLEL", "njit", "prange"]

PARALLEL = 64  # robots from which the batched kernels share them among the cores (thread start-up ~10 us)
