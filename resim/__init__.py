"""resim: reservoir simulation on particle clouds with the meshless MPFA of Lukyanov & Vuik (2017)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("resim")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

import hashlib
import os
from pathlib import Path

from threadpoolctl import threadpool_limits


def _numba_cache_directory():
    """A numba cache directory keyed by a hash of resim's sources.

    numba's own cache notices an edited file but not an edited kernel that a cached
    kernel of another module calls; keying the whole cache by the package sources
    makes every change of resim recompile (NUMBA_CACHE_DIR set by the user wins).
    """
    digest = hashlib.sha1()
    for path in sorted(Path(__file__).parent.rglob("*.py")):
        digest.update(path.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(base / "resim" / "numba" / digest.hexdigest()[:16])


os.environ.setdefault("NUMBA_CACHE_DIR", _numba_cache_directory())

# resim's dense vectors are short (Krylov bases, AMG levels): BLAS threads only add
# contention, and on a busy 2-core machine they made one GMRES-AMG solve 20x slower
# (1.1 s instead of 0.06 s at 14,400 unknowns). RESIM_BLAS_THREADS overrides the limit.
_BLAS_LIMIT = threadpool_limits(limits=int(os.environ.get("RESIM_BLAS_THREADS", "1")),
                                user_api="blas")

from .cloud import Cloud, build_cloud  # noqa: E402
from .cloud_generators import (cloud_from_points, distorted_lattice, inclusion_lattice, lattice,
                               perturbed_lattice)
from .pressure import PressureSolveInfo, solve_pressure
from .pressure_system import PressureSystem
from .schemes import DEFAULT_SCHEME, SCHEMES  # noqa: E402
from .scene import load_case  # noqa: E402
from .simulation import run  # noqa: E402


__all__ = ["Cloud", "build_cloud", "lattice", "perturbed_lattice", "distorted_lattice",
           "inclusion_lattice", "cloud_from_points", "solve_pressure", "PressureSolveInfo",
           "PressureSystem", "SCHEMES", "DEFAULT_SCHEME", "load_case", "run", "__version__"]
