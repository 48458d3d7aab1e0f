"""HDF5 failures of a write as :class:`resim.io.guard.OutputError` naming the file and the
cause: errors raised inside the with-block, and those HDF5 raises in destructors (which
Python would only print as "Exception ignored"); a lock conflict with a reader becomes
:class:`FileBusy`, which the writer retries.
"""

import sys
from contextlib import contextmanager

from .guard import OutputError


class FileBusy(Exception):
    """HDF5 could not lock the file: another process holds it open."""


@contextmanager
def writing(path, what):
    """File-system failures of a write as :class:`OutputError` naming the file and the cause;
    HDF5 errors raised in destructors (which Python would only print) are collected too."""
    collected = []
    previous = sys.unraisablehook
    sys.unraisablehook = lambda unraisable: collected.append(unraisable.exc_value)
    try:
        yield
    except FileBusy:
        raise
    except OutputError:
        raise
    except (OSError, RuntimeError, KeyError, ValueError) as error:
        if is_lock_error(error):
            raise FileBusy(str(error).split("(")[0].strip()) from None
        raise damaged(f"writing {what} to {path} failed: {cause(error)}; the file may be "
                       "damaged from that record on (earlier records: check with "
                       "resim.io.netcdf.read_last_state or continue with --restart)") from error
    finally:
        sys.unraisablehook = previous
    if collected:
        raise damaged(f"writing {what} to {path} failed: {cause(collected[0])}")


def damaged(message):
    """An :class:`OutputError` of a write that failed half way: HDF5 keeps the file open
    with metadata it could not write (and may crash flushing it at the interpreter's exit),
    so ``damaged`` tells a command to end its process at once after reporting."""
    error = OutputError(message)
    error.damaged = True
    return error


def is_lock_error(error):
    text = str(error)
    return "unable to lock file" in text or "errno = 11" in text


def cause(error):
    text = str(error)
    for key in ("error message = '", "message = '"):
        if key in text:
            return text.split(key, 1)[1].split("'", 1)[0]
    return text.splitlines()[0] if text else type(error).__name__
