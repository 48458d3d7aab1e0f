"""Safety of an output file: which paths may be written, one writer at a time, room on disk.

* :func:`check_output_path` refuses what is not a regular file path (a directory, a device
  such as ``/dev/null``, a path whose parent is not a directory) and an output equal to an
  input of the run (the scene, the model, a property file): those are never written.
* :class:`OutputLock` is the run's exclusive claim on its output for the run's life: an
  ``flock`` on a sidecar ``<output>.lock`` holding the owner's pid, host, start time and
  case. A second writer gets :class:`OutputBusyError` naming the first. The kernel drops the
  lock when the owner dies (even by ``kill -9``), so a stale sidecar is taken over; the
  owner removes it when the run ends.
* :func:`check_room` refuses an append before it starts when the filesystem's free space or
  the process's file-size limit (``RLIMIT_FSIZE``) leaves less than twice the record's bytes
  plus :data:`ROOM_MARGIN`: HDF5 updates its metadata in place, and a write that fails half
  way can leave even the earlier records unreadable, so the file must never reach a full
  disk.
* :class:`FileIdentity` notices an output deleted or replaced during the run.
"""

import errno
import fcntl
import json
import os
import resource
import socket
import stat
import time as clock
from dataclasses import dataclass
from pathlib import Path

ROOM_MARGIN = 1 << 20
"""Bytes kept free beyond twice a record's size (HDF5 metadata, chunk index growth)."""

LOCK_SUFFIX = ".lock"
LOCK_MAGIC = "resim output lock"


class OutputError(OSError):
    """An output file cannot be written (the message names the file and the cause)."""


class OutputBusyError(OutputError):
    """Another resim run holds the output's lock."""


def check_output_path(path, inputs=()):
    """Raise :class:`OutputError` unless ``path`` can be a run's output file.

    inputs: paths the run reads (scene, model, property files); the output may equal none.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"output: expected a file path (str or os.PathLike), got "
                        f"{type(path).__name__} {path!r:.60}")
    text = os.fspath(path)
    if text == "" or text.endswith(os.sep) or (os.altsep and text.endswith(os.altsep)):
        raise OutputError(f"output {text!r} names a directory; give a file name such as "
                          f"{os.path.join(text, 'run.nc')!r}")
    path = Path(path)
    if path.exists():
        mode = os.stat(path).st_mode
        if stat.S_ISDIR(mode):
            raise OutputError(f"output {path} is a directory; give a file path such as "
                              f"{path / 'run.nc'}")
        if not stat.S_ISREG(mode):
            raise OutputError(f"output {path} is not a regular file (a device, pipe or socket "
                              "such as /dev/null cannot hold a NetCDF time series); give a file "
                              "path")
    parent = path.parent if str(path.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"output {path}: {parent} is not a directory")
    if not parent.exists():
        raise OutputError(f"output {path}: its directory {parent} does not exist; create it "
                          "first (resim run creates it for -o)")
    resolved = _resolved(path)
    for source in inputs:
        if source is not None and (_resolved(Path(source)) == resolved or
                                   _same_file(path, source)):
            raise OutputError(f"output {path} is an input of this run ({source}); it is never "
                              "overwritten: choose another output path (e.g. -o outputs/"
                              f"{path.stem}.nc)")


def _same_file(path, other):
    """True if both exist and are one file (a hard link or another name of it)."""
    try:
        return os.path.samefile(path, other)
    except OSError:
        return False


def _resolved(path):
    try:
        return path.resolve()
    except OSError:
        return path.absolute()


class OutputLock:
    """Exclusive lock on an output for the life of a run (see the module docstring).

    ``OutputLock(path, owner)`` takes it or raises :class:`OutputBusyError`; owner: a short
    text naming the run (the case). ``release()`` (or the ``with`` block's end) drops it and
    removes the sidecar.
    """

    def __init__(self, path, owner):
        self.path = Path(str(path) + LOCK_SUFFIX)
        _check_sidecar(self.path)
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as error:
            raise OutputError(f"cannot create the lock file {self.path} next to the output "
                              f"({error.strerror}); the output's directory must be writable"
                              ) from error
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:
            holder = _read_holder(fd)
            os.close(fd)
            if error.errno in (errno.EAGAIN, errno.EACCES):
                raise OutputBusyError(f"output {path} is being written by another resim run "
                                      f"({holder}); wait for it to end or choose another output"
                                      ) from None
            raise OutputError(f"cannot lock {self.path}: {error.strerror}") from error
        os.ftruncate(fd, 0)
        os.write(fd, (LOCK_MAGIC + "\n" + json.dumps(
            {"pid": os.getpid(), "host": socket.gethostname(), "owner": owner,
             "started": clock.strftime("%Y-%m-%d %H:%M:%S")}) + "\n").encode())
        self._fd = fd

    def release(self):
        if self._fd is None:
            return
        try:
            os.remove(self.path)
        except OSError:
            pass
        os.close(self._fd)
        self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def _check_sidecar(path):
    """A file at the lock's path that is not a resim lock is never taken over."""
    if not path.exists():
        return
    try:
        with open(path, "rb") as f:
            head = f.read(len(LOCK_MAGIC))
    except OSError:
        head = b""
    if head and head != LOCK_MAGIC.encode():
        raise OutputError(f"{path} exists and is not a resim lock file; resim needs that name "
                          "for the output's lock: move the file or choose another output")


def _read_holder(fd):
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 4096).decode(errors="replace").splitlines()
        info = json.loads(text[1])
        return (f"pid {info['pid']} on {info['host']}, case {info['owner']!r}, started "
                f"{info['started']}")
    except (OSError, IndexError, ValueError, KeyError):
        return "its lock file gives no details"


def check_room(path, nbytes):
    """Raise :class:`OutputError` unless an append of ``nbytes`` to ``path`` fits (see the
    module docstring); nothing is written."""
    needed = 2 * int(nbytes) + ROOM_MARGIN
    directory = Path(path).parent if str(Path(path).parent) else Path(".")
    try:
        info = os.statvfs(directory)
    except OSError:
        return
    exists = os.path.exists(path)
    kept = ("the records already in the file are intact: free some space and continue with "
            "--restart") if exists else "nothing was written: free some space and run again"
    free = info.f_bavail * info.f_frsize
    if free < needed:
        raise OutputError(f"disk full: {free / 2**20:.1f} MiB free on the filesystem of {path}, "
                          f"the next write needs about {needed / 2**20:.1f} MiB; {kept}")
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    if soft != resource.RLIM_INFINITY:
        size = os.path.getsize(path) if exists else 0
        if size + needed > soft:
            raise OutputError(f"file size limit: {path} is {size / 2**20:.1f} MiB and the "
                              f"process may write files up to {soft / 2**20:.1f} MiB "
                              f"(ulimit -f); {kept.replace('free some space', 'raise it')}")


@dataclass(frozen=True)
class FileIdentity:
    """Device, inode, size and modification time of a file as its writer left it, to notice
    that it was deleted, replaced (a new file may reuse the inode) or written by another
    process since."""

    device: int
    inode: int
    size: int
    modified: int

    @classmethod
    def of(cls, path):
        info = os.stat(path)
        return cls(info.st_dev, info.st_ino, info.st_size, info.st_mtime_ns)

    def check(self, path, written):
        """Raise :class:`OutputError` if ``path`` is no longer this file as left; written:
        what the file held (for the message)."""
        try:
            now = FileIdentity.of(path)
        except FileNotFoundError:
            raise OutputError(f"output {path} was deleted during the run ({written} were in "
                              "it); the run stops rather than write a file without them"
                              ) from None
        if now != self:
            raise OutputError(f"output {path} was replaced or changed by another process "
                              f"during the run ({written} were in the original); the run "
                              "stops rather than write into a file that is not its own as left")
