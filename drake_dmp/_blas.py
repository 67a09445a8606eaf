"""Single-threaded BLAS for the many small matrix problems of fitting.

For matrices of a few hundred rows, multithreaded BLAS only adds overhead, and on a loaded
2-core machine it thrashes (DMP encoding of 75 examples measured 1.7 s with 2 threads against
0.07 s with 1; the GPR fit 24 s against 1.2 s). Results are unaffected. threadpoolctl comes
with scikit-learn and is optional: without it this is a no-op.
"""

from __future__ import annotations

import contextlib

try:
    from threadpoolctl import threadpool_limits as _threadpool_limits
except ImportError:  # pragma: no cover - depends on the environment
    _threadpool_limits = None

__all__ = ["single_threaded_blas"]


def single_threaded_blas():
    """Context manager limiting BLAS to one thread (if threadpoolctl is installed)."""
    if _threadpool_limits is None:  # pragma: no cover
        return contextlib.nullcontext()
    return _threadpool_limits(limits=1, user_api="blas")
