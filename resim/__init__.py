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
    digest = hashlib.sha1()
    for path in sorted(Path(__file__).parent.rglob("*.py")):
        digest.update(path.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(base / "resim" / "numba" / digest.hexdigest()[:16])


os.environ.setdefault("NUMBA_CACHE_DIR", _numba_cache_directory())
_BLAS_LIMIT = threadpool_limits(limits=int(os.environ.get("RESIM_BLAS_THREADS", "1")),
                                user_api="blas")

from .meshless.cloud import Cloud, build_cloud  # noqa: E402
from .meshless.generators import (cloud_from_points, distorted_lattice, inclusion_lattice, lattice,  # noqa: E402
                                  perturbed_lattice)
from .pressure.solve import PressureSolveInfo, solve_pressure  # noqa: E402
from .pressure.system import PressureSystem  # noqa: E402
from .meshless.schemes import DEFAULT_SCHEME, SCHEMES  # noqa: E402
from .scene.reader import load_case  # noqa: E402
from .simulator.run import run  # noqa: E402


__all__ = ["Cloud", "build_cloud", "lattice", "perturbed_lattice", "distorted_lattice",
           "inclusion_lattice", "cloud_from_points", "solve_pressure", "PressureSolveInfo",
           "PressureSystem", "SCHEMES", "DEFAULT_SCHEME", "load_case", "run", "__version__"]
