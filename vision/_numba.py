"""numba's ``njit`` when numba is installed, else a decorator that leaves the function as it is
(the kernels then run as plain Python, and their callers pick their slower numpy paths by
``HAVE_NUMBA``)."""

from __future__ import annotations

try:
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - depends on the environment
    HAVE_NUMBA = False

    def njit(*_a, **_k):  # type: ignore[no-redef]
        return lambda f: f

__all__ = ["HAVE_NUMBA", "njit"]
