#!/usr/bin/env python
"""Peak memory of a two-phase run, phase by phase: the quarter five-spot at 10^6 particles.

Scenario: cases/quarter_five_spot.toml on a side x side lattice (default 1000 x 1000,
spacing 600 m / side), local-implicit transport, the short run of the scaling section of
``impes_reference.py`` (end_pvi = 5e-5 * spacing^2, 3 reports, well radius 0.01 m), so
that its figures compare with that table's ``peak MB``. The run is ``resim.run`` itself,
after a 10 x 10 warm-up (numba cache load, pyamg import) that is not
counted; the driver
runs the warm-up first (so that a numba compile, with its own memory, happens there) and
then measures in a fresh subprocess that loads the compiled kernels from the cache.

Phases are told apart by wrapping, in this process only, the functions that begin them:
``ReservoirModel.build`` (build cloud: points, rock, neighbour search),
``setup.build_scheme`` (operator: Voronoi faces, stencils, sparsity patterns),
``run.build_setup`` (setup: everything else it builds), ``stepper.pressure_interval``
(first pressure update, then pressure updates: assembly, AMG, GMRES, fluxes, the
transport operator), ``stepper.run_intervals`` and ``stepper.take_step`` (transport steps
and the loop's bookkeeping) and the recorder, writer and loader of ``run`` (output);
the rest of ``resim.run`` is "other". A phase's peak is the largest resident set size
while it runs: Linux's peak (VmHWM) is reset to the current size at every phase boundary
(``/proc/self/clear_refs``), so each phase has its own. Where that reset is not possible
the peaks are cumulative (the largest so far), and the header says so.

Run ``python benchmarks/memory_peak.py --help`` for the options.
"""

import argparse
import functools
import importlib
import os
import resource
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_CASE = os.path.join(os.path.dirname(HERE), "cases", "quarter_five_spot.toml")
BOX_LENGTH = 600.0               # [m] the quarter five-spot's side
DEFAULT_SIDE = 1000              # 10^6 particles
PVI_PER_M2 = 5e-5                # as impes_reference.py's scaling section
REPORTS = 3
WELL_RADIUS = 0.01               # [m]
WARMUP_SIDE = 10
TARGET_MB = 2000.0               # issue 13: peak <= 2 GB at 10^6 particles

PHASES = ("build cloud", "operator", "setup", "first pressure update", "pressure updates",
          "transport steps", "output", "other")
OUTSIDE = "other"
ENTRY_POINTS = (  # (module, attribute path, phase)
    ("resim.simulator.run", "build_setup", "setup"),
    ("resim.scene.model", "ReservoirModel.build", "build cloud"),
    ("resim.simulator.setup", "build_scheme", "operator"),
    ("resim.simulator.run", "TimeSeriesWriter", "output"),
    ("resim.simulator.run", "open_results", "output"),
    ("resim.simulator.run", "_Recorder.__call__", "output"),
    ("resim.simulator.stepper", "run_intervals", "transport steps"),
    ("resim.simulator.stepper", "take_step", "transport steps"),
    ("resim.simulator.stepper", "pressure_interval", "pressure updates"),
)


def status_mb():
    """(current, peak) resident set size of this process [MB] from /proc (None elsewhere)."""
    try:
        with open("/proc/self/status") as handle:
            fields = dict(line.split(":", 1) for line in handle if ":" in line)
        return int(fields["VmRSS"].split()[0]) / 1024.0, int(fields["VmHWM"].split()[0]) / 1024.0
    except (OSError, KeyError, ValueError):
        return None


def max_rss_mb():
    kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kib / 1024.0 if sys.platform != "darwin" else kib / 2**20


def reset_peak():
    """Set the kernel's peak RSS of this process to its current RSS; False if not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as handle:
            handle.write("5")
        return True
    except OSError:
        return False


class PhaseMeter:
    """Peak and final resident set size [MB] per phase, and wall time [s] per phase."""

    def __init__(self):
        self.resets = reset_peak()
        self.peak = dict.fromkeys(PHASES, 0.0)
        self.after = dict.fromkeys(PHASES, 0.0)
        self.seconds = dict.fromkeys(PHASES, 0.0)
        self.calls = dict.fromkeys(PHASES, 0)
        self.phase, self.since = OUTSIDE, time.perf_counter()
        self.first_update_done = False

    def _close(self):
        """Fold the current phase's peak in and start a fresh peak."""
        current, peak = status_mb() or (float("nan"), max_rss_mb())
        self.peak[self.phase] = max(self.peak[self.phase], peak)
        self.after[self.phase] = current
        now = time.perf_counter()
        self.seconds[self.phase] += now - self.since
        self.since = now
        if self.resets:
            reset_peak()

    def switch(self, phase):
        """Enter ``phase``; returns the phase left (to switch back to)."""
        self._close()
        left, self.phase = self.phase, phase
        self.calls[phase] += 1
        return left

    def wrap(self, function, phase):
        meter = self

        @functools.wraps(function)
        def measured(*args, **kwargs):
            name = phase
            if phase == "pressure updates" and not meter.first_update_done:
                name, meter.first_update_done = "first pressure update", True
            left = meter.switch(name)
            try:
                return function(*args, **kwargs)
            finally:
                meter._close()
                meter.phase = left
        return measured

    def install(self):
        """Wrap the entry points (this process only)."""
        for module_name, path, phase in ENTRY_POINTS:
            owner = importlib.import_module(module_name)
            *outer, name = path.split(".")
            for part in outer:
                owner = getattr(owner, part)
            setattr(owner, name, self.wrap(getattr(owner, name), phase))

    def finish(self):
        self._close()


def configure(case_path, side, end_pvi=None):
    import resim

    case = resim.load_case(case_path)
    spacing = BOX_LENGTH / side
    case.particles.spacing = spacing
    case.numerics.transport = "local-implicit"
    case.schedule.end, case.schedule.report_every = None, None
    case.schedule.end_pvi = PVI_PER_M2 * spacing ** 2 if end_pvi is None else end_pvi
    case.schedule.report_every_pvi = case.schedule.end_pvi / REPORTS
    for well in case.wells:
        well.radius = WELL_RADIUS
    return case


def warm_up(case_path):
    """A tiny run with each pressure solver path (direct, AMG): numba kernels, pyamg."""
    import resim

    for solver in ("auto", "gmres-amg"):
        case = configure(case_path, WARMUP_SIDE, end_pvi=0.05)
        case.numerics.linear_solver = solver
        resim.run(case)


def load_average():
    try:
        return "/".join(f"{value:.2f}" for value in os.getloadavg())
    except OSError:
        return "n/a"


def table(meter, baseline):
    lines = ["| phase | calls | seconds | peak MB | peak above baseline MB | MB after |",
             "|---|---:|---:|---:|---:|---:|"]
    for phase in PHASES:
        if not meter.calls[phase] and phase != OUTSIDE:
            continue
        peak = meter.peak[phase]
        lines.append(f"| {phase} | {meter.calls[phase]} | {meter.seconds[phase]:.2f} | "
                     f"{peak:.0f} | {peak - baseline:.0f} | {meter.after[phase]:.0f} |")
    return "\n".join(lines)


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--side", type=int, default=DEFAULT_SIDE,
                        help=f"particles per side (default {DEFAULT_SIDE}: 10^6 particles)")
    parser.add_argument("--case", default=DEFAULT_CASE, help="the scene (default: the quarter "
                        "five-spot; its box must be 600 m x 600 m)")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    if args.side < 2:
        raise SystemExit("--side must be at least 2")
    from resim import numba_cache

    numba_cache.configure()   # this script owns its process: key numba's cache by resim's sources
    if not args.worker:
        start = time.perf_counter()
        warm_up(args.case)
        print(f"# numba warm-up in the driver (compile or cache load): "
              f"{time.perf_counter() - start:.1f} s; the run is measured in a fresh subprocess",
              flush=True)
        command = [sys.executable, os.path.abspath(__file__), "--worker", "--side",
                   str(args.side), "--case", args.case]
        return subprocess.run(command).returncode
    return measure(args)


def measure(args):
    """The worker: warm up, run the case with the phases metered, print the table."""
    import resim

    print(f"# resim {resim.__version__} peak memory by phase: {os.path.relpath(args.case)} on "
          f"{args.side} x {args.side} = {args.side ** 2:,} particles, local-implicit, "
          f"end_pvi = {PVI_PER_M2:g} * spacing^2, {REPORTS} reports, well radius {WELL_RADIUS} m")
    print(f"# machine: {os.cpu_count()} logical CPUs, load average {load_average()} at start")
    start = time.perf_counter()
    warm_up(args.case)
    case = configure(args.case, args.side)
    meter = PhaseMeter()
    baseline = meter.after[OUTSIDE] = (status_mb() or (max_rss_mb(),))[0]
    print(f"# warm-up ({WARMUP_SIDE} x {WARMUP_SIDE}, not counted): "
          f"{time.perf_counter() - start:.1f} s; baseline RSS after it {baseline:.0f} MB")
    print("# peaks: " + ("per phase (the kernel's peak RSS is reset at every phase boundary)"
                         if meter.resets else "CUMULATIVE, the largest so far (this system "
                         "cannot reset its peak RSS)"))
    meter.install()
    started = time.perf_counter()
    _, summary = resim.run(case, return_summary=True)
    wall = time.perf_counter() - started
    meter.finish()
    print()
    print(table(meter, baseline))
    print()
    peak = max(meter.peak.values())
    n = args.side ** 2
    per_update = summary.pressure_seconds / max(summary.pressure_solves, 1) / n * 1e6
    print(f"Run: {wall:.2f} s wall, {summary.pressure_solves} pressure solves "
          f"({summary.pressure_seconds:.2f} s, {per_update:.2f} µs per particle per solve), "
          f"{summary.steps} transport steps ({summary.transport_seconds:.2f} s), output "
          f"{summary.output_seconds:.2f} s")
    print(f"Peak RSS of the run: {peak:.0f} MB ({peak / n * 2**20 / 1e3:.2f} kB per particle; "
          f"{(peak - baseline) / n * 2**20 / 1e3:.2f} kB above the baseline)")
    if n >= 900_000:
        print(f"Target (issue 13): peak <= {TARGET_MB:.0f} MB at 10^6 particles: "
              f"{'PASS' if peak <= TARGET_MB else 'FAIL'}")
    print(f"# load average at the end: {load_average()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
