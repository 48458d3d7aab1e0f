"""A small table type written as aligned Markdown (also printed) and as CSV.

Cells are str, int, float, bool or None. Markdown shows floats with 3-4 significant
digits (None and NaN as "-"); CSV keeps full precision (None and NaN as empty).
"""

import csv
import math
from dataclasses import dataclass, field


@dataclass
class Table:
    """name: file stem; title: heading; columns: header cells; rows: lists of cells; notes:
    sentences printed under the table."""

    name: str
    title: str
    columns: list
    rows: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    def to_markdown(self):
        """The table as aligned GitHub Markdown with its title and notes."""
        cells = [[str(c) for c in self.columns]] + [[format_cell(v) for v in row] for row in self.rows]
        widths = [max(len(row[k]) for row in cells) for k in range(len(self.columns))]
        lines = [f"### {self.title}", ""]
        lines.append(_markdown_row(cells[0], widths))
        lines.append("|" + "|".join("-" * (w + 2) for w in widths) + "|")
        lines += [_markdown_row(row, widths) for row in cells[1:]]
        if self.notes:
            lines.append("")
            lines += [f"- {note}" for note in self.notes]
        return "\n".join(lines) + "\n"

    def write_csv(self, path):
        """Write the header and the rows at full precision to ``path``."""
        with open(path, "w", newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow(self.columns)
            writer.writerows([[csv_cell(v) for v in row] for row in self.rows])


def format_cell(value):
    """Short text of a cell for Markdown."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return format_number(value)
    return str(value).replace("|", "/").replace("\n", " ")


def format_number(value):
    """3-4 significant digits; scientific notation outside [1e-3, 1e5)."""
    if math.isnan(value):
        return "-"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value == 0 or 1e-3 <= abs(value) < 1e5:
        return f"{value:.4g}"
    return f"{value:.3e}"


def csv_cell(value):
    """Full-precision text of a cell for CSV."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return repr(value)
    return value


def _markdown_row(cells, widths):
    return "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths)) + " |"
