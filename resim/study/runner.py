"""A study end to end: :func:`study` (Python) and the :class:`Study` it returns.

``resim.study(base, parameters, design="factorial", ...)`` builds and checks every member
(:mod:`resim.study.members`) before anything runs, writes the study directory::

    <output>/study.json            the manifest: design, seed, members, their digests
    <output>/members.csv           member name, parameters (as given) and label
    <output>/members/<name>/       <name>.toml (resolved case), <name>.nc, status.json

runs the unfinished members on dask.distributed (:mod:`resim.study.engine`) and writes
``status.csv`` and, when members finished, ``indicators.csv`` beside them. A directory that
holds another study (or anything but a study) is never written into; the same study is
continued only with ``resume=True`` (members finished are kept, the others run: pending,
failed, or left running by a killed study), and started afresh only with
``overwrite=True`` (which removes the members' files, nothing else).
"""

import csv
import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from .. import __version__
from ..scene.case import Case
from .design import SAMPLED, assignments
from .engine import run_members
from .members import build_members
from .parameters import Levels, Range, get_value
from .status import DONE, FAILED, STATUS_FILE, status_table

MANIFEST = "study.json"
DEFAULT_OUTPUT_DIR = "outputs"


@dataclass
class Study:
    """A study's members and directory; results are read from the members' files."""

    name: str
    root: Path
    design: str
    members: list = field(repr=False)
    statuses: dict = field(default_factory=dict, repr=False)
    at_pvi: tuple = ()

    @property
    def status(self):
        """pandas DataFrame: status, attempts, wall seconds, error and label per member."""
        return status_table(self.members, self.root)

    @property
    def failures(self):
        """{member name: error message} of the members that failed."""
        return {name: status.get("error") for name, status in self.statuses.items()
                if status.get("status") == FAILED}

    @property
    def finished(self):
        return [name for name, status in self.statuses.items() if status.get("status") == DONE]

    def dataset(self, lazy=True):
        """One xarray Dataset of the finished members (:func:`resim.study.results.member_dataset`)."""
        from .results import member_dataset

        return member_dataset(self.members, self.root, lazy=lazy)

    def indicators(self, at_pvi=None, cut=None):
        """pandas DataFrame of indicators per finished member (:mod:`resim.study.results`)."""
        from .results import BREAKTHROUGH_CUT, indicators

        return indicators(self.members, self.root,
                          self.at_pvi if at_pvi is None else tuple(at_pvi),
                          BREAKTHROUGH_CUT if cut is None else cut)

    def plot(self, directory=None, indicator="recovery"):
        """Ensemble PNGs (bands, sensitivity) in ``directory`` (default ``<root>/plots``);
        returns their paths."""
        from .plots import plot_study

        return plot_study(self, Path(directory) if directory else self.root / "plots",
                          indicator)


def study(base, parameters, design="factorial", *, members=None, seed=0, output=None,
          name=None, client=None, scheduler=None, workers=None, retries=1, resume=False,
          overwrite=False, progress=True, at_pvi=(), anchor=None):
    """Run a study of ``base`` (a scene path or a :class:`resim.Case`); returns a :class:`Study`.

    parameters: {key path: [values]} for factorial and one-at-a-time designs,
    {key path: {"low", "high", "distribution", "mode"}} for "lhs" and "sobol" (with
    ``members`` samples and ``seed``), or a list of {key path: value} (optionally "name")
    for ``design="list"``; see :mod:`resim.study.parameters` for key paths.
    output: the study directory (default ``outputs/<name>``); name: default the base
    case's name + "_study"; client / scheduler / workers: where members run
    (:func:`resim.study.engine.run_members`); retries: further attempts of a failed member;
    resume / overwrite: what to do with an existing directory of this study; at_pvi: PVI
    at which the indicators give recovery and water cut; anchor: the folder relative
    paths in parameter values are read from (default: the current one).
    """
    study_ = prepare(base, parameters, design, members=members, seed=seed, output=output,
                     name=name, resume=resume, overwrite=overwrite, at_pvi=at_pvi,
                     anchor=anchor)
    study_.statuses = run_members(study_.members, study_.root, client=client,
                                  scheduler=scheduler, retries=retries, progress=progress,
                                  workers=workers)
    write_tables(study_)
    return study_


def prepare(base, parameters, design="factorial", *, members=None, seed=0, output=None,
            name=None, resume=False, overwrite=False, at_pvi=(), anchor=None):
    """Build and check the members and lay out the study directory; runs nothing."""
    from ..scene.reader import load_case

    case = load_case(base) if not isinstance(base, Case) else base.validate()
    name = name or f"{case.name}_study"
    root = Path(output) if output is not None else Path(DEFAULT_OUTPUT_DIR) / name
    specs = parameter_specs(parameters, design)
    base_values = {}
    if design == "one-at-a-time":
        from ..scene.writer import case_to_scene

        scene = case_to_scene(case)
        base_values = {spec.path: get_value(scene, spec.path) for spec in specs}
    chosen = assignments(design, specs, members=members, seed=seed, base_values=base_values)
    built = build_members(case, chosen, name, Path(anchor) if anchor else Path.cwd())
    manifest = _manifest(name, design, seed, members, built, case)
    _lay_out(root, manifest, built, resume, overwrite)
    return Study(name, root, design, built, {}, tuple(at_pvi))


def parameter_specs(parameters, design):
    """Levels / Range objects (or the list entries of a "list" design) of ``parameters``."""
    if design == "list":
        if not isinstance(parameters, (list, tuple)):
            raise ValueError("study design 'list': give the members as a list of "
                             "{key path: value} tables")
        return list(parameters)
    if not isinstance(parameters, dict):
        if isinstance(parameters, (list, tuple)) and all(isinstance(p, (Levels, Range))
                                                         for p in parameters):
            return list(parameters)
        raise ValueError("study parameters: expected a table {key path: values or range}")
    specs = []
    for path, spec in parameters.items():
        if isinstance(spec, (Levels, Range)):
            specs.append(spec)
        elif isinstance(spec, dict) and "integers" in spec:
            first, last = _integer_bounds(path, spec)
            specs.append(Levels(path, tuple(range(first, last + 1))))
        elif isinstance(spec, dict):
            unknown = set(spec) - {"low", "high", "distribution", "mode"}
            if unknown or not {"low", "high"} <= set(spec):
                raise ValueError(f"study parameter {path!r}: a range is {{low, high, "
                                 f"distribution, mode}}, got keys {sorted(spec)}")
            if design not in SAMPLED:
                raise ValueError(f"study parameter {path!r}: a range needs a sampled design "
                                 f"('lhs' or 'sobol'); design {design!r} takes a list of values")
            specs.append(Range(path, spec["low"], spec["high"],
                               spec.get("distribution", "uniform"), spec.get("mode")))
        elif isinstance(spec, (list, tuple)):
            specs.append(Levels(path, tuple(spec)))
        else:
            raise ValueError(f"study parameter {path!r}: expected a list of values or a range "
                             f"{{low, high, distribution}}, got {spec!r}")
    return specs


def _integer_bounds(path, spec):
    bounds = spec.get("integers")
    if set(spec) != {"integers"} or not isinstance(bounds, (list, tuple)) or len(bounds) != 2 \
            or not all(isinstance(b, int) and not isinstance(b, bool) for b in bounds) \
            or bounds[0] > bounds[1]:
        raise ValueError(f"study parameter {path!r}: integers = [first, last] takes two "
                         f"integers, first <= last; got {spec!r}")
    return bounds


def _manifest(name, design, seed, count, members, case):
    return {"study": name, "design": design, "seed": seed, "samples": count,
            "base": str(case.path) if case.path is not None else "a case built in Python",
            "resim_version": __version__,
            "members": [{"name": m.name, "label": m.label, "digest": m.digest,
                         "assignment": {k: str(v) for k, v in m.assignment.items()}}
                        for m in members]}


def _lay_out(root, manifest, members, resume, overwrite):
    """Create the study directory or check an existing one; write the member TOMLs."""
    path = root / MANIFEST
    if root.exists() and not root.is_dir():
        raise ValueError(f"study output {root}: exists and is not a directory")
    if path.is_file():
        existing = json.loads(path.read_text(encoding="utf-8"))
        if existing.get("study") != manifest["study"]:
            raise ValueError(f"study output {root}: holds the study "
                             f"{existing.get('study')!r}, not {manifest['study']!r}; choose "
                             "another output directory")
        same = [m["digest"] for m in existing.get("members", [])] == \
            [m["digest"] for m in manifest["members"]]
        started = any((root / "members" / m["name"] / STATUS_FILE).is_file()
                      for m in existing.get("members", []))
        if overwrite:
            _remove_members(root, existing)
        elif same and not started:
            pass                     # laid out before, nothing ran: as new
        elif not resume:
            raise ValueError(f"study output {root}: this study was run there before; pass "
                             "resume=True (--resume) to run what is missing or failed, or "
                             "overwrite=True (--overwrite) to start again")
        elif not same:
            changed = _first_change(existing, manifest)
            raise ValueError(f"study output {root}: the study has changed since it ran there "
                             f"({changed}); resume only continues the same members: use "
                             "--overwrite to start again or another output directory")
    elif root.is_dir() and any(root.iterdir()):
        raise ValueError(f"study output {root}: a directory that is not a study's (no "
                         f"{MANIFEST}) and not empty; resim writes a study only into a new or "
                         "empty directory")
    root.mkdir(parents=True, exist_ok=True)
    for member in members:
        member.directory(root).mkdir(parents=True, exist_ok=True)
        scene = member.scene_path(root)
        if not scene.is_file():
            from ..scene.writer import case_to_toml

            scene.write_text(case_to_toml(member.case), encoding="utf-8")
    path.write_text(json.dumps(manifest, indent=1), encoding="utf-8")
    _write_member_table(root, members)


def _remove_members(root, manifest):
    for entry in manifest.get("members", []):
        directory = root / "members" / entry["name"]
        if directory.is_dir():
            shutil.rmtree(directory)
    for table in ("status.csv", "indicators.csv", "members.csv"):
        (root / table).unlink(missing_ok=True)


def _first_change(existing, manifest):
    old = {m["name"]: m for m in existing.get("members", [])}
    for member in manifest["members"]:
        before = old.get(member["name"])
        if before is None:
            return f"member {member['name']} is new"
        if before["digest"] != member["digest"]:
            return f"member {member['name']} was {before['label']}, now {member['label']}"
    return f"{len(old)} members before, {len(manifest['members'])} now"


def _write_member_table(root, members):
    paths = sorted({path for member in members for path in member.assignment})
    with open(root / "members.csv", "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["member", *paths, "label"])
        for member in members:
            writer.writerow([member.name, *(member.assignment.get(p, "") for p in paths),
                             member.label])


def write_tables(study_):
    """``status.csv`` and (when a member finished) ``indicators.csv`` in the study root."""
    study_.status.to_csv(study_.root / "status.csv")
    if study_.finished:
        study_.indicators().to_csv(study_.root / "indicators.csv")


__all__ = ["Study", "study", "prepare", "parameter_specs", "write_tables"]
