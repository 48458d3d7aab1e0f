"""The nonlinear equations of the monotone scheme, solved by a Picard iteration whose every
iterate obeys the maximum principle.

With F_f = tau_f (p_a - p_b) + c_f(p) the conservative face fluxes and alpha_f(p) the limiter
(:mod:`resim.meshless.schemes.monotone`), particle I's equation is
``sum_f tau_f (p_I - p_J) = S_I(p) + V_I g_I``, S_I the limited corrections flowing in. The
limiter bounds S_I by ``q_I (max_J p_J - p_I)`` above and ``q_I (min_J p_J - p_I)`` below,
so S_I = lambda_I (p_K - p_I) with lambda_I >= 0 and K the face neighbour holding that
extreme (:func:`_couplings`). Each Picard step solves the linear system with lambda and K
frozen at the last iterate, ``sum_f tau_f (p_I - p_J) + lambda_I (p_I - p_K) = V_I g_I``:
an M-matrix, so
every iterate, converged or not, lies within the prescribed values' extremes. At the fixed
point lambda_I (p_K - p_I) is S_I again: the iterate is the monotone scheme's solution and
its face fluxes tau dp + alpha c are antisymmetric and balance. The iteration starts from
the linear conservative solution (if no face of it needs limiting it is the answer) and
converges linearly: slowly on the hard anisotropic cases, where half the faces are limited
(the largest change per step falls to ~1e-5 of the range in 400 steps, the balance of an
unconverged iterate is then off by ~1e-3: reported, never hidden).
"""

from dataclasses import dataclass, field

import numba
import numpy as np
import scipy.sparse as sp

from .linear_solvers import solve_linear

MAX_ITERATIONS = 400
STALL_WINDOW = 3
MIN_RELAXATION = 0.125


@dataclass
class LimitedSolveInfo:
    """What the Picard iteration did: iterations, whether it converged, the largest change
    of each iteration over the pressure range, the limited faces at the end (alpha < 1), the
    smallest alpha, and the total linear solve time [s]."""

    iterations: int = 0
    converged: bool = False
    history: list = field(default_factory=list)
    limited_faces: int = 0
    smallest_weight: float = 1.0
    linear_seconds: float = 0.0


def solve_limited(scheme, flux_data, tau, system, extra_diagonal, rhs_full, solver="auto",
                  rtol=1e-8):
    """(pressure (N,) [Pa], alpha (F,), :class:`LimitedSolveInfo`) of the monotone equations.

    scheme: the :class:`resim.meshless.schemes.monotone.MonotoneScheme` of ``system`` (the
    :class:`resim.pressure.system.PressureSystem`); flux_data, tau from its ``flux_parts``;
    extra_diagonal (N,) [1/s per Pa]: implicit sink coefficients (BHP wells, storage) or
    None; rhs_full (N,) [1/s]: the right-hand side per unit volume before the Dirichlet
    particles are eliminated (sources, boundary fluxes). The iteration stops when a step
    moves no pressure by more than rtol times the pressure range.
    """
    faces = scheme.faces
    n = scheme.volumes.size
    two_point = _two_point_matrix(faces.left, faces.right, tau, n)
    fixed = system.dirichlet.mask
    info = LimitedSolveInfo()
    incidence = sp.csr_matrix((np.concatenate([np.ones(faces.n_faces), -np.ones(faces.n_faces)]),
                               (np.concatenate([faces.left, faces.right]),
                                np.tile(np.arange(faces.n_faces), 2))), shape=(n, faces.n_faces))
    linear = incidence @ scheme.flux_matrix(flux_data)
    pressure = _solve_frozen(system, linear, extra_diagonal, rhs_full, solver, scheme.volumes,
                             info)
    alpha, _ = scheme.limited_weights(flux_data, tau, pressure, fixed)
    if np.all(alpha == 1.0):        # nothing to limit: the conservative solution is monotone
        info.converged = True
        return pressure, alpha, info
    relaxation, since = 1.0, 0
    for info.iterations in range(1, MAX_ITERATIONS + 1):
        alpha, correction = scheme.limited_weights(flux_data, tau, pressure, fixed)
        coupling = _extreme_couplings(faces.left, faces.right, alpha * correction, pressure,
                                      fixed)
        updated = _solve_frozen(system, two_point + coupling, extra_diagonal, rhs_full, solver,
                                scheme.volumes, info)
        scale = max(float(np.ptp(updated)), float(np.abs(updated).max()) * 1e-12, 1e-300)
        change = float(np.abs(updated - pressure).max() / scale)
        info.history.append(change)
        if change <= rtol:
            pressure = updated
            info.converged = True
            break
        relaxation, since = _relaxation(info.history, relaxation, since)
        # a convex combination of two iterates inside the bounds stays inside them
        pressure = relaxation * updated + (1.0 - relaxation) * pressure
    alpha, _ = scheme.limited_weights(flux_data, tau, pressure, fixed)
    info.limited_faces = int(np.count_nonzero(alpha < 1.0))
    info.smallest_weight = float(alpha.min(initial=1.0))
    return pressure, alpha, info


def _relaxation(history, relaxation, since):
    """(relaxation, iterations it has held): halved (down to MIN_RELAXATION) when a step
    moved the pressure more than the one before, raised by half (up to 1) after
    STALL_WINDOW steps that each moved it less: the choice of each particle's extreme
    neighbour is discrete, and an undamped iteration can cycle."""
    if len(history) >= 2 and history[-1] > history[-2]:
        return max(0.5 * relaxation, MIN_RELAXATION), 0
    since += 1
    if since >= STALL_WINDOW and relaxation < 1.0:
        return min(1.5 * relaxation, 1.0), 0
    return relaxation, since


def _solve_frozen(system, outflow_matrix, extra_diagonal, rhs_full, solver, volumes, info):
    """Solve (outflow_matrix / V + diag(extra)) p = rhs with the system's Dirichlet set."""
    matrix = sp.diags(1.0 / volumes) @ outflow_matrix
    if extra_diagonal is not None:
        matrix = matrix + sp.diags(extra_diagonal)
    matrix = matrix.tocsr()
    free, values = system.free, system.dirichlet.values
    rhs = (rhs_full - matrix @ values)[free]
    reduced = matrix[free][:, free]
    if not system.has_datum and extra_diagonal is None:
        raise ValueError("scheme 'monotone' needs a prescribed pressure (Dirichlet particles or "
                         "a BHP well): the maximum principle bounds the pressure by them")
    unknowns, linear = solve_linear(reduced, rhs, solver, rtol=1e-12)
    info.linear_seconds += linear.setup_seconds + linear.solve_seconds
    pressure = values.copy()
    pressure[free] = unknowns
    return pressure


def _two_point_matrix(left, right, tau, n):
    """(N, N) the two-point outflows sum_f tau_f (p_I - p_J) [m^d/s per Pa]."""
    rows = np.concatenate([left, left, right, right])
    columns = np.concatenate([left, right, left, right])
    values = np.concatenate([tau, -tau, -tau, tau])
    return sp.csr_matrix((values, (rows, columns)), shape=(n, n))


def _extreme_couplings(left, right, limited, pressure, fixed):
    """(N, N) lambda_I (p_I - p_K) of the module docstring for the limited corrections
    ``limited`` (F,) (outflow from the left particle)."""
    n = pressure.shape[0]
    rows, columns, values = _couplings(left, right, limited, pressure, fixed)
    return sp.csr_matrix((values, (rows, columns)), shape=(n, n))


@numba.njit(cache=True)
def _couplings(left, right, limited, pressure, fixed):
    """COO (rows, columns, values) of lambda_I (p_I - p_K): the inflow S_I coupled to the face
    neighbour K holding the extreme on its side (the largest p_K for S_I > 0, the smallest
    for S_I < 0), lambda_I = S_I / (p_K - p_I) >= 0."""
    n = pressure.shape[0]
    inflow = np.zeros(n)
    highest = pressure.copy()
    lowest = pressure.copy()
    high = -np.ones(n, dtype=np.int64)
    low = -np.ones(n, dtype=np.int64)
    for f in range(left.shape[0]):
        a, b = left[f], right[f]
        inflow[a] -= limited[f]
        inflow[b] += limited[f]
        for i, j in ((a, b), (b, a)):
            if pressure[j] > highest[i]:
                highest[i] = pressure[j]
                high[i] = j
            if pressure[j] < lowest[i]:
                lowest[i] = pressure[j]
                low[i] = j
    rows = np.empty(2 * n, dtype=np.int64)
    columns = np.empty(2 * n, dtype=np.int64)
    values = np.empty(2 * n)
    m = 0
    for i in range(n):
        if fixed[i]:
            continue
        k = -1
        strength = 0.0
        if inflow[i] > 0.0 and high[i] >= 0:
            k = high[i]
            strength = inflow[i] / (highest[i] - pressure[i])
        elif inflow[i] < 0.0 and low[i] >= 0:
            k = low[i]
            strength = inflow[i] / (lowest[i] - pressure[i])
        if k < 0:
            continue
        rows[m], columns[m], values[m] = i, i, strength
        rows[m + 1], columns[m + 1], values[m + 1] = i, k, -strength
        m += 2
    return rows[:m], columns[:m], values[:m]
