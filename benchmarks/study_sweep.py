"""What a study costs over its members: a sweep of the quarter five-spot on dask.distributed
(tracker issue 11: "a 48-member sweep of the quarter five-spot at 20 m on this 2-core
machine within 1.25x of 48 x (one member's time) / 2, with output").

Usage::

    python benchmarks/study_sweep.py                       # 48 members at 20 m, 2 workers
    python benchmarks/study_sweep.py --members 8 --spacing 30 --workers 2

The members vary the oil viscosity, the injection rate and the permeability (a factorial
design; with fewer members the first levels are taken). One member is run in this
process four times (the first loads or compiles the numba kernels) before the study and
again after it; the mean of the two medians is "one member's time" t1 (their difference
shows how much the load changed meanwhile). The study runs in a fresh directory on a
LocalCluster started by the study (so its wall time includes starting the cluster and
each worker's first run). The members differ (a 1 cP member takes fewer pressure
updates than a 10 cP one), so "one member's time" is also taken as the mean solo time of a
sample of the members (``--sample``, evenly spread over the design, each run warm in this
process once before and once after the study): the ratio to that ideal is the engine's and
the shared cores' cost alone. Printed: t1, the ideal members * t1 / workers, the study wall
time and its ratio to the ideal (of both t1), the mean member wall time inside the workers, and the
engine's overhead per member: (workers * study wall - sum of member walls) / members, the
worker time not spent running members. Measure on an idle machine (``uptime``).
"""

import argparse
import itertools
import os
import shutil
import tempfile
import time
from pathlib import Path

from resim import numba_cache

numba_cache.configure()   # this script owns its process: key numba's cache by resim's sources

CASE = Path(__file__).resolve().parents[1] / "cases" / "quarter_five_spot.toml"
LEVELS = {"fluid.oil.viscosity": ["1 cP", "2 cP", "3 cP", "5 cP", "7 cP", "10 cP"],
          "wells.I1.rate": ["150 m3/day", "250 m3/day"],
          "model.rock.permeability.value": ["100 mD", "200 mD", "300 mD", "500 mD"]}


def sweep_members(count):
    """The first ``count`` assignments of the factorial design of :data:`LEVELS`."""
    paths = list(LEVELS)
    combinations = itertools.islice(itertools.product(*LEVELS.values()), count)
    return [dict(zip(paths, values)) for values in combinations]


def one_member_seconds(spacing, directory, repeat=3):
    """Median wall time [s] of ``repeat`` member runs in this process (after one more run
    that loads or compiles the numba kernels)."""
    from resim.scene.reader import load_case
    from resim.simulator.run import run

    seconds = []
    for attempt in range(repeat + 1):
        case = load_case(CASE)
        case.particles.spacing = spacing
        started = time.perf_counter()
        run(case, Path(directory) / f"one_{attempt}.nc", overwrite=True)
        seconds.append(time.perf_counter() - started)
    return float(sorted(seconds[1:])[len(seconds[1:]) // 2])


def sample_mean_seconds(members, count):
    """Mean wall time [s] of a warm in-process run of ``count`` members evenly spread over
    ``members`` (:class:`resim.study.members.Member` s), and their indices."""
    from resim.simulator.run import run

    chosen = sorted({round(k * (len(members) - 1) / max(count - 1, 1)) for k in range(count)})
    seconds = []
    with tempfile.TemporaryDirectory(prefix="resim-study-solo-") as directory:
        for index in chosen:
            started = time.perf_counter()
            run(members[index].case, Path(directory) / f"solo_{index}.nc", overwrite=True)
            seconds.append(time.perf_counter() - started)
    return sum(seconds) / len(seconds), chosen


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--members", type=int, default=48)
    parser.add_argument("--spacing", type=float, default=20.0, help="particle spacing [m]")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--sample", type=int, default=8,
                        help="members run solo for their mean time (0: only the base member)")
    args = parser.parse_args(argv)
    from resim.scene.reader import load_case
    from resim.study import study

    directory = tempfile.mkdtemp(prefix="resim-study-bench-")
    try:
        before = one_member_seconds(args.spacing, directory)
        base = load_case(CASE)
        base.particles.spacing = args.spacing
        solo_before = solo_after = None
        if args.sample:
            from resim.study.members import build_members

            members = build_members(base, sweep_members(args.members), "solo", Path.cwd())
            solo_before, chosen = sample_mean_seconds(members, args.sample)
        started = time.perf_counter()
        result = study(base, sweep_members(args.members), design="list",
                       output=Path(directory) / "sweep", name="sweep", workers=args.workers,
                       progress=False, retries=0)
        wall = time.perf_counter() - started
        after = one_member_seconds(args.spacing, directory)
        if args.sample:
            solo_after, _ = sample_mean_seconds(members, args.sample)
        t1 = 0.5 * (before + after)
        walls = [s["wall_seconds"] for s in result.statuses.values()]
        runs = [s.get("run_seconds", s["wall_seconds"]) for s in result.statuses.values()]
        ideal = args.members * t1 / args.workers
        overhead = (args.workers * wall - sum(walls)) / args.members
        print(f"{args.members} members at {args.spacing:g} m on {args.workers} workers "
              f"(load {os.getloadavg()[0]:.2f}); failed: {len(result.failures)}")
        print(f"one member in-process t1 = {t1:.3f} s (median of 3 runs before the study "
              f"{before:.3f} s, after {after:.3f} s); ideal members * t1 / workers = "
              f"{ideal:.2f} s")
        print(f"study wall {wall:.2f} s = {wall / ideal:.3f} x ideal; member wall in the "
              f"workers {sum(walls) / len(walls):.3f} s on average (the run itself "
              f"{sum(runs) / len(runs):.3f} s, first {walls[0]:.3f} s, median "
              f"{sorted(walls)[len(walls) // 2]:.3f} s); engine overhead {overhead:.3f} s "
              "per member")
        if args.sample:
            solo = 0.5 * (solo_before + solo_after)
            solo_ideal = args.members * solo / args.workers
            print(f"members' mean solo time {solo:.3f} s (members {chosen}: before "
                  f"{solo_before:.3f} s, after {solo_after:.3f} s); ideal {solo_ideal:.2f} s; "
                  f"study wall = {wall / solo_ideal:.3f} x that ideal")
    finally:
        shutil.rmtree(directory, ignore_errors=True)


if __name__ == "__main__":
    main()
