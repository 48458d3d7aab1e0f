"""Freed memory handed back to the system before each pressure update (glibc keeps freed
blocks, and a run's peak crept up by them from update to update)."""


def _malloc_trim():
    import ctypes
    import ctypes.util

    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
    except (OSError, AttributeError):
        return None


_MALLOC_TRIM = _malloc_trim()


def release_freed_memory():
    """Hand the memory the last update freed back to the system; nothing where libc has no
    malloc_trim."""
    if _MALLOC_TRIM is not None:
        _MALLOC_TRIM(0)


__all__ = ["release_freed_memory"]
