"""BLAS threads while resim solves: one by default, applied as a context, never at import.

resim's dense vectors are short (Krylov bases, AMG levels), so BLAS threads only add
contention: on a busy 2-core machine they made one GMRES-AMG solve 20x slower (1.1 s
instead of 0.06 s at 14,400 unknowns), and a 14,400-value norm took 258 us instead of
6.4 us. ``RESIM_BLAS_THREADS`` sets another limit. The limit holds inside
:func:`resim.solve_pressure` and :func:`resim.run` only; the host process keeps its own
setting before and after.
"""

import os

from threadpoolctl import threadpool_limits

THREADS_VARIABLE = "RESIM_BLAS_THREADS"
DEFAULT_THREADS = 1


def blas_threads():
    """The BLAS thread limit resim solves with (``RESIM_BLAS_THREADS``, default 1)."""
    text = os.environ.get(THREADS_VARIABLE, str(DEFAULT_THREADS))
    try:
        threads = int(text)
    except ValueError:
        raise ValueError(f"{THREADS_VARIABLE}={text!r}: expected a positive integer number of "
                         "BLAS threads, e.g. 1") from None
    if threads < 1:
        raise ValueError(f"{THREADS_VARIABLE}={text!r}: expected a positive integer number of "
                         "BLAS threads, e.g. 1")
    return threads


def limited_blas():
    """A context manager that limits the BLAS libraries to :func:`blas_threads` threads."""
    return threadpool_limits(limits=blas_threads(), user_api="blas")
