"""Tables of the verification results (:class:`resim.verification.tables.Table`).

One function per table; each takes the plain results of an experiment module and
returns a Table (or a list of them). No numbers are computed here beyond summaries.
"""

import numpy as np

from .convergence import INCLUSION_KAPPA, PAPER_TABLE1
from .hard_cases import ANISOTROPY, DEGENERATE_SPACING, NEAR_COLLINEAR_OFFSET
from .manufactured import FIG1_PRESSURE, FIG2_PRESSURE, InclusionSolution, SmoothSolution
from .nonlinear_case import NONLINEAR_SPACING
from .paper_experiments import linear_errors, zone_errors
from .problems import (BASE_SPACING, BOX_LENGTH, INCLUSION_CENTRE, INCLUSION_RADIUS,
                       level_spacing)
from .solving import MAX_DIRECT_PARTICLES, SOLVER_OVERRIDES
from .tables import Table
from .work_precision import ANISOTROPIC_TENSOR, WORK_TENSOR, seconds_per_digit

REFUSED = "refused: isotropic mobility only"

CONSERVATION_NOTE = (
    "particle balance: the flux forms' largest |sum_J F_IJ + B_I - V_I g_I| over the free "
    "particles, relative ('-': not a flux form, no pair fluxes); rate imbalance: |sum V g - "
    "sum of the prescribed-pressure particles' rates - boundary outflow| over the throughput, "
    "the rates from the pair fluxes (flux forms) or from the particles' own rows (the others: "
    "the rate their operator creates); see resim.verification.conservation.")


def refusal_text(message):
    """Short text of a case a scheme did not solve: 'refused: reason' (ValueError: the scheme
    does not take the case), 'failed: reason' (another error: a solver that did not converge,
    a singular LU) or the skip reason; "" for a solved case."""
    if not message:
        return ""
    if "isotropic mobility" in message:
        return REFUSED
    kind, _, rest = message.partition(": ")
    if kind == "ValueError":
        message = f"refused: {rest}"
    elif kind.endswith("Error") and " " not in kind:
        message = f"failed: {kind}: {rest}"
    elif not message.startswith(("skipped", "refused", "failed")):
        message = f"refused: {message}"
    return message if len(message) <= 160 else message[:157] + "..."


_refusal = refusal_text


def _exact_text(values):
    low, high = float(np.min(values)), float(np.max(values))
    return f"{low:.6g}" if np.isclose(low, high, rtol=1e-12, atol=1e-12) else f"{low:.4g} .. {high:.4g}"


# --- Fig. 1 and Fig. 2 -----------------------------------------------------------------

def linear_operator_table(checks, smoothing_ratio):
    """Fig. 1: max |discrete - exact div(M grad p)| per mobility field, cloud and scheme."""
    table = Table("fig1_linear_operator", "Fig. 1: linear pressure, operator error",
                  ["mobility", "cloud", "scheme", "exact div(M grad p)", "max |error|",
                   "relative", "max |error| off boundary", "note"])
    for check in checks:
        errors = linear_errors(check)
        table.rows.append([check.field, check.cloud_name, check.scheme, _exact_text(check.exact),
                           errors["absolute"], errors["relative"], errors["off boundary"],
                           _refusal(check.message) if check.message else ""])
    table.notes = [
        f"{FIG1_PRESSURE.description}; (a) M = [[6, 3], [3, 5]], (b) M = [[10+10x+6y, 2+2x+2y], "
        f"[2+2x+2y, 4+4x+y]] (eq. 33); 4.9 m square, spacing {BASE_SPACING} m, c = h/dx = "
        f"{smoothing_ratio:g}; the jittered cloud moves interior particles by up to 0.25 dx.",
        "discrete operator = -(S p) with S the assembled matrix (S ~ -div(M grad .)), all rows.",
        "relative = max |error| / max |exact|; where the exact value is 0 it is divided by "
        "max_I sum_J |S_IJ p_J| (the size of the cancelling terms, i.e. round-off scale).",
        "'off boundary' leaves out the box-boundary particles, whose rows a Dirichlet solve "
        "never uses.",
        "monotone: its limited face fluxes at p (the limiter of a solve with the box boundary "
        "prescribed), -(sum_J F_IJ)/V_I; where no face is limited it is the conservative "
        "operator.",
    ]
    return table


def quadratic_operator_table(checks, smoothing_ratio):
    """Fig. 2: max |error| by distance to the boundary, per cloud and scheme."""
    table = Table("fig2_quadratic_operator", "Fig. 2: quadratic pressure, operator error by zone",
                  ["cloud", "scheme", "exact", "on boundary", "within 2h", "interior (>= 2h)",
                   "beyond 4h", "note"])
    for check in checks:
        zones = zone_errors(check)
        table.rows.append([check.cloud_name, check.scheme, _exact_text(check.exact),
                           zones["on boundary"], zones["within 2h"], zones["beyond 2h"],
                           zones["beyond 4h"], _refusal(check.message) if check.message else ""])
    table.notes = [
        f"{FIG2_PRESSURE.description}, M = [[6, 3], [3, 5]]: exact div(M grad p) = 91 "
        f"(S p ~ -91); c = {smoothing_ratio:g}, h = c dx, support 2h.",
        "zones by distance to the box boundary; the two-ring schemes (split, tensor) see the "
        "boundary up to 4h away, so their boundary error reaches into the 2h..4h band.",
        "The flux forms (conservative, monotone) have a pointwise error of O(1) on the jittered "
        "cloud (the face fluxes are second order, their divergence over an irregular cell is "
        "not) and still converge at second order (Table 1): Fig. 2 is not their measure.",
    ]
    return table


# --- Table 1 ----------------------------------------------------------------------------

def _level_columns(levels):
    return [f"e(h={level_spacing(k):.4g})" for k in levels]


def manufactured_notes(smoothing_ratio):
    """What the convergence study solves, in sentences."""
    return [
        "Manufactured solutions (the paper's quadratic boundary data, eq. 38, are not a "
        "solution of its equation): without inclusion "
        f"{SmoothSolution(BOX_LENGTH).description}; with inclusion "
        f"{InclusionSolution(INCLUSION_CENTRE, INCLUSION_RADIUS, BOX_LENGTH).description}, "
        f"kappa = M_inside/M_outside = {INCLUSION_KAPPA:g}; source g = -div(M grad p) "
        "computed analytically; Dirichlet data on every box-boundary particle.",
        "Tensors: diagonal = diag(12, 12), non-diagonal = [[12, 5], [5, 12]] (the mean of "
        "eq. 39). The random perturbation D of eq. (39) is not added: a white-noise mobility "
        "has no continuum limit, so it has no convergence rate.",
        f"Distributions: uniform lattice, weakly (jitter 0.1 dx) and highly distorted (0.25 dx); "
        f"a new random seed per level. c = h/dx = {smoothing_ratio:g}. Error = eq. (40); "
        "C_p, alpha_p from np.polyfit of log e against log h (h = spacing).",
        "The paper's C_p belong to its own (different) boundary data and are not comparable; "
        "the paper has no inclusion rows.",
        "Linear solver 'auto' (resim picks LU or AMG-GMRES) except "
        + ", ".join(f"{k}: '{v}'" for k, v in SOLVER_OVERRIDES.items())
        + f" (AMG-GMRES does not converge on the full-tensor matrix); LU solves are skipped "
        f"above {MAX_DIRECT_PARTICLES} particles.",
        "For an isotropic tensor the deviatoric part of 'split' vanishes and it reduces to "
        "'scalar': their rows coincide.",
    ]


def _paper(case):
    if case.inclusion:
        return None, None
    return PAPER_TABLE1[case.tensor, case.distribution]


def convergence_scheme_tables(series, levels):
    """Table 1 per scheme: fit, paper values and the error per level."""
    tables = []
    for scheme in dict.fromkeys(s.case.scheme for s in series):
        table = Table(f"table1_{scheme}", f"Table 1, scheme {scheme}",
                      ["tensor", "distribution", "inclusion", "C_p", "alpha_p", "paper C_p",
                       "paper alpha_p"] + _level_columns(levels))
        for item in (s for s in series if s.case.scheme == scheme):
            errors = {r.level: r.error for r in item.levels}
            table.rows.append([item.case.tensor, item.case.distribution,
                               "yes" if item.case.inclusion else "no", *item.fit,
                               *_paper(item.case)] + [errors.get(k) for k in levels])
        table.notes = _not_run_notes([s for s in series if s.case.scheme == scheme])
        tables.append(table)
    return tables


def _not_run_notes(series):
    """One note per reason a level was not run or failed: 'level k: reason'."""
    reasons = {}
    for item in series:
        for result in (r for r in item.levels if r.message):
            reasons.setdefault(result.message, set()).add(result.level)
    return [f"level {', '.join(map(str, sorted(levels)))}: {_refusal(message)}"
            for message, levels in reasons.items()]


def convergence_summary_table(series, smoothing_ratio):
    """All schemes side by side: alpha_p and the finest-level error per row of Table 1."""
    schemes = list(dict.fromkeys(s.case.scheme for s in series))
    rows = {}
    for item in series:
        key = (item.case.tensor, item.case.distribution, item.case.inclusion)
        rows.setdefault(key, {})[item.case.scheme] = item
    table = Table("table1_summary", "Table 1, all schemes: rate alpha_p and finest error",
                  ["tensor", "distribution", "inclusion", "paper alpha_p"]
                  + [f"alpha {s}" for s in schemes] + [f"e_finest {s}" for s in schemes])
    for (tensor, distribution, inclusion), by_scheme in rows.items():
        paper = None if inclusion else PAPER_TABLE1[tensor, distribution][1]
        alphas = [by_scheme[s].fit[1] if s in by_scheme else None for s in schemes]
        finest = [_finest_error(by_scheme[s]) if s in by_scheme else None for s in schemes]
        table.rows.append([tensor, distribution, "yes" if inclusion else "no", paper]
                          + alphas + finest)
    table.notes = manufactured_notes(smoothing_ratio) + [
        "e_finest = error at the finest level the scheme was run at; '-' = not applicable "
        "(scalar takes isotropic mobility only)."]
    return table


def _finest_error(item):
    done = [r for r in item.levels if np.isfinite(r.error)]
    return done[-1].error if done else None


# --- work-precision ---------------------------------------------------------------------

def work_precision_table(lines):
    """Every timed solve."""
    table = Table("work_precision", "Work-precision: error and wall time per solve",
                  ["problem", "scheme", "c", "jitter", "level", "particles", "nnz", "error",
                   "cloud s", "setup s", "assembly s", "solve s", "total s", "Picard its",
                   "note"])
    for line in lines:
        for p in line.points:
            iterations = (None if p.iterations is None else
                          f"{p.iterations}{'' if p.converged else ' (not converged)'}")
            table.rows.append([line.problem, line.scheme, line.smoothing_ratio, line.jitter,
                               p.level, p.n_particles, p.nnz, p.error, p.cloud_seconds,
                               p.setup_seconds, p.assembly_seconds, p.solve_seconds,
                               p.total_seconds, iterations, _refusal(p.message)])
    table.notes = work_problem_notes() + [
        "cloud = generator incl. neighbour lists; setup = geometry + pattern "
        "(info.setup_seconds); assembly = matrix values; solve = linear solver (monotone: the "
        "whole Picard iteration, each step an M-matrix solve); total = their sum. Wall times "
        "on this machine, after one warm-up solve per scheme and problem.",
    ]
    return table


def work_problem_notes():
    """What the two work-precision problems are."""
    return [
        f"smooth: Table 1's {WORK_TENSOR} tensor without inclusion (smooth manufactured "
        "solution, its extremes on the boundary: the monotone scheme limits nothing and is the "
        "conservative one).",
        "anisotropic peak: K = R(30) diag(12, 0.012) R(30)^T = "
        f"{np.round(ANISOTROPIC_TENSOR, 4).tolist()}, p = sin(pi x/L) sin(pi y/L) on the "
        "4.9 m square (an interior maximum), Dirichlet on the box boundary; one c.",
    ]


def seconds_per_digit_table(lines):
    """Slope of log10 error against log10 time and the time factor per extra digit."""
    table = Table("seconds_per_digit", "Work-precision: cost of one more correct digit",
                  ["problem", "scheme", "c", "jitter", "slope d log10(e) / d log10(t)",
                   "time factor per digit", "finest error", "finest total s", "note"])
    for line in lines:
        slope, factor = seconds_per_digit(line)
        done = [p for p in line.points if np.isfinite(p.error)]
        notes = "; ".join(dict.fromkeys(_refusal(p.message) for p in line.points if p.message))
        table.rows.append([line.problem, line.scheme, line.smoothing_ratio, line.jitter, slope,
                           factor, done[-1].error if done else None,
                           done[-1].total_seconds if done else None, notes])
    table.notes = ["time factor per digit = 10**(-1/slope): how many times longer a run takes "
                   "for 10x less error (inf: the error does not fall with time)."]
    return table


# --- hard cases -------------------------------------------------------------------------

def anisotropy_table(rows, smoothing_ratio):
    """Case a: interior pressure range and the discrete maximum principle."""
    table = Table("hard_a_rotated_anisotropy", "Hard case a: rotated anisotropy 1000:1, 40 degrees",
                  ["cloud", "particles", "scheme", "min interior p", "max interior p",
                   "inside [0, 1]", "particle balance", "rate imbalance", "Picard its", "note"])
    table.rows = [[r.cloud, r.n_particles, r.scheme, r.minimum, r.maximum,
                   r.bounded if not r.message else None, r.particle_balance, r.rate_imbalance,
                   r.iterations, _refusal(r.message)] for r in rows]
    table.notes = [
        f"unit square, K = R(40) diag(1, 1e-3) R(40)^T = {np.round(ANISOTROPY, 4).tolist()}, "
        "no source; p = 1 on {y=0, x<=0.2} and {x=0, y<=0.2}, 0 on {y=1, x>=0.8} and "
        f"{{x=1, y>=0.8}}, 0.5 elsewhere on the boundary; c = {smoothing_ratio:g}. "
        "The exact solution lies in [0, 1] (maximum principle). scalar is left out (isotropic "
        "only).", CONSERVATION_NOTE]
    return table


def contrast_table(rows, smoothing_ratio):
    """Case b: high-contrast inclusion."""
    table = Table("hard_b_contrast", "Hard case b: inclusion with contrast 1e-4 and 1e4",
                  ["kappa", "level", "particles", "scheme", "error", "relative error", "min p_h",
                   "max p_h", "exact min", "exact max", "particle balance", "rate imbalance",
                   "Picard its", "note"])
    table.rows = [[r.kappa, r.level, r.n_particles, r.scheme, r.error, r.relative_error,
                   r.minimum, r.maximum, r.exact_minimum, r.exact_maximum, r.particle_balance,
                   r.rate_imbalance, r.iterations, _refusal(r.message)] for r in rows]
    table.notes = [f"M = I outside, kappa I inside the circle; the manufactured inclusion "
                   f"solution of Table 1; relative error = error / ||p|| (eq. 40 norms); "
                   f"c = {smoothing_ratio:g}.", CONSERVATION_NOTE]
    return table


def distorted_table(rows, levels, smoothing_ratio):
    """Case c: highly distorted clouds."""
    table = Table("hard_c_distorted", "Hard case c: jitter 0.4 and smoothly distorted lattice",
                  ["cloud", "tensor", "scheme", "C_p", "alpha_p"] + _level_columns(levels)
                  + ["worst rate imbalance", "note"])
    for r in rows:
        messages = "; ".join(sorted({_refusal(m) for m in r.messages if m}))
        table.rows.append([r.cloud, r.tensor, r.scheme, *r.fit] + list(r.errors)
                          + [_nanmax(r.imbalances), messages])
    table.notes = ["smooth manufactured solution of Table 1 on the 4.9 m square; 'distorted "
                   "0.2' = distorted_lattice(amplitude=0.2) (smooth sine map); "
                   f"c = {smoothing_ratio:g}.", "worst rate imbalance: the largest over the "
                   "levels; " + CONSERVATION_NOTE.split("; ", 1)[1],
                   "consistent on 'distorted 0.2': its zero-flux boundary rows miss their "
                   "first-moment target there (a linear field with a no-flow wall is not "
                   "reproduced: error 2.7e-4 at h = 0.061), so its row rates at the boundary, "
                   "and its imbalance, are off by O(1)."]
    return table


def degenerate_table(rows):
    """Case d: degenerate neighbourhoods."""
    table = Table("hard_d_degenerate", "Hard case d: degenerate neighbourhoods",
                  ["case", "c", "scheme", "outcome", "fallback particles", "finite",
                   "max |p - p_exact|", "message"])
    table.rows = [[r.case, r.smoothing_ratio, r.scheme, r.outcome, r.fallback_particles,
                   r.finite if r.outcome.startswith("solved") else None, r.max_error, r.message]
                  for r in rows]
    table.notes = [
        f"unit-square lattice, spacing {DEGENERATE_SPACING} m, Shepard volumes, M = I, "
        "Dirichlet p = 1 + x + 2y on the box boundary (exact everywhere).",
        "isolated particle: one extra particle at (1.5, 0.5), 10 spacings from the rest.",
        "collinear neighbourhood: around the centre particle every particle within 2h is "
        f"removed except its own row, which zig-zags by {NEAR_COLLINEAR_OFFSET:g} spacings.",
        "Every case ends in a clear ValueError or in a finite solution (fallback = "
        "pseudo-inverse of a singular per-particle matrix).",
    ]
    return table


def nonlinear_table(rows, smoothing_ratio):
    """Case e: Picard and Newton for a pressure-dependent mobility."""
    table = Table("hard_e_nonlinear", "Hard case e: pressure-dependent mobility, Picard vs Newton",
                  ["mobility", "scheme", "method", "converged", "iterations", "final residual",
                   "damped steps", "smallest step", "Picard fallbacks",
                   "max |p_picard - p_newton|", "max |p - p_1D|", "particle balance",
                   "rate imbalance", "note"])
    table.rows = [[r.mobility, r.scheme, r.method, r.converged, r.iterations, r.residual,
                   r.damped_steps if r.method == "newton" else None,
                   r.smallest_step if r.method == "newton" else None,
                   r.fallbacks if r.method == "newton" else None, r.max_difference, r.max_error,
                   r.particle_balance, r.rate_imbalance, _refusal(r.message)] for r in rows]
    table.notes = [
        f"unit square, lattice spacing {NONLINEAR_SPACING:g} m, c = {smoothing_ratio:g}; p = 0 "
        "on x = 0, p = 1 on x = 1, no flow on y = 0, 1; start p = 0; rtol 1e-10.",
        "damped steps: Newton steps with line-search length < 1; smallest step 0 = no length "
        "reduced the residual and a Picard step was taken (counted in 'Picard fallbacks').",
        "p_1D: the exact solution F(p(x)) = x F(1), F = int m. It has a boundary layer at "
        "x = 0 (p reaches 0.3 within 0.02 m for m = 1e-2 + p^4), so max |p - p_1D| measures "
        "the resolution of the lattice, not the iteration.",
        CONSERVATION_NOTE + " The rates are those of the converged p (the flux forms: at the "
        "final iterate).",
    ]
    return table


def _nanmax(values):
    values = [v for v in values if v is not None and np.isfinite(v)]
    return max(values) if values else None


