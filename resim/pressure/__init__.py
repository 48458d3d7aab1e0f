"""The pressure layer: the discrete equation -div(M grad p) = g on a cloud and its solvers.

Owns boundary conditions (``boundary``), coefficient tensor fields M and their checks
(``tensor_field``), the assembled system with Dirichlet elimination and datum
(``system``), linear solvers (``linear_solvers``), Picard and Newton iterations for a
pressure-dependent M (``nonlinear``), the BLAS thread limit of a solve (``threads``) and
the public :func:`solve_pressure` (``solve``).

May import :mod:`resim.meshless` only.
"""

from .solve import PressureSolveInfo, solve_pressure
from .system import PressureSystem

__all__ = ["solve_pressure", "PressureSolveInfo", "PressureSystem"]
