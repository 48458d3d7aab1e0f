"""Study files: ``resim study STUDY.toml`` reads its design from a TOML file.

::

    base = "../cases/quarter_five_spot.toml"   # the base scene, relative to this file
    name = "viscosity_sweep"                   # default: this file's name
    output = "../outputs/viscosity_sweep"       # default: outputs/<name> (current folder)
    design = "factorial"   # factorial | one-at-a-time | list | lhs | sobol
    members = 16           # lhs and sobol: the number of samples
    seed = 0               # lhs and sobol: the random seed
    retries = 1            # further attempts of a failed member
    at_pvi = [0.5, 1.0]    # indicators: recovery and water cut at these PVI

    [parameters]           # key path = values (factorial, one-at-a-time) or a range
    "fluid.oil.viscosity" = ["1 cP", "3 cP", "10 cP"]
    "model.rock.permeability.seed" = { integers = [0, 9] }
    "wells.I1.rate" = { low = "100 m3/day", high = "400 m3/day", distribution = "uniform" }

    [[members]]            # design = "list": one table per member (optional name)
    name = "tight"
    "model.rock.permeability.value" = "10 mD"

Key paths and ranges: :mod:`resim.study.parameters`; designs: :mod:`resim.study.design`.
Relative paths (``base``, ``output``, file paths in parameter values) are relative to the
study file.
"""

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..scene.toml_values import (check_keys, read_choice, read_integer, read_quantities,
                                 read_table, read_tables, read_text)
from .design import DESIGNS

STUDY_KEYS = {"base", "name", "output", "design", "members", "seed", "retries", "at_pvi",
              "parameters", "description"}


@dataclass
class StudyFile:
    """What a study file asks for (paths resolved against the file's folder)."""

    path: Path
    base: Path
    name: str
    output: Path | None
    design: str
    parameters: object
    members: int | None = None
    seed: int = 0
    retries: int = 1
    at_pvi: tuple = ()
    description: str = ""
    extra: dict = field(default_factory=dict)

    def arguments(self):
        """The keyword arguments of :func:`resim.study.runner.study` (without the engine's)."""
        return {"base": self.base, "parameters": self.parameters, "design": self.design,
                "members": self.members, "seed": self.seed, "output": self.output,
                "name": self.name, "retries": self.retries, "at_pvi": self.at_pvi,
                "anchor": self.path.parent}


def load_study_file(path):
    """The :class:`StudyFile` of a study TOML; ValueError naming the file and key."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: study file not found")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{path}: not a valid TOML study file: {error}") from None
    try:
        return _read(data, path)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def _read(data, path):
    check_keys(data, "", STUDY_KEYS, required=("base",))
    folder = path.parent
    base = folder / read_text(data, "base", "")
    if not base.is_file():
        raise ValueError(f"base: scene file {read_text(data, 'base', '')!r} not found (looked "
                         f"for {base})")
    design = read_choice(data, "design", DESIGNS, "", default="factorial")
    if design == "list":
        if "parameters" in data:
            raise ValueError("parameters: a 'list' design gives its members as [[members]] "
                             "tables, not [parameters]")
        parameters = read_tables(data, "members", "")
        members = None
    else:
        parameters = read_table(data, "parameters", "")
        members = data.get("members")
        if members is not None and not isinstance(members, int):
            raise ValueError(f"members: design {design!r} takes the number of members (an "
                             f"integer), got {members!r}")
    output = data.get("output")
    return StudyFile(
        path=path, base=base, name=read_text(data, "name", "", default=path.stem),
        output=None if output is None else folder / read_text(data, "output", ""),
        design=design, parameters=parameters, members=members,
        seed=read_integer(data, "seed", "", default=0, minimum=0),
        retries=read_integer(data, "retries", "", default=1, minimum=0),
        at_pvi=tuple(read_quantities(data, "at_pvi", "dimensionless", "", default=[])),
        description=read_text(data, "description", "", default=""))


__all__ = ["StudyFile", "load_study_file"]
