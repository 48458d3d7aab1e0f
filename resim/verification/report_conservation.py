"""Tables of conservation (Table 1) and of the maximum principle (hard case f).

Results come from :mod:`resim.verification.convergence` (LevelResult.particle_balance,
.rate_imbalance) and :mod:`resim.verification.monotonicity` (MonotoneRow); no numbers are
computed here beyond maxima over levels and angles.
"""

import numpy as np

from .monotonicity import (BOUND_TOLERANCE, FIXED_SQUARE, HIGH_POINT, LOW_POINT, RATIO,
                           WELL_RATE)
from .report_tables import CONSERVATION_NOTE, refusal_text
from .solving import MAX_DIRECT_PARTICLES
from .tables import Table


def _worst(values):
    values = [v for v in values if v is not None and np.isfinite(v)]
    return max(values) if values else None


def _flux_forms(series):
    """Schemes with a finite particle balance somewhere (the flux forms)."""
    return [s for s in dict.fromkeys(item.case.scheme for item in series)
            if any(np.isfinite(r.particle_balance) for item in series if item.case.scheme == s
                   for r in item.levels)]


def table1_conservation_table(series):
    """Table 1: rate imbalance per scheme at the finest level solved, and the flux forms'
    particle balance (worst over the levels)."""
    schemes = list(dict.fromkeys(item.case.scheme for item in series))
    flux_forms = _flux_forms(series)
    rows = {}
    for item in series:
        key = (item.case.tensor, item.case.distribution, item.case.inclusion)
        rows.setdefault(key, {})[item.case.scheme] = item
    table = Table("table1_conservation", "Table 1, conservation: rate imbalance and particle "
                  "balance", ["tensor", "distribution", "inclusion"]
                  + [f"imbalance {s}" for s in schemes]
                  + [f"particle balance {s}" for s in flux_forms])
    for (tensor, distribution, inclusion), by_scheme in rows.items():
        finest = [_finest(by_scheme.get(s), "rate_imbalance") for s in schemes]
        balance = [_worst([r.particle_balance for r in by_scheme[s].levels])
                   if s in by_scheme else None for s in flux_forms]
        table.rows.append([tensor, distribution, "yes" if inclusion else "no"] + finest + balance)
    table.notes = [
        "imbalance <scheme>: the rate imbalance of the finest level the scheme solved; "
        "particle balance: the worst over the levels. " + CONSERVATION_NOTE,
        "The flux forms' particle balance is the linear solver's: 'auto' solves up to 50,000 "
        "non-zeros by LU (round-off, ~1e-14) and larger systems by AMG-GMRES to a relative "
        "residual of 1e-10 (particle balances ~1e-10 .. 1e-8 at 6,561 .. 103,041 particles); "
        "the monotone scheme's Picard steps solve to 1e-12 but its iteration stops at a "
        "change of 1e-8 of the range (balances up to ~3e-8 where it limits).",
        "The paper schemes' rows at the box-boundary particles are point values of the "
        "operator, not balances (no boundary flux in them): their rates there, and so their "
        "imbalance, are O(1). consistent's boundary rows are balances (zero-flux first "
        "moment): its imbalance is the rate its operator creates inside.",
        "'-': not applicable (scalar takes isotropic mobility only) or not solved (the "
        f"tensor scheme is solved by LU, skipped above {MAX_DIRECT_PARTICLES} particles).",
    ]
    return table


def _finest(item, attribute):
    if item is None:
        return None
    done = [r for r in item.levels if np.isfinite(getattr(r, attribute))]
    return getattr(done[-1], attribute) if done else None


# --- hard case f ------------------------------------------------------------------------

def _bounds_text(row):
    upper = "inf" if not np.isfinite(row.upper) else f"{row.upper:g}"
    return f"[{row.lower:g}, {upper}]"


def _keys(rows):
    return list(dict.fromkeys((r.case, r.cloud, r.angle) for r in rows))


def maximum_principle_table(rows, smoothing_ratio):
    """Case f: the free particles' pressure range per scheme and who stays inside the bounds."""
    schemes = list(dict.fromkeys(r.scheme for r in rows))
    by_key = {(r.case, r.cloud, r.angle, r.scheme): r for r in rows}
    columns = ["case", "cloud", "angle", "bounds"]
    for scheme in schemes:
        columns += [f"min {scheme}", f"max {scheme}"]
    table = Table("hard_f_maximum_principle", "Hard case f: maximum principle, anisotropy "
                  "1000:1 at several angles", columns + ["inside the bounds"])
    refusals = {}
    for case, cloud, angle in _keys(rows):
        chosen = [by_key[case, cloud, angle, s] for s in schemes]
        cells = [case, cloud, angle, _bounds_text(chosen[0])]
        for row in chosen:
            if row.message:
                refusals.setdefault(row.scheme, refusal_text(row.message))
                cells += ["refused", "refused"]
            else:
                cells += [row.minimum, row.maximum]
        inside = [r.scheme for r in chosen if r.inside]
        cells.append(", ".join(inside) if inside else "none")
        table.rows.append(cells)
    table.notes = maximum_principle_notes(smoothing_ratio) + [
        f"{scheme}: {reason}" for scheme, reason in refusals.items()]
    return table


def maximum_principle_notes(smoothing_ratio):
    """What case f solves, in sentences."""
    return [
        f"unit square, K = R(angle) diag(1, {RATIO:g}) R(angle)^T (angle of the large axis to "
        f"x), no source unless said, c = {smoothing_ratio:g}; min / max over the free "
        "particles (the prescribed ones hold the bounds' values).",
        "Dirichlet, fixed square: p = 0 on the box boundary, p = 1 at the particles in "
        f"[{FIXED_SQUARE[0]:.4g}, {FIXED_SQUARE[1]:.4g}]^2; bounds [0, 1].",
        f"no-flow, two fixed: no flow through the box boundary, p = 1 at the particle nearest "
        f"{HIGH_POINT}, p = 0 at the one nearest {LOW_POINT} (the issue's case); bounds [0, 1].",
        f"no-flow, well pair: no flow through the box boundary, an injector of {WELL_RATE:g} "
        f"m^2/s at the particle nearest {HIGH_POINT} (g = rate / V), the producer at p = 0 at "
        f"the one nearest {LOW_POINT}. A positive source only raises the pressure: the lower "
        "bound is 0 and there is no upper one. For a linear scheme its solution is the "
        "two-fixed one times the injector's pressure (the fixed value replaced by the rate it "
        "draws), so it tests what the monotone scheme does with a source.",
        f"inside the bounds: every free pressure within them to {BOUND_TOLERANCE:g}.",
    ]


def monotone_table(rows):
    """Case f, the monotone scheme: range, Picard iterations, conservation, cost."""
    linear = {(r.case, r.cloud, r.angle): r for r in rows if r.scheme == "conservative"}
    chosen = [r for r in rows if r.scheme == "monotone"]
    table = Table("hard_f_monotone", "Hard case f: the monotone scheme's iteration, "
                  "conservation and cost", ["case", "cloud", "angle", "min p", "max p", "inside",
                                            "max at injector", "Picard its", "converged",
                                            "last change", "limited faces", "particle balance",
                                            "rate imbalance", "seconds",
                                            "conservative seconds", "note"])
    for r in chosen:
        other = linear.get((r.case, r.cloud, r.angle))
        table.rows.append([r.case, r.cloud, r.angle, r.minimum, r.maximum, r.inside,
                           r.peak_at_source, r.iterations, r.converged, r.last_change,
                           r.limited_faces,
                           r.particle_balance, r.rate_imbalance, r.seconds,
                           other.seconds if other else None, refusal_text(r.message)])
    table.notes = [
        "The Picard iteration stops when no pressure moves by more than 1e-8 of the range in a "
        "step, or after 400 steps (converged 'no'); every iterate is an M-matrix solve, so it "
        "is inside the bounds whether converged or not, but an unconverged iterate's fluxes "
        "do not balance: its particle balance and rate imbalance are reported as they are. "
        "last change: the largest change of the last step over the range (0: the linear "
        "solution needed no limiting).",
        "max at injector: the largest pressure sits at the injector (the well pair).",
        "seconds: wall time of the solve (setup, assembly, the iteration); conservative "
        "seconds: the linear conservative scheme on the same case.",
        CONSERVATION_NOTE,
    ]
    return table


def maximum_principle_conservation_table(rows):
    """Case f: the worst rate imbalance per scheme (over the angles) and the flux forms'
    worst particle balance, per case and cloud."""
    schemes = list(dict.fromkeys(r.scheme for r in rows))
    flux_forms = [s for s in schemes
                  if any(np.isfinite(r.particle_balance) for r in rows if r.scheme == s)]
    table = Table("hard_f_conservation", "Hard case f: conservation (worst over the angles)",
                  ["case", "cloud"] + [f"imbalance {s}" for s in schemes]
                  + [f"particle balance {s}" for s in flux_forms])
    for case, cloud in dict.fromkeys((r.case, r.cloud) for r in rows):
        here = [r for r in rows if (r.case, r.cloud) == (case, cloud)]
        table.rows.append([case, cloud]
                          + [_worst([r.rate_imbalance for r in here if r.scheme == s])
                             for s in schemes]
                          + [_worst([r.particle_balance for r in here if r.scheme == s])
                             for s in flux_forms])
    table.notes = [CONSERVATION_NOTE, "'-': the scheme refused every angle of the case."]
    return table


def maximum_principle_summary(rows, scheme):
    """'yes (k/k)' when every solved row of a scheme is inside its bounds, else
    'no (k/n inside; min .. max)'; None when the scheme solved none."""
    chosen = [r for r in rows if r.scheme == scheme and not r.message]
    if not chosen:
        return None
    inside = sum(bool(r.inside) for r in chosen)
    if inside == len(chosen):
        return f"yes ({inside}/{len(chosen)})"
    low = min(r.minimum for r in chosen)
    return f"no ({inside}/{len(chosen)} inside; min {low:.3g})"
