"""What each physical effect costs in time: the same case run with and without it.

Usage::

    python benchmarks/effects_cost.py            # all four effects, shipped resolutions
    python benchmarks/effects_cost.py --quick    # coarser clouds (~1 minute)
    python benchmarks/effects_cost.py --repeat 3 # best of 3 wall times per run

For every effect a base scene is run as shipped minus that effect ("without") and as
shipped ("with"); the table gives wall times (total, pressure, transport), transport
steps, pressure solves, nonlinear iterations and the ratio with/without. Runs of one
effect are interleaved in one process, so the ratio is meaningful on a noisy machine;
absolute seconds are upper bounds. The first run of the process is a warm-up (numba).

=================  =============================================  ======================
effect             base scene                                     "without"
=================  =============================================  ======================
gravity            cases/cross_section_waterflood.toml, gravity   no effects (explicit transport)
capillarity        cases/cross_section_waterflood.toml, capill.   no effects (explicit transport)
both               cases/cross_section_waterflood.toml as shipped no effects (explicit transport)
compressibility    cases/quarter_five_spot.toml + compressibility incompressible
                   (c_r 5e-10, c_w 4e-10, c_o 1.5e-9 1/Pa, 10 d)
pressure-dep.      cases/stress_sensitive.toml (Picard, Newton)   no pressure dependence
=================  =============================================  ======================
"""

import argparse
import time
from pathlib import Path

from resim import numba_cache

numba_cache.configure()   # this script owns its process: key numba's cache by resim's sources

from resim.scene.effect_sections import read_effects
from resim.scene.reader import load_case
from resim.simulator.run import run

CASES = Path(__file__).resolve().parents[1] / "cases"


def without(case, name):
    """The case with effect ``name`` removed (its parameters dropped)."""
    case.effects.pop(name, None)
    return case


def with_effect(case, name, section):
    """The case with effect ``name`` added, its parameters read from a section table."""
    case.effects.update(read_effects({"effects": [name], name.replace("-", "_"): section}))
    return case


def pairs(quick, smoke=False):
    """(effect, label, case factory) of every run, in order; ``smoke``: tiny clouds and short
    runs that only check the driver works."""
    def cross_section(*kept):
        case = load_case(CASES / "cross_section_waterflood.toml")
        if quick or smoke:
            case.particles.spacing = 15.0 if smoke else 6.0
        for name in ("gravity", "capillarity"):
            if name not in kept:
                without(case, name)
        return case

    def compressible(on):
        case = load_case(CASES / "quarter_five_spot.toml")
        case.particles.spacing = 60.0 if smoke else 20.0 if quick else 10.0
        case.schedule.end_pvi = 0.05 if smoke else 0.3
        case.schedule.report_every_pvi = min(case.schedule.report_every_pvi,
                                             case.schedule.end_pvi)
        case.numerics.pressure_interval = 10 * 86400.0
        if on:
            with_effect(case, "compressibility",
                        {"rock": "5e-10 1/Pa", "water": "4e-10 1/Pa", "oil": "1.5e-9 1/Pa"})
        return case

    def stress(method=None):
        case = load_case(CASES / "stress_sensitive.toml")
        if quick or smoke:
            case.particles.spacing *= 4 if smoke else 2
        if smoke:
            case.schedule.end_pvi = case.schedule.report_every_pvi = 0.05
        if method is None:
            return without(case, "pressure-dependence")
        case.effects["pressure-dependence"].method = method
        return case

    return [
        ("gravity", "without", lambda: cross_section()),
        ("gravity", "with", lambda: cross_section("gravity")),
        ("capillarity", "without", lambda: cross_section()),
        ("capillarity", "with", lambda: cross_section("capillarity")),
        ("gravity + capillarity", "without", lambda: cross_section()),
        ("gravity + capillarity", "with", lambda: cross_section("gravity", "capillarity")),
        ("compressibility", "without", lambda: compressible(False)),
        ("compressibility", "with", lambda: compressible(True)),
        ("pressure-dependence", "without", lambda: stress()),
        ("pressure-dependence", "with (picard)", lambda: stress("picard")),
        ("pressure-dependence", "with (newton)", lambda: stress("newton")),
    ]


def timed(factory, repeat):
    best = None
    for _ in range(repeat):
        start = time.perf_counter()
        _, summary = run(factory(), return_summary=True)
        wall = time.perf_counter() - start
        if best is None or wall < best[0]:
            best = (wall, summary)
    return best


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="coarser clouds")
    parser.add_argument("--repeat", type=int, default=1, help="best of N wall times")
    parser.add_argument("--smoke", action="store_true",
                        help="tiny clouds and short runs: checks the driver, measures nothing")
    args = parser.parse_args()
    runs = pairs(args.quick, args.smoke)
    timed(runs[0][2], 1)                       # warm-up: numba caches, imports
    print("| effect | run | wall [s] | pressure [s] | transport [s] | steps | pressure solves "
          "| nonlinear it. | ratio to without |")
    print("|---|---|---|---|---|---|---|---|---|")
    base = {}
    for effect, label, factory in runs:
        wall, summary = timed(factory, args.repeat)
        if label == "without":
            base[effect] = wall
        ratio = wall / base[effect]
        print(f"| {effect} | {label} | {wall:.2f} | {summary.pressure_seconds:.2f} | "
              f"{summary.transport_seconds:.2f} | {summary.steps} | {summary.pressure_solves} | "
              f"{summary.nonlinear_iterations} | {ratio:.2f} |", flush=True)


if __name__ == "__main__":
    main()
