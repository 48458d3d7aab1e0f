"""``resim verify``: run every experiment, write tables (.md, .csv), figures (.png), README.md.

Each :class:`Experiment` pairs a computation (plain data out, from the experiment modules)
with its presentation (tables and figures); :func:`run_verify` runs them in order.
"""

import time
from dataclasses import dataclass, field
from pathlib import Path

from ..meshless.generators import DEFAULT_SMOOTHING_RATIO
from ..meshless.schemes import SCHEMES
from . import (hard_cases, monotonicity, nonlinear_case, plots, report_conservation,
               report_summary, report_tables)
from .convergence import ConvergenceConfig, run_convergence
from .paper_experiments import linear_operator_checks, quadratic_operator_checks
from .report import write_readme
from .work_precision import WorkPrecisionConfig, run_work_precision


@dataclass(frozen=True)
class VerifyConfig:
    """Sizes of one verification run (see :meth:`make`)."""

    quick: bool
    levels: tuple
    work_smoothing_ratios: tuple
    nonlinear_mobilities: tuple
    schemes: tuple = tuple(SCHEMES)
    smoothing_ratio: float = DEFAULT_SMOOTHING_RATIO
    hard_levels: tuple = (0, 1, 2)
    anisotropy_intervals: tuple = (32, 64)
    monotone_intervals: int = 44
    monotone_angles: tuple = monotonicity.ANGLES
    work_anisotropic_levels: tuple = (0, 1, 2, 3)

    @classmethod
    def make(cls, quick):
        """Full run: levels k = 0..4, c in (1.2, 1.5, 2.0), both nonlinear mobilities, case f
        on 45^2 clouds at five angles, the anisotropic work-precision problem at k = 0..3;
        quick: k = 0..2, c = 1.5, the polynomial mobility only, case f on 25^2 clouds at
        30 and 67.5 degrees, the anisotropic work-precision problem at k = 0..2."""
        if quick:
            return cls(True, (0, 1, 2), (1.5,), tuple(nonlinear_case.MOBILITIES)[:1],
                       monotone_intervals=24, monotone_angles=(30.0, 67.5),
                       work_anisotropic_levels=(0, 1, 2))
        return cls(False, (0, 1, 2, 3, 4), (1.2, 1.5, 2.0), tuple(nonlinear_case.MOBILITIES))


@dataclass
class Section:
    """One experiment's output: tables, figure file names, wall time [s], text."""

    title: str
    text: str
    tables: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    seconds: float = 0.0


def compute_fig1(config, progress):
    """Fig. 1 operator checks (list of OperatorCheck)."""
    return linear_operator_checks(config.schemes, config.smoothing_ratio)


def present_fig1(checks, config, output):
    """Fig. 1 table and figure."""
    return ([report_tables.linear_operator_table(checks, config.smoothing_ratio)],
            [plots.plot_linear_operator(checks, output / "fig1_linear_operator.png")])


def compute_fig2(config, progress):
    """Fig. 2 operator checks (list of OperatorCheck)."""
    return quadratic_operator_checks(config.schemes, config.smoothing_ratio)


def present_fig2(checks, config, output):
    """Fig. 2 table and figure."""
    return ([report_tables.quadratic_operator_table(checks, config.smoothing_ratio)],
            [plots.plot_quadratic_errors(checks, output / "fig2_quadratic_operator.png")])


def compute_table1(config, progress):
    """Table 1 series (list of ConvergenceSeries)."""
    return run_convergence(ConvergenceConfig(config.levels, config.schemes,
                                             config.smoothing_ratio), progress)


def present_table1(series, config, output):
    """The all-schemes summary, the conservation table, one table per scheme, the error-vs-h
    figure."""
    c = config.smoothing_ratio
    tables = [report_tables.convergence_summary_table(series, c),
              report_conservation.table1_conservation_table(series)]
    tables += report_tables.convergence_scheme_tables(series, config.levels)
    return tables, [plots.plot_convergence(series, output / "table1_convergence.png")]


def compute_work_precision(config, progress):
    """Work-precision lines (list of WorkLine); no scalar: the tensors are anisotropic. The
    anisotropic problem at the middle smoothing ratio, for the linear schemes that converge
    on it and the monotone one."""
    schemes = tuple(s for s in config.schemes if s != "scalar")
    ratios = config.work_smoothing_ratios
    return run_work_precision(WorkPrecisionConfig(
        config.levels, schemes, ratios, anisotropic_levels=config.work_anisotropic_levels,
        anisotropic_schemes=tuple(s for s in ("consistent", "conservative", "monotone")
                                  if s in config.schemes),
        anisotropic_smoothing_ratio=ratios[len(ratios) // 2]), progress)


def present_work_precision(lines, config, output):
    """Seconds-per-digit and per-solve tables, the error-vs-time figure."""
    return ([report_tables.seconds_per_digit_table(lines),
             report_tables.work_precision_table(lines)],
            [plots.plot_work_precision(lines, output / "work_precision.png")])


def compute_hard(config, progress):
    """{case letter: list of rows} of hard cases a-e."""
    schemes, c, levels = config.schemes, config.smoothing_ratio, config.hard_levels
    return {
        "a": hard_cases.rotated_anisotropy(schemes, c, config.anisotropy_intervals),
        "b": hard_cases.high_contrast_inclusion(schemes, c, levels),
        "c": hard_cases.distorted_clouds(schemes, c, levels),
        "d": hard_cases.degenerate_neighbourhoods(schemes, c),
        "e": nonlinear_case.nonlinear_mobility(schemes, c, config.nonlinear_mobilities),
    }


def present_hard(rows, config, output):
    """One table per hard case."""
    c, levels = config.smoothing_ratio, config.hard_levels
    return ([report_tables.anisotropy_table(rows["a"], c),
             report_tables.contrast_table(rows["b"], c),
             report_tables.distorted_table(rows["c"], levels, c),
             report_tables.degenerate_table(rows["d"]),
             report_tables.nonlinear_table(rows["e"], c)], [])


def compute_maximum(config, progress):
    """Case f rows (list of MonotoneRow)."""
    return monotonicity.maximum_principle(config.schemes, config.smoothing_ratio,
                                          config.monotone_intervals, config.monotone_angles,
                                          progress=progress)


def present_maximum(rows, config, output):
    """Case f: ranges per scheme, the monotone scheme's iteration, conservation; figure."""
    return ([report_conservation.maximum_principle_table(rows, config.smoothing_ratio),
             report_conservation.monotone_table(rows),
             report_conservation.maximum_principle_conservation_table(rows)],
            [plots.plot_maximum_principle(rows, output / "hard_f_maximum_principle.png")])


@dataclass(frozen=True)
class Experiment:
    """A titled step: ``compute(config, progress) -> results`` (plain data) and
    ``present(results, config, output_dir) -> (tables, figure paths)``."""

    key: str
    title: str
    text: str
    compute: object
    present: object


EXPERIMENTS = (
    Experiment("fig1", "Fig. 1: linear pressure", "The discrete operator applied to a linear "
               "pressure (paper Fig. 1); linear exactness is the first property a scheme must "
               "have.", compute_fig1, present_fig1),
    Experiment("fig2", "Fig. 2: quadratic pressure", "The discrete operator applied to a "
               "quadratic pressure (paper Fig. 2): where do the errors sit?", compute_fig2,
               present_fig2),
    Experiment("table1", "Table 1: convergence rates", "Dirichlet problems with manufactured "
               "solutions over five refinement levels (three with --quick), and how well each "
               "solve conserves: the flux forms' particle balances and every scheme's rate "
               "balance.", compute_table1, present_table1),
    Experiment("work_precision", "Work-precision", "Error against wall time, and the time "
               "factor that buys one more correct digit, on Table 1's smooth problem and on a "
               "strongly anisotropic one with an interior maximum, where the monotone scheme's "
               "limiter acts (the cost of monotonicity).", compute_work_precision,
               present_work_precision),
    Experiment("hard", "Hard cases", "Strong anisotropy, high contrast, very distorted and "
               "degenerate clouds, and a pressure-dependent mobility.", compute_hard,
               present_hard),
    Experiment("maximum", "Hard case f: maximum principle", "Anisotropy 1000:1 at several "
               "angles with Dirichlet boundaries, with no-flow boundaries and two fixed "
               "interior pressures, and with a well pair, on a lattice and a jittered cloud: "
               "which schemes stay within the bounds, what the monotone scheme's iteration "
               "costs, and what each scheme's rates balance to.", compute_maximum,
               present_maximum),
)


def run_verify(output_dir, quick=False, echo=print, progress=None, config=None):
    """Run every experiment, write its files into ``output_dir`` and echo its tables.

    ``config`` (a :class:`VerifyConfig`) overrides the sizes chosen by ``quick``; ``echo``
    receives each table's Markdown, ``progress`` one line per cloud (or None).
    Returns (list of :class:`Section`, total seconds).
    """
    output = Path(output_dir)
    output.mkdir(parents=True, exist_ok=True)
    config = config or VerifyConfig.make(quick)
    start = time.perf_counter()
    sections, results = [], {}
    for experiment in EXPERIMENTS:
        begin = time.perf_counter()
        results[experiment.key] = experiment.compute(config, progress)
        tables, figures = experiment.present(results[experiment.key], config, output)
        section = Section(experiment.title, experiment.text, tables,
                          [Path(f).name for f in figures], time.perf_counter() - begin)
        write_tables(tables, output)
        echo(f"## {section.title} ({section.seconds:.1f} s)\n")
        for table in tables:
            echo(table.to_markdown())
        sections.append(section)
    summary = report_summary.scheme_summary_table(results, config.schemes)
    write_tables([summary], output)
    echo(summary.to_markdown())
    sections.insert(0, Section("Summary", "The key number of every experiment, per scheme; "
                               "details in the sections below.", [summary]))
    total = time.perf_counter() - start
    write_readme(output / "README.md", sections, config, total)
    return sections, total


def write_tables(tables, output):
    """Each table as ``<name>.md`` and ``<name>.csv`` in ``output``."""
    for table in tables:
        (output / f"{table.name}.md").write_text(table.to_markdown())
        table.write_csv(output / f"{table.name}.csv")
