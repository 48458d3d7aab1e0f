#!/usr/bin/env python
"""Where the time of an IMPES pressure update goes: assembly / linear system / preconditioner
/ Krylov / fluxes, per update, on the quarter five-spot.

Runs cases/quarter_five_spot.toml at one spacing (default 5 m: 120 x 120 = 14,400
particles) to ``--end-pvi`` with reports every ``--report-every-pvi`` (default 0.01, as
benchmarks/impes_reference.py), after a small warm-up run (numba cache load, pyamg import)
that is not counted, and times the pieces of every pressure update by wrapping the functions
that do them:

=================  ============================================================
piece              what is timed
=================  ============================================================
assembly           ``PressureTerms.assemble`` (face fluxes, divergence, row checks)
system             the rest of ``WellPressureProblem.linear_system`` (wells, reduction)
preconditioner     the setup seconds the pressure solver reports (AMG build or refresh)
Krylov             the rest of each linear solve (iterations, checks, retries)
fluxes             ``fluxes.operator_fluxes`` (the flux form's pair fluxes)
other              the rest of ``stepper.pressure_interval`` (controls, transport set-up)
=================  ============================================================

Prints one Markdown table (ms per update) and the solver's counters. Run it twice back to back
against two checkouts (``PYTHONPATH=/path/to/other/checkout``) to compare them; the machine's
load is printed with the numbers. BLAS runs on one thread (``OPENBLAS_NUM_THREADS=1``).

    python benchmarks/pressure_update_cost.py [--spacing 5] [--end-pvi 1.0]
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
PIECES = ("assembly", "system", "preconditioner", "Krylov", "fluxes", "other")


def configure(case, spacing, end_pvi, report_every_pvi):
    case.particles.spacing = spacing
    case.schedule.end, case.schedule.report_every = None, None
    case.schedule.end_pvi, case.schedule.report_every_pvi = end_pvi, report_every_pvi
    return case


def instrument(seconds, counts):
    """Wrap the timed functions; returns the setup seen by the run (for its solver)."""
    from resim.simulator import (
        interval,
        pressure_equation,
        pressure_solve,
        setup,
        stepper,
    )

    def timed(owner, name, piece, after=None):
        original = getattr(owner, name)

        def wrapper(*args, **kwargs):
            start = time.perf_counter()
            out = original(*args, **kwargs)
            elapsed = time.perf_counter() - start
            seconds[piece] += elapsed
            if after is not None:
                after(out, elapsed)
            return out

        setattr(owner, name, wrapper)

    def split_solve(out, elapsed):
        info = out[1]
        seconds["preconditioner"] += info.setup_seconds
        seconds["Krylov"] += elapsed - info.setup_seconds
        counts["solves"] += 1
        counts["iterations"] += info.iterations

    seen = {}
    build = setup.build_setup

    def keep_setup(case):
        seen["setup"] = build(case)
        return seen["setup"]

    timed(pressure_equation.PressureTerms, "assemble", "assembly")
    timed(pressure_solve.WellPressureProblem, "linear_system", "linear_system")
    timed(pressure_solve, "_solve", "solve", split_solve)
    timed(interval, "operator_fluxes", "fluxes")
    timed(stepper, "pressure_interval", "update",
          lambda out, elapsed: counts.__setitem__("updates", counts["updates"] + 1))
    import resim.simulator.run as run_module
    run_module.build_setup = keep_setup
    return seen


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--spacing", type=float, default=5.0, help="particle spacing [m]")
    parser.add_argument("--end-pvi", type=float, default=1.0)
    parser.add_argument("--report-every-pvi", type=float, default=0.01)
    args = parser.parse_args(argv)
    import resim

    resim.run(configure(resim.load_case(CASE), 60.0, 0.05, 0.025))       # warm-up
    seconds = dict.fromkeys(("assembly", "linear_system", "solve", "preconditioner", "Krylov",
                             "fluxes", "update"), 0.0)
    counts = dict.fromkeys(("updates", "solves", "iterations"), 0)
    seen = instrument(seconds, counts)
    case = configure(resim.load_case(CASE), args.spacing, args.end_pvi, args.report_every_pvi)
    start = time.perf_counter()
    resim.run(case)
    wall = time.perf_counter() - start
    split = {"assembly": seconds["assembly"],
             "system": seconds["linear_system"] - seconds["assembly"],
             "preconditioner": seconds["preconditioner"], "Krylov": seconds["Krylov"],
             "fluxes": seconds["fluxes"]}
    split["other"] = seconds["update"] - sum(split.values())
    updates = max(counts["updates"], 1)
    solver = seen["setup"].pressure_solver
    print(f"load average {'/'.join(f'{v:.2f}' for v in os.getloadavg())}; "
          f"{seen['setup'].cloud.n_particles} particles, {counts['updates']} updates, "
          f"{counts['solves']} solves, {counts['iterations']} Krylov iterations, "
          f"{getattr(solver, 'builds', '?')} preconditioner builds; run {wall:.1f} s")
    print("| " + " | ".join(PIECES) + " | update |")
    print("|" + "---|" * (len(PIECES) + 1))
    print("| " + " | ".join(f"{1e3 * split[p] / updates:.1f}" for p in PIECES) +
          f" | {1e3 * seconds['update'] / updates:.1f} |  (ms per update)")


if __name__ == "__main__":
    main()
