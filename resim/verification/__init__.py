"""Verification of the meshless pressure schemes against Lukyanov & Vuik (2017), Section 5.

Owns the experiments of ``resim verify`` and the analytic solutions they and the tests
compare with (manufactured pressures, the Buckley-Leverett solution). May import
:mod:`resim.meshless`, :mod:`resim.pressure`, :mod:`resim.fluids` and :mod:`resim.constants`.

Computations (plain data out, callable on tiny sizes from tests):

=====================  ==================================================================
module                 contents
=====================  ==================================================================
``manufactured``       exact pressures, gradients, Hessians; the mobility fields of eq. (33)
``problems``           the 4.9 m box, refinement levels, clouds, manufactured Problems
``solving``            one solve as data (refusals as messages), solver choice, eq. (40)
``paper_experiments``  Fig. 1 (linear p) and Fig. 2 (quadratic p) operator checks
``convergence``        Table 1: errors over refinement levels, fitted C_p and alpha_p
``work_precision``     error against wall time per scheme, c and disorder
``hard_cases``         a. rotated anisotropy, b. high contrast, c. distorted, d. degenerate
``nonlinear_case``     e. pressure-dependent mobility, Picard against Newton
``monotonicity``       f. maximum principle: anisotropy 1000:1 at several angles
``conservation``       particle balances and the global rate balance of one solve
=====================  ==================================================================

Presentation: ``tables`` (Markdown / CSV), ``report_tables``, ``report_conservation`` and
``report_summary`` (results -> tables), ``plots`` (PNG), ``report`` (README.md) and
``runner`` (``resim verify``: run, write, print).
"""

from .runner import VerifyConfig, run_verify

__all__ = ["VerifyConfig", "run_verify"]
