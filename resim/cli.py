"""Command line of resim: ``resim <command> [options]``.

==========  ===============================================================
command     what it does
==========  ===============================================================
``run``     run a two-phase scene (cases/*.toml), NetCDF time series out
``plot``    PNG maps and production curves of a run's NetCDF output
``verify``  reproduce the paper's numerical experiments and the hard cases;
            tables (.md, .csv), figures (.png) and README.md in ``--output``
``export``  a run's particles and wells as a ParaView time series (VTU, XDMF)
``study``   a sweep or ensemble of a scene on dask.distributed (``resim.study``)
==========  ===============================================================

Each command is a pair of functions: ``add_<command>(subparsers)`` declares its
options, ``<command>(args) -> exit code`` runs it; :data:`COMMANDS` registers them,
so adding a command is one more pair and one more entry.
"""

import argparse
import os
import signal
import sys
import time

from . import numba_cache

DEFAULT_VERIFY_OUTPUT = "outputs/verify"


def add_verify(subparsers):
    """Declare ``resim verify [--quick] [-o/--output DIR] [--verbose]``."""
    parser = subparsers.add_parser(
        "verify", help="reproduce the paper's numerical experiments (Section 5) and hard cases",
        description="Reproduce Lukyanov & Vuik (2017) Figs. 1-2 and Table 1, a work-precision "
                    "study and hard cases for every pressure scheme; write tables, figures and "
                    "a README.md report.")
    parser.add_argument("--quick", action="store_true",
                        help="three refinement levels and one smoothing ratio (about 90 s)")
    parser.add_argument("-o", "--output", default=DEFAULT_VERIFY_OUTPUT, metavar="DIR",
                        help=f"output directory (default {DEFAULT_VERIFY_OUTPUT})")
    parser.add_argument("--verbose", action="store_true",
                        help="report progress per cloud on stderr")
    return parser


def verify(args):
    """Run ``resim verify``; returns the exit code."""
    from .verification.runner import run_verify

    progress = (lambda text: print(f"[verify] {text}", file=sys.stderr, flush=True)) \
        if args.verbose else None
    start = time.perf_counter()
    sections, _ = run_verify(args.output, quick=args.quick, progress=progress)
    n_tables = sum(len(s.tables) for s in sections)
    n_figures = sum(len(s.figures) for s in sections)
    print(f"resim verify{' --quick' if args.quick else ''}: {n_tables} tables and {n_figures} "
          f"figures written to {args.output}/ (report {args.output}/README.md) in "
          f"{time.perf_counter() - start:.1f} s")
    return 0


DEFAULT_OUTPUT_DIR = "outputs"


def add_run(subparsers):
    """Declare ``resim run CASE.toml [-o out.nc] [--restart] [--overwrite] [--quiet]
    [--units si|field]``."""
    parser = subparsers.add_parser(
        "run", help="run a two-phase scene and write its NetCDF time series",
        description="Run a scene (cases/*.toml) with the IMPES stepper; append every report "
                    "to a NetCDF file; print a summary. An existing output is replaced only "
                    "if it is a finished run of the same case (or with --overwrite); "
                    "Ctrl-C (SIGINT) or SIGTERM stops at the next safe point and says how "
                    "to continue (exit codes 130 and 143).")
    parser.add_argument("case", help="scene file (TOML)")
    parser.add_argument("-o", "--output", default=None, metavar="FILE",
                        help=f"NetCDF output (default {DEFAULT_OUTPUT_DIR}/<case>.nc)")
    parser.add_argument("--restart", action="store_true",
                        help="continue from the last record of the output file (checked to be "
                             "this case's run)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing output file that is not a finished run of "
                             "this case (never an input file)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--units", choices=("si", "field"), default="si",
                        help="field: also write <output>_field.nc in oilfield units (bbl/day, "
                             "bbl, psia, ft, mD, day); the run file itself stays SI")
    return parser


def run(args):
    """Run ``resim run``; returns the exit code (1 when the case or the run fails, 130/143
    when SIGINT/SIGTERM stopped it)."""
    from pathlib import Path

    from .io.guard import OutputError
    from .scene.reader import load_case
    from .simulator.errors import SimulationError
    from .simulator.interrupts import EXIT_CODES, RunInterrupted
    from .simulator.run import RestartError
    from .simulator.run import run_to_file

    try:
        case = load_case(args.case)
    except (ValueError, FileNotFoundError) as error:
        return _fail(error)
    output = Path(args.output) if args.output else Path(DEFAULT_OUTPUT_DIR) / f"{case.name}.nc"
    if args.output and args.output.endswith(("/", os.sep)):
        return _fail(OutputError(f"output {args.output!r} names a directory; give a file name "
                                 f"such as {os.path.join(args.output, case.name + '.nc')!r}"))
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        summary = run_to_file(case, output, restart=args.restart,
                              overwrite=args.overwrite, progress=not args.quiet)
    except RunInterrupted as stop:
        _ignore_signals()       # stopping: a second Ctrl-C must not kill the exit half way
        last = "" if stop.last_record_time is None else \
            f" to t = {stop.last_record_time / 86400.0:.6g} day"
        print(f"resim run: {case.name}: stopped by {stop.signal_name} at t = "
              f"{stop.time / 86400.0:.6g} day (PVI {stop.pvi:.4g}); {stop.records} records"
              f"{last} in {output}; continue with: resim run {args.case} -o {output} --restart",
              file=sys.stderr)
        return stop.exit_code
    except KeyboardInterrupt:
        _ignore_signals()
        print(f"resim run: {case.name}: interrupted (a second SIGINT); the records written so "
              f"far are in {output}; continue with: resim run {args.case} -o {output} --restart",
              file=sys.stderr)
        return EXIT_CODES["SIGINT"]
    except SimulationError as error:
        print(f"resim run: {error}; the reports written so far are in {output}", file=sys.stderr)
        return 1
    except (OutputError, RestartError, ValueError, OSError) as error:
        code = _fail(error, args.case)
        if getattr(error, "damaged", False):
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)   # HDF5 would crash flushing the half-written file at exit
        return code
    if args.units == "field":
        from .io.field_units import write_field_units

        try:
            print(f"resim run: {case.name}: field units in "
                  f"{write_field_units(output, overwrite=args.overwrite)}")
        except (OutputError, OSError) as error:
            return _fail(error, args.case)
    if args.quiet or summary.finished_already:
        print(summary.text())
    if summary.finished_already:
        print(f"resim run: {case.name}: {output} is a finished run; nothing to continue")
    else:
        print(f"resim run: {case.name}: results in {output}")
    return 0


def _ignore_signals():
    """SIGINT and SIGTERM ignored from here to the exit (the run has stopped; its exit code
    is the signal's, 130 or 143, whatever else arrives while the process ends)."""
    global _stopping
    _stopping = True
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, signal.SIG_IGN)


_stopping = False
"""True once a run has stopped on a signal: the handlers stay ignored until the exit."""


def _fail(error, where=None):
    """Print one line for an error the user can fix; exit code 1."""
    text = str(error) or type(error).__name__
    print(f"resim run: {where + ': ' if where and where not in text else ''}{text}",
          file=sys.stderr)
    return 1


def add_plot(subparsers):
    """Declare ``resim plot out.nc [-o DIR] [--times DAYS ...]``."""
    parser = subparsers.add_parser(
        "plot", help="PNG maps and production curves of a run's NetCDF output",
        description="Saturation and pressure maps at chosen times and production curves "
                    "(rates, water cut vs time and PVI, BHP, recovery) as PNG files.")
    parser.add_argument("results", help="NetCDF file written by resim run")
    parser.add_argument("-o", "--output", default=None, metavar="DIR",
                        help="directory for the PNGs (default: next to the file, <name>_plots)")
    parser.add_argument("--times", type=float, nargs="+", default=None, metavar="DAYS",
                        help="report times for the maps, in days (default: first, middle, last)")
    return parser


def plot(args):
    """Run ``resim plot``; returns the exit code."""
    from pathlib import Path

    from .io.plotting import plot_results

    results = Path(args.results)
    if not results.exists():
        print(f"resim plot: no file {results}", file=sys.stderr)
        return 1
    directory = Path(args.output) if args.output else results.with_name(f"{results.stem}_plots")
    from .constants import SECONDS_PER_DAY

    times = None if args.times is None else [SECONDS_PER_DAY * t for t in args.times]
    paths = plot_results(results, directory, times=times)
    print(f"resim plot: {len(paths)} PNG files in {directory}")
    return 0


def add_export(subparsers):
    """Declare ``resim export RUN.nc [-o PATH] [--format vtu|xdmf]``."""
    parser = subparsers.add_parser(
        "export", help="a run's particles and wells as a ParaView time series (VTU or XDMF)",
        description="Write the particles (pressure, saturations, rock) and the wells (names, "
                    "rates, BHP) of a run at every report time as files ParaView opens: a "
                    ".pvd collection of .vtu files (default) or an .xdmf with its .h5. A "
                    "file in the way is replaced only if an earlier resim export wrote it.")
    parser.add_argument("results", help="NetCDF file written by resim run")
    parser.add_argument("-o", "--output", default=None, metavar="PATH",
                        help="file to open in ParaView (default: next to the run, "
                             "<name>.pvd or <name>.xdmf)")
    parser.add_argument("--format", choices=("vtu", "xdmf"), default=None,
                        help="vtu: .pvd + .vtu files; xdmf: .xdmf + .h5 (default: xdmf for "
                             "an -o ending in .xdmf, else vtu)")
    return parser


def export(args):
    """Run ``resim export``; returns the exit code (1 when the run file or the output is
    refused)."""
    from pathlib import Path

    from .io.export import FORMATS
    from .io.export import export as export_run

    results = Path(args.results)
    format = args.format or ("xdmf" if str(args.output).endswith(FORMATS["xdmf"]) else "vtu")
    output = Path(args.output) if args.output else results.with_suffix(FORMATS[format])
    try:
        if not results.is_file():
            raise ValueError(f"no run file {results}")
        output.parent.mkdir(parents=True, exist_ok=True)
        written = export_run(results, output, format=format)
    except (ValueError, OSError) as error:
        print(f"resim export: {error}", file=sys.stderr)
        return 1
    wells = f" and {written.wells}" if written.wells else ""
    print(f"resim export: {len(written.files)} files; open {written.opens}{wells} in ParaView")
    if written.unplaced_wells:
        print(f"resim export: wells without a position in {results} or its scene, not "
              f"exported: {', '.join(written.unplaced_wells)}", file=sys.stderr)
    return 0


def _study_command(name):
    """``resim study``'s declare or run function (:mod:`resim.study.command`), imported
    when called: the study layer (dask) loads only for the study command."""
    def call(argument):
        from .study import command

        return getattr(command, name)(argument)
    return call


COMMANDS = {"run": (add_run, run), "plot": (add_plot, plot), "verify": (add_verify, verify),
            "export": (add_export, export),
            "study": (_study_command("add_study"), _study_command("study"))}
"""Command name -> (declare options, run)."""


def build_parser():
    """The argparse parser with one subparser per registered command."""
    parser = argparse.ArgumentParser(prog="resim", description="Reservoir simulation on "
                                     "particle clouds with the meshless MPFA.")
    subparsers = parser.add_subparsers(dest="command", metavar="command")
    subparsers.required = True
    for name, (declare, _) in COMMANDS.items():
        declare(subparsers).set_defaults(handler=COMMANDS[name][1])
    return parser


def main(argv=None):
    """Entry point of the ``resim`` script; returns the exit code.

    The command owns its process, so it keys numba's cache by resim's sources first
    (:mod:`resim.numba_cache`) before anything compiled is imported.
    """
    numba_cache.configure()
    args = build_parser().parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return args.handler(args)
    except KeyboardInterrupt:
        print(f"resim {args.command}: interrupted by SIGINT", file=sys.stderr)
        return 130
    except _Terminated:
        print(f"resim {args.command}: terminated by SIGTERM", file=sys.stderr)
        return 143
    finally:
        if not _stopping:
            signal.signal(signal.SIGTERM, previous)


class _Terminated(Exception):
    """SIGTERM outside a run's safe points (a run handles it itself)."""


def _terminate(number, frame):
    raise _Terminated


if __name__ == "__main__":
    sys.exit(main())
