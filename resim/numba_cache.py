"""Where numba caches resim's compiled kernels, for the processes resim owns.

numba's own cache notices an edited file but not an edited kernel that a cached kernel
of another module calls. :func:`configure` keys the whole cache by a hash of resim's
sources (``~/.cache/resim/numba/<hash>``), so that every change of resim recompiles. It
sets ``NUMBA_CACHE_DIR`` (a value the user set wins) and must run before numba is
imported; the ``resim`` command, the test suite and the benchmark scripts call it first
thing. ``import resim`` never calls it: a library import changes nothing in its host.
"""

import hashlib
import os
from pathlib import Path

PACKAGE = Path(__file__).parent


def cache_directory():
    """The numba cache directory of this version of resim's sources."""
    digest = hashlib.sha1()
    for path in sorted(PACKAGE.rglob("*.py")):
        digest.update(path.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(base / "resim" / "numba" / digest.hexdigest()[:16])


def configure():
    """Set ``NUMBA_CACHE_DIR`` to :func:`cache_directory` unless the user set it."""
    os.environ.setdefault("NUMBA_CACHE_DIR", cache_directory())
