#!/usr/bin/env python
"""Picard against Newton on the stress-sensitive waterflood: iterations and wall time.

Runs cases/stress_sensitive.toml (k = k0 exp(c_k (p - p0)), a nonlinear pressure
equation at every update) once with ``method = "picard"`` and once with
``method = "newton"`` in one process, after a small warm-up run of each (numba
compile or cache load, solver imports) that is not counted, and prints:

* a Markdown table: method, nonlinear iterations (total, and per pressure update at
  the reports), pressure solves, pressure wall time, total wall time, and seconds
  per nonlinear iteration;
* the ratios Newton / Picard of the iterations and of the pressure and total times;
* the largest difference of the final pressures (and of the well BHPs), absolute and
  relative to the largest final pressure: both methods iterate to the same scaled
  residual, so this is the nonlinear tolerance, not a modelling difference.

Usage::

    python benchmarks/nonlinear_methods.py                 # the shipped case (15 m, ~30 s)
    python benchmarks/nonlinear_methods.py --spacing 30    # coarser cloud (~10 s)
    python benchmarks/nonlinear_methods.py --end-pvi 0.2 --repeat 3

Timings on the shared 2-core machine vary by tens of per cent with other load; the
two methods run back to back, so their ratio is steadier than either time.
"""

import argparse
import os
import time
from pathlib import Path

from resim import numba_cache

numba_cache.configure()   # this script owns its process: key numba's cache by resim's sources

import numpy as np

from resim.scene.reader import load_case
from resim.simulator.run import run

DEFAULT_CASE = Path(__file__).resolve().parents[1] / "cases" / "stress_sensitive.toml"
METHODS = ("picard", "newton")
WARMUP_SPACING = 60.0          # 10 x 10 particles on the 600 m square
WARMUP_END_PVI = 0.02
BAR = 1e5


def load(path, method, spacing=None, end_pvi=None):
    """The case of ``path`` with the nonlinear ``method`` (and a spacing [m], end PVI)."""
    case = load_case(path)
    if "pressure-dependence" not in case.effects:
        raise SystemExit(f"{path}: the scene does not call for 'pressure-dependence'")
    case.effects["pressure-dependence"].method = method
    if spacing is not None:
        case.particles.spacing = spacing
    if end_pvi is not None:
        case.schedule.end_pvi = end_pvi
        if case.schedule.report_every_pvi is not None:
            case.schedule.report_every_pvi = min(case.schedule.report_every_pvi, end_pvi)
    return case


def timed(path, method, spacing, end_pvi, repeat):
    """(dataset, summary, wall [s]) of the fastest of ``repeat`` runs."""
    best = None
    for _ in range(repeat):
        case = load(path, method, spacing, end_pvi)
        start = time.perf_counter()
        dataset, summary = run(case, return_summary=True)
        wall = time.perf_counter() - start
        if best is None or wall < best[2]:
            best = (dataset, summary, wall)
    return best


def warm_up(path):
    start = time.perf_counter()
    for method in METHODS:
        run(load(path, method, WARMUP_SPACING, WARMUP_END_PVI))
    return time.perf_counter() - start


def table(results):
    lines = ["| method | nonlinear it. | it. per update (reports) | pressure solves | "
             "pressure s | total s | pressure s per it. |",
             "|---|---|---|---|---|---|---|"]
    for method, (dataset, summary, wall) in results.items():
        per_update = dataset["step_nonlinear_iterations"].values
        lines.append(f"| {method} | {summary.nonlinear_iterations} | {per_update.min()}-"
                     f"{per_update.max()} | {summary.pressure_solves} | "
                     f"{summary.pressure_seconds:.2f} | {wall:.2f} | "
                     f"{summary.pressure_seconds / max(summary.nonlinear_iterations, 1):.4f} |")
    return "\n".join(lines)


def ratios(results):
    (_, picard, picard_wall), (_, newton, newton_wall) = (results[m] for m in METHODS)
    return (f"Newton / Picard: iterations {newton.nonlinear_iterations / picard.nonlinear_iterations:.2f}, "
            f"pressure time {newton.pressure_seconds / picard.pressure_seconds:.2f}, "
            f"total time {newton_wall / picard_wall:.2f}")


def differences(results):
    picard, newton = (results[m][0] for m in METHODS)
    lines = []
    if not np.allclose(picard["time"].values, newton["time"].values, rtol=1e-10):
        lines.append("warning: the report times differ between the methods")
    for name, label in (("pressure", "final pressure"), ("well_bhp", "final well BHP")):
        a, b = picard[name].values[-1], newton[name].values[-1]
        largest = float(np.abs(a - b).max())
        lines.append(f"largest difference of the {label}: {largest:.3e} Pa = {largest / BAR:.3e} bar "
                     f"({largest / np.abs(a).max():.2e} of the largest)")
    saturation = float(np.abs(picard["water_saturation"].values[-1] -
                              newton["water_saturation"].values[-1]).max())
    lines.append(f"largest difference of the final water saturation: {saturation:.2e}")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--case", default=str(DEFAULT_CASE),
                        help="scene with the pressure-dependence effect (default the shipped "
                             "cases/stress_sensitive.toml)")
    parser.add_argument("--spacing", type=float, default=None,
                        help="particle spacing [m] (default: the scene's, 15 m)")
    parser.add_argument("--end-pvi", type=float, default=None,
                        help="stop at this PVI (default: the scene's, 0.6)")
    parser.add_argument("--repeat", type=int, default=1, help="best of K wall times per method")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    case = load(args.case, METHODS[0], args.spacing, args.end_pvi)
    load_average = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    print(f"case {args.case}: {case.particles.spacing:g} m spacing, to {case.schedule.end_pvi} PVI; "
          f"c_k = {case.effects['pressure-dependence'].permeability_coefficient:g} 1/Pa, "
          f"c_mu = {case.effects['pressure-dependence'].viscosity_coefficient:g} 1/Pa")
    print(f"CPUs {os.cpu_count()}, load average {load_average}; warm-up {warm_up(args.case):.1f} s "
          f"(not counted)", flush=True)
    results = {}
    for method in METHODS:
        results[method] = timed(args.case, method, args.spacing, args.end_pvi, args.repeat)
        print(f"  {method}: {results[method][2]:.2f} s", flush=True)
    print()
    print(table(results))
    print()
    print(ratios(results))
    print(differences(results))


if __name__ == "__main__":
    main()
