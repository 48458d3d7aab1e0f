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
from .work_precision import WORK_TENSOR, seconds_per_digit

REFUSED = "n/a (isotropic only)"


def _refusal(message):
    """Short text for a refused case."""
    if "isotropic mobility" in message:
        return REFUSED
    return message if len(message) <= 160 else message[:157] + "..."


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
                  ["scheme", "c", "jitter", "level", "particles", "nnz", "error", "cloud s",
                   "setup s", "assembly s", "solve s", "total s", "note"])
    for line in lines:
        for p in line.points:
            table.rows.append([line.scheme, line.smoothing_ratio, line.jitter, p.level,
                               p.n_particles, p.nnz, p.error, p.cloud_seconds, p.setup_seconds,
                               p.assembly_seconds, p.solve_seconds, p.total_seconds, p.message])
    table.notes = [
        f"Table 1's {WORK_TENSOR} tensor without inclusion (smooth manufactured solution).",
        "cloud = generator incl. neighbour lists; setup = geometry + pattern "
        "(info.setup_seconds); assembly = matrix values; solve = linear solver; "
        "total = their sum. Wall times on this machine, after one warm-up solve per scheme.",
    ]
    return table


def seconds_per_digit_table(lines):
    """Slope of log10 error against log10 time and the time factor per extra digit."""
    table = Table("seconds_per_digit", "Work-precision: cost of one more correct digit",
                  ["scheme", "c", "jitter", "slope d log10(e) / d log10(t)",
                   "time factor per digit", "finest error", "finest total s"])
    for line in lines:
        slope, factor = seconds_per_digit(line)
        done = [p for p in line.points if np.isfinite(p.error)]
        table.rows.append([line.scheme, line.smoothing_ratio, line.jitter, slope, factor,
                           done[-1].error if done else None,
                           done[-1].total_seconds if done else None])
    table.notes = ["time factor per digit = 10**(-1/slope): how many times longer a run takes "
                   "for 10x less error (inf: the error does not fall with time)."]
    return table


# --- hard cases -------------------------------------------------------------------------

def anisotropy_table(rows, smoothing_ratio):
    """Case a: interior pressure range and the discrete maximum principle."""
    table = Table("hard_a_rotated_anisotropy", "Hard case a: rotated anisotropy 1000:1, 40 degrees",
                  ["cloud", "particles", "scheme", "min interior p", "max interior p",
                   "inside [0, 1]", "note"])
    table.rows = [[r.cloud, r.n_particles, r.scheme, r.minimum, r.maximum,
                   r.bounded if not r.message else None, r.message] for r in rows]
    table.notes = [
        f"unit square, K = R(40) diag(1, 1e-3) R(40)^T = {np.round(ANISOTROPY, 4).tolist()}, "
        "no source; p = 1 on {y=0, x<=0.2} and {x=0, y<=0.2}, 0 on {y=1, x>=0.8} and "
        f"{{x=1, y>=0.8}}, 0.5 elsewhere on the boundary; c = {smoothing_ratio:g}. "
        "The exact solution lies in [0, 1] (maximum principle)."]
    return table


def contrast_table(rows, smoothing_ratio):
    """Case b: high-contrast inclusion."""
    table = Table("hard_b_contrast", "Hard case b: inclusion with contrast 1e-4 and 1e4",
                  ["kappa", "level", "particles", "scheme", "error", "relative error", "min p_h",
                   "max p_h", "exact min", "exact max", "note"])
    table.rows = [[r.kappa, r.level, r.n_particles, r.scheme, r.error, r.relative_error,
                   r.minimum, r.maximum, r.exact_minimum, r.exact_maximum, r.message]
                  for r in rows]
    table.notes = [f"M = I outside, kappa I inside the circle; the manufactured inclusion "
                   f"solution of Table 1; relative error = error / ||p|| (eq. 40 norms); "
                   f"c = {smoothing_ratio:g}."]
    return table


def distorted_table(rows, levels, smoothing_ratio):
    """Case c: highly distorted clouds."""
    table = Table("hard_c_distorted", "Hard case c: jitter 0.4 and smoothly distorted lattice",
                  ["cloud", "tensor", "scheme", "C_p", "alpha_p"] + _level_columns(levels)
                  + ["note"])
    for r in rows:
        messages = "; ".join(sorted({m for m in r.messages if m}))
        table.rows.append([r.cloud, r.tensor, r.scheme, *r.fit] + list(r.errors)
                          + [_refusal(messages)])
    table.notes = ["smooth manufactured solution of Table 1 on the 4.9 m square; 'distorted "
                   "0.2' = distorted_lattice(amplitude=0.2) (smooth sine map); "
                   f"c = {smoothing_ratio:g}."]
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
                   "max |p_picard - p_newton|", "max |p - p_1D|", "note"])
    table.rows = [[r.mobility, r.scheme, r.method, r.converged, r.iterations, r.residual,
                   r.damped_steps if r.method == "newton" else None,
                   r.smallest_step if r.method == "newton" else None,
                   r.fallbacks if r.method == "newton" else None, r.max_difference, r.max_error,
                   _refusal(r.message)] for r in rows]
    table.notes = [
        f"unit square, lattice spacing {NONLINEAR_SPACING:g} m, c = {smoothing_ratio:g}; p = 0 "
        "on x = 0, p = 1 on x = 1, no flow on y = 0, 1; start p = 0; rtol 1e-10.",
        "damped steps: Newton steps with line-search length < 1; smallest step 0 = no length "
        "reduced the residual and a Picard step was taken (counted in 'Picard fallbacks').",
        "p_1D: the exact solution F(p(x)) = x F(1), F = int m. It has a boundary layer at "
        "x = 0 (p reaches 0.3 within 0.02 m for m = 1e-2 + p^4), so max |p - p_1D| measures "
        "the resolution of the lattice, not the iteration.",
    ]
    return table


# --- summary ----------------------------------------------------------------------------

def _max_or_none(values):
    values = [v for v in values if v is not None and np.isfinite(v)]
    return max(values) if values else None


def _range_text(values):
    values = [v for v in values if np.isfinite(v)]
    return f"{min(values):.2f} .. {max(values):.2f}" if values else "-"


def _linear_summary(checks, scheme, field):
    """Worst max |error| off the boundary over the clouds, relative to max |exact| (or to
    the round-off scale where the exact operator vanishes)."""
    relative = []
    for check in (c for c in checks if c.scheme == scheme and c.field == field and not c.message):
        reference = float(np.abs(check.exact).max())
        relative.append(linear_errors(check)["off boundary"]
                        / (reference if reference > 0 else check.scale))
    return _max_or_none(relative)


def _quadratic_summary(checks, scheme):
    chosen = [c for c in checks if c.scheme == scheme and c.message == ""]
    return _max_or_none([zone_errors(c)["beyond 4h"] / np.abs(c.exact).max() for c in chosen])


def _alpha_text(series, scheme, inclusion):
    return _range_text([s.fit[1] for s in series
                        if s.case.scheme == scheme and s.case.inclusion == inclusion])


def _maximum_principle(rows, scheme):
    chosen = [r for r in rows if r.scheme == scheme and not r.message]
    if not chosen:
        return None
    low, high = min(r.minimum for r in chosen), max(r.maximum for r in chosen)
    return "yes" if all(r.bounded for r in chosen) else f"no ({low:.3g} .. {high:.3g})"


def _contrast_summary(rows, scheme):
    finest = max((r.level for r in rows), default=None)
    return _max_or_none([r.relative_error for r in rows
                         if r.scheme == scheme and r.level == finest])


def _newton_summary(rows, scheme):
    chosen = [r for r in rows if r.scheme == scheme and r.method == "newton"]
    return f"{sum(r.converged for r in chosen)}/{len(chosen)}" if chosen else None


def scheme_summary_table(results, schemes):
    """One row per scheme with the headline number of every experiment.

    ``results``: {"fig1": checks, "fig2": checks, "table1": series, "hard": {letter: rows}}.
    """
    table = Table("summary", "Summary per scheme",
                  ["scheme", "Fig.1a rel. error", "Fig.1b rel. error",
                   "Fig.2 rel. error beyond 4h", "alpha_p no inclusion", "alpha_p inclusion",
                   "max principle (a)", "contrast 1e+-4 rel. error (b)", "alpha_p distorted (c)",
                   "Newton converged (e)"])
    hard = results["hard"]
    for scheme in schemes:
        table.rows.append([
            scheme,
            _linear_summary(results["fig1"], scheme, "(a) constant"),
            _linear_summary(results["fig1"], scheme, "(b) linear heterogeneous"),
            _quadratic_summary(results["fig2"], scheme),
            _alpha_text(results["table1"], scheme, False),
            _alpha_text(results["table1"], scheme, True),
            _maximum_principle(hard["a"], scheme),
            _contrast_summary(hard["b"], scheme),
            _range_text([r.fit[1] for r in hard["c"] if r.scheme == scheme]),
            _newton_summary(hard["e"], scheme),
        ])
    table.notes = [
        "Fig. 1/2 columns: worst relative operator error over the uniform and jittered clouds, "
        "boundary rows left out (round-off ~1e-13; '-' = the scheme takes isotropic mobility "
        "only); Fig. 2 counts only the particles beyond 4h from the boundary.",
        "alpha_p: range of the fitted rates over the Table 1 rows (paper: 1.73 .. 1.99 "
        "without inclusion); contrast: worst relative error at the finest level of case b.",
        "max principle: every interior pressure of case a inside [0, 1] (otherwise the range).",
    ]
    return table
