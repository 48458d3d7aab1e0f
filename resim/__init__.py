"""resim: reservoir simulation on particle clouds with the meshless MPFA of Lukyanov & Vuik (2017)."""

from importlib.metadata import PackageNotFoundError, version

from .cloud import Cloud, build_cloud
from .cloud_generators import (cloud_from_points, distorted_lattice, inclusion_lattice, lattice,
                               perturbed_lattice)
from .pressure import PressureSolveInfo, solve_pressure
from .pressure_system import PressureSystem
from .schemes import DEFAULT_SCHEME, SCHEMES

try:
    __version__ = version("resim")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["Cloud", "build_cloud", "lattice", "perturbed_lattice", "distorted_lattice",
           "inclusion_lattice", "cloud_from_points", "solve_pressure", "PressureSolveInfo",
           "PressureSystem", "SCHEMES", "DEFAULT_SCHEME", "__version__"]
