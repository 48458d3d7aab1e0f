"""What writing the run file costs: the output share of a run's wall time and the cost of
one record (tracker issue 11, "output that costs little").

Usage::

    python benchmarks/output_cost.py                      # 60 x 60, reports every 0.01 PVI
    python benchmarks/output_cost.py --spacing 5 --repeat 2
    python benchmarks/output_cost.py --report-every-pvi 0.05

Runs the quarter five-spot (``cases/quarter_five_spot.toml``) at the given particle spacing
and report cadence ``--repeat`` times back to back in one process and prints, per run, the
reports, the output seconds (``RunSummary.output_seconds``: creating the NetCDF file,
building every record and the per-step well rows, appending them and writing them, every
``resim.io.netcdf.WRITE_EVERY`` s and at the end), the total wall seconds, the output share
and the cost of one record (all of the output over the reports). The first run of the process also compiles numba kernels (or loads them from the
cache); compare the later ones. Measure on an idle machine (``uptime``): the share is a ratio
of two times taken in the same run, the seconds are not.
"""

import argparse
import os
import tempfile
from pathlib import Path

from resim import numba_cache

numba_cache.configure()   # this script owns its process: key numba's cache by resim's sources

from resim.scene.reader import load_case
from resim.simulator.run import run

CASE = Path(__file__).resolve().parents[1] / "cases" / "quarter_five_spot.toml"


def measure(spacing, report_every_pvi, end_pvi, directory):
    """The RunSummary and particle count of one run of the quarter five-spot."""
    case = load_case(CASE)
    case.particles.spacing = spacing
    case.schedule.report_every_pvi = report_every_pvi
    case.schedule.end_pvi = end_pvi
    _, summary = run(case, Path(directory) / "output_cost.nc", overwrite=True,
                     return_summary=True)
    side = round(600.0 / spacing)
    return summary, side * side


def table(rows):
    lines = ["| run | particles | reports | output s | total s | output share | ms per record |",
             "|---|---|---|---|---|---|---|"]
    for index, (summary, particles) in enumerate(rows):
        lines.append(f"| {index} | {particles} | {summary.reports} | "
                     f"{summary.output_seconds:.3f} | {summary.total_seconds:.3f} | "
                     f"{summary.output_seconds / summary.total_seconds:.1%} | "
                     f"{1000 * summary.output_seconds / max(summary.reports, 1):.2f} |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--spacing", type=float, default=10.0, help="particle spacing [m] "
                        "(10: 60 x 60 particles)")
    parser.add_argument("--report-every-pvi", type=float, default=0.01)
    parser.add_argument("--end-pvi", type=float, default=1.0)
    parser.add_argument("--repeat", type=int, default=3, help="runs back to back")
    arguments = parser.parse_args()
    print(f"load before: {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as directory:
        rows = [measure(arguments.spacing, arguments.report_every_pvi, arguments.end_pvi,
                        directory) for _ in range(arguments.repeat)]
    print(table(rows))
    later = rows[1:] or rows
    shares = sorted(summary.output_seconds / summary.total_seconds for summary, _ in later)
    print(f"\noutput share (median of runs {'1..' if rows[1:] else '0..'}{len(rows) - 1}): "
          f"{shares[len(shares) // 2]:.1%}; load after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
