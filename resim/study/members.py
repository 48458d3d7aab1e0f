"""Study members: the base case with one assignment of parameter values, read and checked.

:func:`build_members` applies every assignment of a design to the base case's resolved
scene (:func:`resim.scene.writer.case_to_scene`), reads each result as a scene — so a key
path that does not exist, a value of the wrong unit or out of its key's range is the
reader's error, named with the member and raised before any member runs — and returns the
:class:`Member` s with their resolved TOML (what each will run, SI with units named).

Every member lives in its own directory ``<study>/members/<name>/``: ``<name>.toml``
(the resolved case), ``<name>.nc`` (its run) and ``status.json``
(:mod:`resim.study.status`).
"""

import copy
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import tomli_w

from ..scene.reader import loads_case
from ..scene.units import QUANTITY
from ..scene.writer import case_to_scene, case_to_toml
from .parameters import get_value, set_value

NAME_DIGITS = 3


@dataclass
class Member:
    """One run of a study.

    index: position in the design; name: the case name (also its directory and file
    names); assignment: {key path: value as given}; case: the validated case; text: its
    resolved TOML without the header (:func:`resim.scene.writer.case_to_toml`);
    coordinates: {key path: the value in SI (float) or as given (names, integers)};
    units: {key path: the SI unit of the coordinate ("1" for a number, "" for a name)}.
    """

    index: int
    name: str
    assignment: dict
    case: object = field(repr=False)
    text: str = field(repr=False)
    coordinates: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)

    @property
    def digest(self):
        """SHA-256 of the resolved TOML: the member's identity in the study's manifest."""
        return hashlib.sha256(self.text.encode()).hexdigest()

    @property
    def label(self):
        """``"fluid.oil.viscosity=3 cP, ..."`` (``"base"`` for no change)."""
        return ", ".join(f"{path}={value}" for path, value in self.assignment.items()) or "base"

    def directory(self, root):
        return Path(root) / "members" / self.name

    def scene_path(self, root):
        return self.directory(root) / f"{self.name}.toml"

    def output_path(self, root):
        return self.directory(root) / f"{self.name}.nc"


def build_members(base_case, assignments, study_name, anchor):
    """The checked :class:`Member` s of a design's assignments on ``base_case``.

    anchor: the folder relative file paths of parameter values are read from (the study
    file's folder). Raises ValueError naming the member, its parameters and the problem
    (unknown key, wrong unit, out of range, two members the same case).
    """
    base_scene = case_to_scene(base_case)
    members = []
    names = {}
    digests = {}
    for index, assignment in enumerate(assignments):
        assignment = dict(assignment)
        name = _member_name(study_name, index, len(assignments), assignment)
        if name in names:
            raise ValueError(f"study members {names[name]} and {index} would both write "
                             f"{name!r}; give them different names")
        names[name] = index
        member = _member(base_scene, index, name, assignment, Path(anchor))
        if member.digest in digests:
            raise ValueError(f"study members {digests[member.digest]} and {index} are the "
                             f"same case ({member.label}); every member must differ")
        digests[member.digest] = index
        members.append(member)
    return members


def _member_name(study_name, index, count, assignment):
    given = assignment.pop("name", None) if isinstance(assignment, dict) else None
    if given is not None:
        if not isinstance(given, str) or not given.strip() or "/" in given or given in (".", ".."):
            raise ValueError(f"study members[{index}].name: {given!r} is not a valid member "
                             "name (a non-empty string without '/')")
        return given
    digits = max(NAME_DIGITS, len(str(count - 1)))
    return f"{study_name}-{index:0{digits}d}"


def _member(base_scene, index, name, assignment, anchor):
    scene = copy.deepcopy(base_scene)
    scene_path = anchor / f"{name}.toml"
    label = ", ".join(f"{path}={value}" for path, value in assignment.items()) or "base"
    try:
        for path, value in assignment.items():
            set_value(scene, path, value)
        case = loads_case(tomli_w.dumps(scene), scene_path)
    except (ValueError, TypeError) as error:
        text = str(error).removeprefix(f"{scene_path}: ")
        raise ValueError(f"study member {name} ({label}): {text}") from None
    resolved = case_to_scene(case)
    values = {path: get_value(resolved, path) for path in assignment}
    return Member(index, name, dict(assignment), case, case_to_toml(case, header=False),
                  {path: si_value(value) for path, value in values.items()},
                  {path: si_unit(value) for path, value in values.items()})


def si_value(value):
    """A resolved scene value as a coordinate: ``"0.003 Pa*s"`` -> 0.003 (SI), numbers as
    floats, integers and names as they are, lists as their text."""
    if isinstance(value, bool) or isinstance(value, int):
        return value
    if isinstance(value, float):
        return value
    if isinstance(value, str):
        match = QUANTITY.match(value)
        if match is not None:
            number = float(match["number"])
            if math.isfinite(number):
                return number
        return value
    return str(value)


def si_unit(value):
    """The SI unit named in a resolved scene value (``"Pa*s"``), "1" for a number, "" for
    a name."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return "1"
    if isinstance(value, str):
        match = QUANTITY.match(value)
        if match is not None:
            return match["unit"] or "1"
    return ""


__all__ = ["Member", "build_members", "si_value", "si_unit"]
