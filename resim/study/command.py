"""``resim study STUDY.toml``: the command line of a study (registered in :mod:`resim.cli`)."""

import sys
import time


def add_study(subparsers):
    """Declare ``resim study STUDY.toml [--resume] [--overwrite] [--scheduler ADDRESS]
    [--workers N] [--retries N] [-o DIR] [--quiet] [--no-plots]``."""
    parser = subparsers.add_parser(
        "study", help="run a sweep or ensemble of a scene on dask.distributed",
        description="Build every member of a study file (parameters by key path, designs "
                    "factorial / one-at-a-time / list / lhs / sobol), check them all, run them "
                    "one process per core (or on a dask cluster), and write status.csv, "
                    "indicators.csv and ensemble plots in the study directory. Exit code 0 "
                    "when every member finished, 1 when one failed (the others are kept: "
                    "--resume runs what is missing or failed).")
    parser.add_argument("study", help="study file (TOML)")
    parser.add_argument("-o", "--output", default=None, metavar="DIR",
                        help="study directory (default: the file's 'output', else "
                             "outputs/<name>)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the study in its directory: run only members that are "
                             "missing, failed or were interrupted")
    parser.add_argument("--overwrite", action="store_true",
                        help="start the study again in its directory (its members' files are "
                             "removed)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run on an existing dask cluster (e.g. tcp://host:8786)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="local worker processes (default: one per core)")
    parser.add_argument("--retries", type=int, default=None, metavar="N",
                        help="further attempts of a failed member (default: the file's, 1)")
    parser.add_argument("--no-plots", action="store_true", help="no ensemble plots")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def study(args):
    """Run ``resim study``; returns the exit code."""
    from pathlib import Path

    from .reader import load_study_file
    from .runner import study as run_study

    started = time.perf_counter()
    try:
        spec = load_study_file(args.study)
        arguments = spec.arguments()
        if args.output:
            arguments["output"] = Path(args.output)
        if args.retries is not None:
            arguments["retries"] = args.retries
        if args.workers is not None and args.workers < 1:
            raise ValueError(f"--workers: expected at least 1, got {args.workers}")
        result = run_study(**arguments, scheduler=args.scheduler, workers=args.workers,
                           resume=args.resume, overwrite=args.overwrite,
                           progress=not args.quiet)
    except (ValueError, OSError) as error:
        print(f"resim study: {error}", file=sys.stderr)
        return 1
    paths = []
    if result.finished and not args.no_plots:
        paths = result.plot()
    print(_report(result, time.perf_counter() - started, paths))
    return 1 if result.failures else 0


def _report(result, seconds, plots):
    done, failures = result.finished, result.failures
    walls = [s.get("wall_seconds") for s in result.statuses.values()
             if s.get("status") == "done" and s.get("wall_seconds")]
    lines = [f"resim study: {result.name}: {len(done)} of {len(result.members)} members done"
             f", {len(failures)} failed, in {seconds:.1f} s"
             + (f" (member wall {sum(walls) / len(walls):.2f} s on average)" if walls else "")]
    for name, error in failures.items():
        lines.append(f"  failed {name}: {error}")
    lines.append(f"  results in {result.root}/ (status.csv"
                 + (", indicators.csv" if done else "") + ")")
    if plots:
        lines.append(f"  plots: {', '.join(str(p) for p in plots)}")
    if failures:
        lines.append("  continue with --resume to run the failed members again")
    return "\n".join(lines)


__all__ = ["add_study", "study"]
