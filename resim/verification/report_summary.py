"""The summary table of ``resim verify``: one row per scheme, the headline number of every
experiment (the details are in the tables of :mod:`resim.verification.report_tables` and
:mod:`resim.verification.report_conservation`)."""

import numpy as np

from .paper_experiments import linear_errors, zone_errors
from .report_conservation import maximum_principle_summary
from .tables import Table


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
    if chosen and all(r.converged is None for r in chosen):
        return "refused"
    return f"{sum(bool(r.converged) for r in chosen)}/{len(chosen)}" if chosen else None


def _imbalance_summary(series, scheme):
    """Worst rate imbalance at the finest level solved over the Table 1 rows."""
    finest = []
    for item in (s for s in series if s.case.scheme == scheme):
        done = [r for r in item.levels if np.isfinite(r.rate_imbalance)]
        if done:
            finest.append(done[-1].rate_imbalance)
    return _max_or_none(finest)


def scheme_summary_table(results, schemes):
    """One row per scheme with the headline number of every experiment.

    ``results``: {"fig1": checks, "fig2": checks, "table1": series, "hard": {letter: rows},
    "maximum": case f rows (optional)}.
    """
    table = Table("summary", "Summary per scheme",
                  ["scheme", "Fig.1a rel. error", "Fig.1b rel. error",
                   "Fig.2 rel. error beyond 4h", "alpha_p no inclusion", "alpha_p inclusion",
                   "rate imbalance (Table 1)", "max principle (a)",
                   "contrast 1e+-4 rel. error (b)", "alpha_p distorted (c)",
                   "Newton converged (e)", "max principle (f)"])
    hard = results["hard"]
    maximum = results.get("maximum", [])
    for scheme in schemes:
        table.rows.append([
            scheme,
            _linear_summary(results["fig1"], scheme, "(a) constant"),
            _linear_summary(results["fig1"], scheme, "(b) linear heterogeneous"),
            _quadratic_summary(results["fig2"], scheme),
            _alpha_text(results["table1"], scheme, False),
            _alpha_text(results["table1"], scheme, True),
            _imbalance_summary(results["table1"], scheme),
            _maximum_principle(hard["a"], scheme),
            _contrast_summary(hard["b"], scheme),
            _range_text([r.fit[1] for r in hard["c"] if r.scheme == scheme]),
            _newton_summary(hard["e"], scheme),
            maximum_principle_summary(maximum, scheme),
        ])
    table.notes = [
        "Fig. 1/2 columns: worst relative operator error over the uniform and jittered clouds, "
        "boundary rows left out (round-off ~1e-13; '-' = the scheme takes isotropic mobility "
        "only); Fig. 2 counts only the particles beyond 4h from the boundary.",
        "alpha_p: range of the fitted rates over the Table 1 rows (paper: 1.73 .. 1.99 "
        "without inclusion); contrast: worst relative error at the finest level of case b.",
        "rate imbalance: the worst over the Table 1 rows at the finest level solved (flux "
        "forms: round-off or the linear solver's tolerance; see table1_conservation).",
        "max principle (a): every interior pressure of case a inside [0, 1] (otherwise the "
        "range); (f): the solved rows of case f inside their bounds (otherwise the lowest "
        "minimum); 'refused': the scheme takes no pressure-dependent mobility.",
    ]
    return table
