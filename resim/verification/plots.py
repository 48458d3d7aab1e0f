"""PNG figures of the verification (matplotlib ``Figure`` objects, Agg canvas, no pyplot)."""

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .problems import distance_to_box_boundary
from .work_precision import seconds_per_digit

DPI = 110
LINE_STYLES = {0.0: "-", 0.1: "--", 0.25: ":", 0.4: "-."}
MARKERS = {1.2: "o", 1.5: "s", 2.0: "^"}


def _colours(names):
    cycle = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    return {name: cycle[k % len(cycle)] for k, name in enumerate(names)}


def _save(figure, path):
    figure.tight_layout()
    figure.savefig(path, dpi=DPI)
    return path


def plot_linear_operator(checks, path, scheme="tensor"):
    """Fig. 1: discrete and exact div(M grad p) along the particles, one panel per field/cloud."""
    chosen = [c for c in checks if c.scheme == scheme and c.numerical is not None]
    figure = Figure(figsize=(5.0 * max(len(chosen), 1) / 2, 7.5))
    for k, check in enumerate(chosen):
        axes = figure.add_subplot(2, (len(chosen) + 1) // 2, k + 1)
        index = np.arange(check.exact.size)
        axes.plot(index, check.exact, "k-", lw=2, label="analytical")
        axes.plot(index, check.numerical, "r.", ms=3, label=f"numerical ({scheme})")
        span = max(np.abs(check.exact).max(), 1.0)
        axes.set_ylim(check.exact.min() - 0.5 * span, check.exact.max() + 0.5 * span)
        axes.set_title(f"{check.field}, {check.cloud_name}", fontsize=9)
        axes.set_xlabel("particle index")
        axes.set_ylabel("div(M grad p)")
        axes.legend(fontsize=8)
    return _save(figure, path)


def plot_quadratic_errors(checks, path):
    """Fig. 2: |error| against distance to the boundary (in h), one panel per scheme."""
    chosen = [c for c in checks if c.numerical is not None]
    schemes = list(dict.fromkeys(c.scheme for c in chosen))
    figure = Figure(figsize=(4.2 * max(len(schemes), 1), 3.8))
    colours = _colours(dict.fromkeys(c.cloud_name for c in chosen))
    for k, scheme in enumerate(schemes):
        axes = figure.add_subplot(1, len(schemes), k + 1)
        for check in (c for c in chosen if c.scheme == scheme):
            distance = distance_to_box_boundary(check.cloud.points) / check.cloud.smoothing
            error = np.maximum(np.abs(check.error), 1e-16)
            axes.semilogy(distance, error, ".", ms=3, color=colours[check.cloud_name],
                          label=check.cloud_name)
        axes.axvline(2.0, color="grey", lw=0.8, ls="--")
        axes.axvline(4.0, color="grey", lw=0.8, ls=":")
        axes.set_title(f"{scheme}: |S p + 91|", fontsize=9)
        axes.set_xlabel("distance to boundary / h")
        axes.set_ylabel("|error|")
        axes.legend(fontsize=8)
    return _save(figure, path)


def plot_convergence(series, path):
    """Table 1: error against h, one panel per (tensor, inclusion); colour and marker =
    scheme, line style = distribution."""
    panels = list(dict.fromkeys((s.case.tensor, s.case.inclusion) for s in series))
    schemes = list(dict.fromkeys(s.case.scheme for s in series))
    colours = _colours(schemes)
    markers = dict(zip(schemes, ["x", "o", "s", "^", "v", "d"]))
    styles = dict(zip(dict.fromkeys(s.case.distribution for s in series), ["-", "--", ":"]))
    figure = Figure(figsize=(10.0, 8.0))
    for k, (tensor, inclusion) in enumerate(panels):
        axes = figure.add_subplot(2, (len(panels) + 1) // 2, k + 1)
        for item in (s for s in series if (s.case.tensor, s.case.inclusion) == (tensor, inclusion)):
            axes.loglog([r.spacing for r in item.levels], [r.error for r in item.levels],
                        marker=markers[item.case.scheme], color=colours[item.case.scheme],
                        ms=8 if markers[item.case.scheme] == "x" else 4,
                        ls=styles[item.case.distribution])
        axes.set_title(f"{tensor}, {'with' if inclusion else 'without'} inclusion", fontsize=9)
        axes.set_xlabel("h [m]")
        axes.set_ylabel("||p - p_h||")
        if k == 0:
            _legends(axes, colours, markers, styles)
    return _save(figure, path)


def _legends(axes, colours, markers, styles):
    """Two legends: schemes (colour, marker) and distributions (line style)."""
    schemes = [Line2D([], [], color=colours[s], marker=markers[s], ls="", label=s) for s in colours]
    lines = [Line2D([], [], color="k", ls=style, label=name) for name, style in styles.items()]
    first = axes.legend(handles=schemes, fontsize=7, loc="lower right")
    axes.add_artist(first)
    axes.legend(handles=lines, fontsize=7, loc="upper left")


def plot_work_precision(lines, path):
    """Error against total wall time, one line per scheme / c / jitter."""
    colours = _colours(dict.fromkeys(line.scheme for line in lines))
    figure = Figure(figsize=(8.0, 6.0))
    axes = figure.add_subplot(1, 1, 1)
    for line in lines:
        done = [p for p in line.points if np.isfinite(p.error)]
        if not done:
            continue
        slope, factor = seconds_per_digit(line)
        axes.loglog([p.total_seconds for p in done], [p.error for p in done],
                    color=colours[line.scheme], ls=LINE_STYLES.get(line.jitter, "-"),
                    marker=MARKERS.get(line.smoothing_ratio, "o"), ms=4,
                    label=f"{line.label} (x{factor:.3g}/digit)")
    axes.set_xlabel("total wall time per solve [s] (cloud + setup + assembly + solve)")
    axes.set_ylabel("||p - p_h|| (eq. 40)")
    axes.set_title("work-precision, non-diagonal tensor", fontsize=10)
    axes.legend(fontsize=6, ncol=2)
    return _save(figure, path)

