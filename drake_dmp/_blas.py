"""Single-threaded BLAS for the many small matrix problems of fitting.

For matrices of a few hundred rows, multithreaded BLAS only adds overhead, and on a loaded
2-core machine it thrashes (DMP encoding of 75 examples measured 1.7 s with 2 threads against
0.07 s with 1; the GPR fit 24 s against 1.2 s). Results are unaffected. threadpoolctl is a
dependency: before it was one, an install without scikit-learn (the main job's) silently ran
all of this multithreaded.
"""

from __future__ import annotations

from threadpoolctl import threadpool_limits

__all__ = ["single_threaded_blas"]


def single_threaded_blas():
    """Context manager limiting BLAS to one thread."""
    return threadpool_limits(limits=1, user_api="blas")
