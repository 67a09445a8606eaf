"""Single-threaded BLAS for the many small matrix problems of fitting.

For matrices of a few hundred rows, multithreaded BLAS only adds overhead, and on a loaded
2-core machine it thrashes (``bench/README.md``, "Fit time and BLAS threads"). Results are
unaffected. threadpoolctl is a dependency, so this holds on every install.
"""

from __future__ import annotations

from threadpoolctl import threadpool_limits

__all__ = ["single_threaded_blas"]


def single_threaded_blas():
    """Context manager limiting BLAS to one thread."""
    return threadpool_limits(limits=1, user_api="blas")
