#!/usr/bin/env python
"""What the pressure-update tolerance costs and buys, for transport orders 1 and 2.

Runs cases/quarter_five_spot.toml at one spacing (default 10 m: 60 x 60) to 1 PVI with
reports every 0.01 PVI, for each ``numerics.mobility_change`` of ``--tolerances`` and each
order of ``--orders``, after a warm-up run that is not counted. A pressure update comes when
the total mobility has changed by the tolerance (pore-volume weighted mean relative change,
or at a well's connection) or the saturation by ``saturation_change`` (the case's 0.5) at a
particle; reports force nothing. Every row gives the pressure updates, transport steps, the
wall time split (pressure / transport / output) and water cut and recovery at 1 PVI with their
differences from the tightest tolerance of the same order (the reference: the first row of
each order), so the table shows what a looser tolerance saves and what it costs in accuracy.

    python benchmarks/pressure_updates.py [--spacing 10] [--tolerances 0.005,0.01,...]
"""

import argparse
import os
import time

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

from resim import numba_cache

numba_cache.configure()   # this script owns its process: key numba's cache by resim's sources

HERE = os.path.dirname(os.path.abspath(__file__))
CASE = os.path.join(os.path.dirname(HERE), "cases", "quarter_five_spot.toml")
DEFAULT_TOLERANCES = "0.005,0.01,0.02,0.05,0.1,0.2"


def run_once(spacing, order, tolerance, end_pvi, report_every_pvi):
    """(summary, water cut at the end, recovery at the end, wall seconds) of one run."""
    import resim

    case = resim.load_case(CASE)
    case.particles.spacing = spacing
    case.numerics.transport_order = order
    case.numerics.mobility_change = tolerance
    case.schedule.end_pvi, case.schedule.report_every_pvi = end_pvi, report_every_pvi
    start = time.perf_counter()
    dataset, summary = resim.run(case, return_summary=True)
    wall = time.perf_counter() - start
    return (summary, float(dataset["field_water_cut"].values[-1]),
            float(dataset["recovery_factor"].values[-1]), wall)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing", type=float, default=10.0, help="particle spacing [m]")
    parser.add_argument("--tolerances", default=DEFAULT_TOLERANCES,
                        help="mobility_change values, tightest first (the reference)")
    parser.add_argument("--orders", default="1,2", help="transport orders")
    parser.add_argument("--end-pvi", type=float, default=1.0)
    parser.add_argument("--report-every-pvi", type=float, default=0.01)
    args = parser.parse_args(argv)
    tolerances = [float(value) for value in args.tolerances.split(",")]
    orders = [int(value) for value in args.orders.split(",")]
    run_once(60.0, orders[-1], tolerances[-1], 0.05, 0.05)          # warm-up, not counted
    print(f"load average {'/'.join(f'{v:.2f}' for v in os.getloadavg())}; quarter five-spot "
          f"at {args.spacing:g} m to {args.end_pvi:g} PVI, reports every "
          f"{args.report_every_pvi:g} PVI\n")
    print("| order | mobility_change | updates | steps | pressure s | transport s | output s "
          "| wall s | water cut | recovery | d cut | d recovery |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for order in orders:
        reference = None
        for tolerance in tolerances:
            summary, cut, recovery, wall = run_once(args.spacing, order, tolerance,
                                                    args.end_pvi, args.report_every_pvi)
            reference = reference or (cut, recovery)
            print(f"| {order} | {tolerance:g} | {summary.pressure_solves} | {summary.steps} | "
                  f"{summary.pressure_seconds:.2f} | {summary.transport_seconds:.2f} | "
                  f"{summary.output_seconds:.2f} | {wall:.2f} | {cut:.4f} | {recovery:.4f} | "
                  f"{cut - reference[0]:+.4f} | {recovery - reference[1]:+.4f} |", flush=True)
    print("\nd cut, d recovery: difference from the first (tightest) tolerance of the same "
          "order.")


if __name__ == "__main__":
    main()
