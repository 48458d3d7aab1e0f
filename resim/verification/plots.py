"""PNG figures of the verification (matplotlib ``Figure`` objects, Agg canvas, no pyplot)."""

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import ListedColormap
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
    columns = min(max(len(schemes), 1), 3)
    rows = -(-max(len(schemes), 1) // columns)
    figure = Figure(figsize=(4.6 * columns, 3.8 * rows))
    colours = _colours(dict.fromkeys(c.cloud_name for c in chosen))
    for k, scheme in enumerate(schemes):
        axes = figure.add_subplot(rows, columns, k + 1)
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
    scheme (monotone hollow and larger: it lies on conservative where nothing is limited),
    line style = distribution; the legends below the panels."""
    panels = list(dict.fromkeys((s.case.tensor, s.case.inclusion) for s in series))
    schemes = list(dict.fromkeys(s.case.scheme for s in series))
    colours = _colours(schemes)
    markers = dict(zip(schemes, ["x", "o", "s", "^", "v", "d"]))
    styles = dict(zip(dict.fromkeys(s.case.distribution for s in series), ["-", "--", ":"]))
    figure = Figure(figsize=(10.0, 8.6))
    for k, (tensor, inclusion) in enumerate(panels):
        axes = figure.add_subplot(2, (len(panels) + 1) // 2, k + 1)
        for item in (s for s in series if (s.case.tensor, s.case.inclusion) == (tensor, inclusion)):
            axes.loglog([r.spacing for r in item.levels], [r.error for r in item.levels],
                        ls=styles[item.case.distribution], color=colours[item.case.scheme],
                        **_scheme_marker(item.case.scheme, markers))
        axes.set_title(f"{tensor}, {'with' if inclusion else 'without'} inclusion", fontsize=9)
        axes.set_xlabel("h [m]")
        axes.set_ylabel("||p - p_h||")
    _legends(figure, colours, markers, styles)
    figure.tight_layout(rect=(0, 0.05, 1, 1))
    figure.savefig(path, dpi=DPI)
    return path


def _scheme_marker(scheme, markers):
    """Marker keywords of a scheme's line."""
    marker = markers[scheme]
    if scheme == "monotone":
        return {"marker": marker, "ms": 8, "mfc": "none", "mew": 1.2}
    return {"marker": marker, "ms": 8 if marker == "x" else 4}


def _legends(figure, colours, markers, styles):
    """One legend row below the panels: schemes (colour, marker), distributions (line style)."""
    handles = [Line2D([], [], color=colours[s], ls="", **_scheme_marker(s, markers), label=s)
               for s in colours]
    handles += [Line2D([], [], color="k", ls=style, label=name) for name, style in styles.items()]
    figure.legend(handles=handles, fontsize=8, loc="lower center", ncol=len(handles),
                  frameon=False)


def plot_work_precision(lines, path):
    """Error against total wall time, one panel per problem, one line per scheme / c / jitter."""
    problems = list(dict.fromkeys(line.problem for line in lines))
    colours = _colours(dict.fromkeys(line.scheme for line in lines))
    figure = Figure(figsize=(7.5 * len(problems), 6.0))
    titles = {"smooth": "smooth solution, non-diagonal tensor (Table 1)",
              "anisotropic peak": "interior maximum, anisotropy 1000:1 at 30 deg"}
    for k, problem in enumerate(problems):
        axes = figure.add_subplot(1, len(problems), k + 1)
        for line in (item for item in lines if item.problem == problem):
            done = [p for p in line.points if np.isfinite(p.error)]
            if not done:
                continue
            slope, factor = seconds_per_digit(line)
            monotone = line.scheme == "monotone"
            axes.loglog([p.total_seconds for p in done], [p.error for p in done],
                        color=colours[line.scheme], ls=LINE_STYLES.get(line.jitter, "-"),
                        marker=MARKERS.get(line.smoothing_ratio, "o"),
                        ms=7 if monotone else 4, mfc="none" if monotone else None,
                        lw=2.0 if monotone else 1.2,
                        label=f"{line.label} (x{factor:.3g}/digit)")
        axes.set_xlabel("total wall time per solve [s] (cloud + setup + assembly + solve)")
        axes.set_ylabel("||p - p_h|| (eq. 40)")
        axes.set_title(f"work-precision: {titles.get(problem, problem)}", fontsize=10)
        axes.grid(True, which="major", lw=0.4, alpha=0.5)
        entries = len(axes.get_lines())
        axes.legend(fontsize=7, ncol=3 if entries > 12 else 2, loc="upper center",
                    bbox_to_anchor=(0.5, -0.13), frameon=False)
    figure.tight_layout()
    figure.savefig(path, dpi=DPI, bbox_inches="tight")
    return path


def _violation(row):
    """How far a row's range leaves its bounds (0 inside; NaN if refused)."""
    if row.message:
        return float("nan")
    return max(row.lower - row.minimum, row.maximum - row.upper, 0.0)


FLOOR = 1e-16
"""Where a range inside its bounds is drawn on the log axis of the violations."""


def plot_maximum_principle(rows, path, case="no-flow, two fixed", angle=30.0):
    """Top: the pressure of ``case`` at ``angle`` on the jittered cloud for the old default
    (consistent), the conservative and the monotone scheme, coloured on [0, 1] with the
    particles below 0 in blue and above 1 in red; bottom: how far each scheme leaves the
    bounds against the angle, one panel per case, line style per cloud."""
    cases = list(dict.fromkeys(r.case for r in rows))
    clouds = list(dict.fromkeys(r.cloud for r in rows))
    schemes = list(dict.fromkeys(r.scheme for r in rows if not r.message))
    colours = _colours(schemes)
    figure = Figure(figsize=(4.8 * max(len(cases), 3), 9.5))
    shown = [r for r in rows if r.case == case and r.cloud == clouds[-1] and r.angle == angle
             and r.scheme in ("consistent", "conservative", "monotone") and not r.message]
    palette = ListedColormap(colormaps["Greys"](np.linspace(0.2, 0.95, 256))).with_extremes(
        under="tab:blue", over="tab:red")
    for k, row in enumerate(shown):
        axes = figure.add_subplot(2, max(len(cases), 3), k + 1)
        image = axes.scatter(row.points[:, 0], row.points[:, 1], c=row.pressure, s=7,
                             cmap=palette, vmin=0.0, vmax=1.0)
        fixed = row.fixed
        axes.plot(row.points[fixed, 0], row.points[fixed, 1], "*", color="gold", mec="k",
                  ms=12)
        axes.set_aspect("equal")
        outside = int(np.count_nonzero((row.pressure < -1e-12) | (row.pressure > 1 + 1e-12)))
        label = " (old default)" if row.scheme == "consistent" else ""
        axes.set_title(f"{row.scheme}{label}: p in [{row.minimum:.3g}, {row.maximum:.3g}], "
                       f"{outside} particles outside\n{case}, {angle:g} deg, {row.cloud}",
                       fontsize=8)
        figure.colorbar(image, ax=axes, shrink=0.8, extend="both",
                        label="p (blue: < 0, red: > 1)")
    styles = dict(zip(clouds, ["-", "--", ":"]))
    columns = max(len(cases), 3)
    for k, name in enumerate(cases):
        axes = figure.add_subplot(2, columns, columns + k + 1)
        for scheme in schemes:
            for cloud in clouds:
                chosen = [r for r in rows if (r.case, r.cloud, r.scheme) == (name, cloud, scheme)]
                values = [max(_violation(r), FLOOR) for r in chosen]
                axes.semilogy([r.angle for r in chosen], values, color=colours[scheme],
                              ls=styles[cloud], marker="o", ms=3,
                              label=scheme if cloud == clouds[0] else None)
        axes.axhline(1e-12, color="grey", lw=0.8, ls=":", label="tolerance 1e-12"
                     if k == 0 else None)
        axes.set_title(f"{name}: distance outside the bounds", fontsize=9)
        axes.set_xlabel("angle of the large principal axis [deg]")
        axes.set_ylabel(f"max(lower - min p, max p - upper, 0) (0 drawn at {FLOOR:g})",
                        fontsize=8)
        if k == 0:
            handles, labels = axes.get_legend_handles_labels()
            handles += [Line2D([], [], color="k", ls=styles[c], label=c) for c in clouds]
            axes.legend(handles=handles, fontsize=7, loc="center right")
    return _save(figure, path)
