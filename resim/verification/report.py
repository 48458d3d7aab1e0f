"""The verification report ``README.md``: run facts, then each section's text, figures, tables."""

import datetime
import os
import platform

from .. import __version__


def run_facts(config, total_seconds):
    """Bullet lines describing the run (command, version, machine, sizes, wall time)."""
    command = "resim verify --quick" if config.quick else "resim verify"
    return [
        f"- command: `{command}`; resim {__version__}; "
        f"{datetime.datetime.now().isoformat(timespec='seconds')}",
        f"- machine: {platform.platform()}, Python {platform.python_version()}, "
        f"{os.cpu_count()} CPUs",
        f"- refinement levels k = {list(config.levels)} (spacing 0.245 m / 2^k); "
        f"smoothing ratio c = h/dx = {config.smoothing_ratio:g} (work-precision: "
        f"{list(config.work_smoothing_ratios)}); schemes {list(config.schemes)}",
        f"- maximum principle (case f): {config.monotone_intervals + 1}^2 clouds, angles "
        f"{list(config.monotone_angles)} deg; anisotropic work-precision levels "
        f"{list(config.work_anisotropic_levels)}",
        f"- total wall time {total_seconds:.1f} s",
    ]


def section_markdown(section):
    """## title, text, figures and tables of one :class:`resim.verification.runner.Section`."""
    timing = f" ({section.seconds:.1f} s)" if section.seconds else ""
    lines = [f"## {section.title}", "", f"{section.text}{timing}", ""]
    lines += [f"![{name}]({name})\n" for name in section.figures]
    lines += [table.to_markdown() for table in section.tables]
    return "\n".join(lines)


def write_readme(path, sections, config, total_seconds):
    """Write the report collecting every table to ``path``."""
    header = ["# resim verification report", "",
              "Reproduction of the numerical experiments of Lukyanov & Vuik (2017), "
              "'Meshless Multi-Point Flux Approximation', Section 5, for every pressure "
              "scheme of resim, plus hard cases beyond the paper. Every table is also written "
              "as .md and .csv beside this file.", ""] + run_facts(config, total_seconds) + [""]
    path.write_text("\n".join(header) + "\n" + "\n".join(section_markdown(s) for s in sections))
    return path
