#!/usr/bin/env python
"""Fault and bad-input campaign: how resim behaves on bad scenes, bad arguments, damaged or
foreign output files, signals, full disks and concurrent access.

Every trial is generated from the tables below and classified automatically into exactly one
outcome:

==================  ========================================================================
outcome             meaning
==================  ========================================================================
``fine``            expected success whose result passes the checks (finite pressure and
                    saturation, saturation in [swc, 1 - sor] (compressible: [0, 1]),
                    |water_volume_balance_relative| <= 1e-10, pressure and BHP > 0, status
                    complete, the end reached, no duplicate records, producers produce and
                    injectors inject), or an expected refusal that is a clear error
``clear error``     refused, unexpectedly or where either answer was acceptable, with a clear
                    message: CLI exit code != 0, no Traceback, one ``resim`` line naming a
                    key, file or value; API: ValueError, FileNotFoundError, OutputError,
                    RestartError, SimulationError (IllPosedError) or RunInterrupted with a
                    message that is not a bare numpy/h5py/Python text
``raw traceback``   a Traceback on the CLI's stderr; an API exception of another type
                    (KeyError, IndexError, AttributeError, ZeroDivisionError, a TypeError
                    not raised by resim itself,
                    LinAlgError, MemoryError, library OSError, ...); or a refusal whose
                    message is library text, points into internals, is empty or not one line
``silently wrong``  success (exit 0 / no exception) where a check fails, or where a refusal
                    was required; and any broken promise around a refusal: a file that is not
                    the run's own overwritten, a refused restart that changed the output, a
                    restart that does not reproduce the continuous run, lost records ...
``hang``            no result within the timeout (120 s per CLI trial, 60 s per in-process
                    trial, both options)
``crash``           death by a signal (negative return code: segfault, abort, kill)
==================  ========================================================================

Areas: ``run`` (CLI runs of scenes: wells, controls, clouds, property files, schemes),
``restart`` (``--restart`` on missing, damaged, foreign and finished files; SIGINT, SIGTERM and
kill -9 mid-run then ``--restart``, compared with the continuous run), ``output`` (what ``-o``
may point at, full filesystems, ``ulimit -f``, an output deleted or replaced during the run,
two writers, a reader holding the file open), ``scene`` (every key of
cases/quarter_five_spot.toml, its model, and the effect sections of the other shipped cases:
negative, zero, NaN, inf, huge, wrong unit, wrong type, missing, misspelt, unknown keys, empty
tables; read and run in-process through ``resim.load_case`` and ``resim.run``, a sample of
them through the CLI) and ``api`` (bad arguments to ``resim.solve_pressure``, the cloud
generators, ``resim.load_case`` and ``resim.run`` on cases edited in Python).

In-process trials run in a worker subprocess (restarted after a crash or a hang) so nothing
can take the campaign down; every child gets a 4 GiB address-space limit, so an attempt to
build a huge cloud shows as a MemoryError instead of exhausting the shared machine. Trials
run one at a time by default (``--jobs`` only parallelises the independent CLI scene runs).

    python benchmarks/fault_campaign.py                      # the whole campaign (~15 min)
    python benchmarks/fault_campaign.py --quick              # a few trials per area (< 60 s)
    python benchmarks/fault_campaign.py --areas restart,output --output outputs/x.csv
    python benchmarks/fault_campaign.py --only 'scene/q5.relperm.swc.*' --workdir /tmp/fc
    python benchmarks/fault_campaign.py --list               # names only

Every trial keeps its files in ``--workdir``/<area>/<name>/ (scene, model, outputs, the
child's stdout and stderr); the CSV (and a JSON twin) has one row per trial with the command
that reproduces it. The permission trials run as whoever runs the campaign: as root a
read-only directory is writable, and they are classified as they come out.
"""

import argparse
import csv
import fnmatch
import hashlib
import json
import math
import os
import re
import resource
import select
import shutil
import signal
import subprocess
import sys
import time
import tomllib
import traceback
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
CASES = REPO / "cases"
AREAS = ("run", "restart", "output", "scene", "api")
OUTCOMES = ("fine", "clear error", "raw traceback", "silently wrong", "hang", "crash")
CLI_TIMEOUT = 120.0
WORKER_TIMEOUT = 60.0
MEMORY_LIMIT = 4 << 30
BALANCE_TOLERANCE = 1e-10
BOUND_TOLERANCE = 1e-12
RESTART_TOLERANCE = 1e-6
"""Largest |dS| and |dp|/p between a restarted and the continuous run at common times."""
SENTINEL = ".fault_campaign"
RESULT_PREFIX = "@@RESULT "

# =============================================================================================
# Scenes: the shipped cases on small clouds, as TOML documents (dicts) that trials mutate
# =============================================================================================

BASES = {
    # base: (shipped case, particle spacing that keeps it small)
    "q5": ("quarter_five_spot", "40 m"),
    "q5fine": ("quarter_five_spot", "10 m"),          # long enough to interrupt (~7 s)
    "grav": ("gravity_segregation", "2 m"),
    "xsec": ("cross_section_waterflood", "10 m"),
    "comp": ("compressible_depletion", "40 m"),
    "stress": ("stress_sensitive", "40 m"),
    "bl": ("buckley_leverett", "5 m"),
    "theis": ("well_test_drawdown", "100 m"),
    "het": ("five_spot_heterogeneous", "40 m"),
    "aniso": ("five_spot_anisotropic", "40 m"),
    "incl": ("inclusion_low_perm", "40 m"),
}
DELETE = object()


def base_docs(base):
    """(scene, model) TOML documents of a base; the scene names its model as model.toml."""
    case, spacing = BASES[base]
    scene_path = CASES / f"{case}.toml"
    scene = tomllib.loads(scene_path.read_text())
    model = tomllib.loads((scene_path.parent / scene["model"]).read_text())
    scene["model"] = "model.toml"
    scene["particles"]["spacing"] = spacing
    return scene, model


def _parts(path):
    parts = []
    for piece in path.split("."):
        match = re.fullmatch(r"([^\[]+)((?:\[\d+\])*)", piece)
        parts.append(match.group(1))
        parts += [int(i) for i in re.findall(r"\[(\d+)\]", match.group(2))]
    return parts


def edit(docs, path, value):
    """Set (value), delete (DELETE) or rename (("rename", new)) the key ``path`` of the scene
    (or of the model: ``model:geometry.upper``); missing tables on the way are created."""
    scene, model = docs
    doc, path = (model, path[6:]) if path.startswith("model:") else (scene, path)
    parts = _parts(path)
    node = doc
    for part in parts[:-1]:
        if isinstance(part, str) and part not in node:
            node[part] = {}
        node = node[part]
    last = parts[-1]
    if value is DELETE:
        del node[last]
    elif isinstance(value, tuple) and value and value[0] == "rename":
        node[value[1]] = node.pop(last)
    else:
        node[last] = value


def lookup(docs, path):
    scene, model = docs
    doc, path = (model, path[6:]) if path.startswith("model:") else (scene, path)
    node = doc
    for part in _parts(path):
        node = node[part]
    return node


def toml_dumps(doc):
    """A TOML text of a document (tables, arrays of tables, inline values, nan and inf)."""
    lines = []
    _toml_table(doc, [], lines)
    return "\n".join(lines) + "\n"


def _toml_key(key):
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


def _toml_value(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML for {value!r}")


def _is_table_array(value):
    return isinstance(value, list) and value and all(isinstance(v, dict) for v in value)


def _toml_table(table, prefix, lines):
    for key, value in table.items():
        if not isinstance(value, dict) and not _is_table_array(value):
            lines.append(f"{_toml_key(key)} = {_toml_value(value)}")
    for key, value in table.items():
        name = prefix + [_toml_key(key)]
        if isinstance(value, dict):
            lines.append(f"\n[{'.'.join(name)}]")
            _toml_table(value, name, lines)
        elif _is_table_array(value):
            for item in value:
                lines.append(f"\n[[{'.'.join(name)}]]")
                _toml_table(item, name, lines)


def write_scene(directory, base, edits=(), files=None, name="scene.toml"):
    """Write the base's scene and model with ``edits`` [(path, value)] into ``directory``;
    files: {name: bytes | str | callable(path)} written next to them. Returns (path, docs)."""
    docs = base_docs(base)
    for path, value in edits:
        edit(docs, path, value)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "model.toml").write_text(toml_dumps(docs[1]))
    scene = directory / name
    scene.write_text(toml_dumps(docs[0]))
    for file_name, content in (files or {}).items():
        target = directory / file_name
        if callable(content):
            content(target)
        elif isinstance(content, bytes):
            target.write_bytes(content)
        else:
            target.write_text(content)
    return scene, docs


# =============================================================================================
# Checks of a run's output file
# =============================================================================================

TIME_UNITS = {"s": 1.0, "min": 60.0, "h": 3600.0, "hour": 3600.0, "day": 86400.0,
              "days": 86400.0, "d": 86400.0}


def _number(value, units=None):
    """A float of a TOML value: a number, or "<number> <unit>" with a unit of ``units``."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        match = re.fullmatch(r"\s*([-+0-9.eE]+|nan|inf)\s*(\S*)\s*", value)
        if match:
            try:
                number = float(match.group(1))
            except ValueError:
                return None
            if not match.group(2):
                return number
            if units and match.group(2) in units:
                return number * units[match.group(2)]
    return None


def expectations(scene):
    """What a successful run of the scene document must show."""
    relperm = scene.get("relperm", {}) if isinstance(scene.get("relperm"), dict) else {}
    effects = scene.get("effects", [])
    effects = effects if isinstance(effects, list) else []
    swc, sor = _number(relperm.get("swc", 0.0)), _number(relperm.get("sor", 0.0))
    low, high = 0.0, 1.0
    if relperm.get("model") == "corey" and swc is not None and sor is not None:
        low, high = swc, 1.0 - sor
    if "compressibility" in effects:
        low, high = 0.0, 1.0
    schedule = scene.get("schedule", {}) if isinstance(scene.get("schedule"), dict) else {}
    wells = [w for w in scene.get("wells", []) if isinstance(w, dict)] \
        if isinstance(scene.get("wells"), list) else []
    return {"low": low, "high": high, "mode": scene.get("mode", "two-phase"),
            "end_pvi": _number(schedule.get("end_pvi")), "report_pvi": _number(schedule.get("report_every_pvi")),
            "end": _number(schedule.get("end"), TIME_UNITS),
            "report": _number(schedule.get("report_every"), TIME_UNITS),
            "wells": [(w.get("type"), bool(w.get("allow_crossflow", False))) for w in wells]}


def check_run_file(path, scene=None):
    """Problems of a run file that its run reported as a success ([] if none). scene: the
    scene document (default: the scene text the file carries)."""
    import h5py

    path = Path(path)
    if not path.is_file():
        return [f"the run succeeded but {path.name} does not exist"]
    problems = []
    try:
        with h5py.File(path, "r") as f:
            if scene is None:
                text = f.attrs.get("scene", "")
                text = text.decode() if isinstance(text, bytes) else str(text)
                try:
                    scene = tomllib.loads(text)
                except tomllib.TOMLDecodeError:
                    scene = {}
            status = f.attrs.get("run_status", b"")
            status = status.decode() if isinstance(status, bytes) else str(status)
            data = {name: np.asarray(f[name][...]) for name in
                    ("time", "pressure", "water_saturation", "water_volume_balance_relative",
                     "well_bhp", "well_water_rate", "well_oil_rate", "pvi", "conservation_error")
                    if name in f}
    except Exception as error:      # an unreadable file after a success is the finding
        return [f"the run succeeded but {path.name} cannot be read: {type(error).__name__}: {error}"]
    expect = expectations(scene)
    if status != "complete":
        problems.append(f"run_status is {status!r}, not 'complete'")
    t = data.get("time")
    if t is None or t.size == 0:
        return problems + ["no records"]
    if not np.all(np.isfinite(t)):
        problems.append(f"non-finite record times {t[~np.isfinite(t)][:3].tolist()}")
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        problems.append(f"record times not increasing (duplicate records?): t[{k}] = {t[k]:.9g}, "
                        f"t[{k + 1}] = {t[k + 1]:.9g}")
    p, s = data.get("pressure"), data.get("water_saturation")
    for name, values in (("pressure", p), ("water_saturation", s)):
        if values is not None and not np.all(np.isfinite(values)):
            problems.append(f"{name} has {int(np.sum(~np.isfinite(values)))} non-finite values")
    if s is not None and np.all(np.isfinite(s)):
        if s.min() < expect["low"] - BOUND_TOLERANCE or s.max() > expect["high"] + BOUND_TOLERANCE:
            problems.append(f"water saturation {s.min():.6g} .. {s.max():.6g} outside "
                            f"[{expect['low']:.6g}, {expect['high']:.6g}]")
    if p is not None and np.all(np.isfinite(p)) and p.min() <= 0:
        problems.append(f"pressure down to {p.min():.6g} Pa (<= 0) with a positive datum")
    bhp = data.get("well_bhp")
    if bhp is not None and np.any(np.isfinite(bhp) & (bhp <= 0)):
        problems.append(f"well BHP down to {np.nanmin(bhp):.6g} Pa (<= 0)")
    balance = data.get("water_volume_balance_relative")
    if balance is not None and expect["mode"] != "pressure":
        worst = np.max(np.abs(balance)) if np.all(np.isfinite(balance)) else float("nan")
        if not worst <= BALANCE_TOLERANCE:
            problems.append(f"|water_volume_balance_relative| up to {worst:.3g} (> {BALANCE_TOLERANCE:g})")
    error = data.get("conservation_error")
    if error is not None and not np.all(np.isfinite(error)):
        problems.append("non-finite conservation_error")
    if expect["end_pvi"] and data.get("pvi") is not None and expect["mode"] != "pressure":
        last = float(data["pvi"][-1])
        if not last >= expect["end_pvi"] * (1 - 1e-6):
            problems.append(f"ended at PVI {last:.6g}, short of end_pvi = {expect['end_pvi']:g}")
        if expect["report_pvi"] and expect["end_pvi"] > 0:
            most = math.ceil(expect["end_pvi"] / expect["report_pvi"] - 1e-9) + 2
            if t.size > most:
                problems.append(f"{t.size} records, at most {most} expected (duplicates?)")
    if expect["end"] and expect["end"] > 0:
        if not t[-1] >= expect["end"] * (1 - 1e-9):
            problems.append(f"ended at t = {t[-1]:.6g} s, short of end = {expect['end']:.6g} s")
        if expect["report"]:
            most = math.ceil(expect["end"] / expect["report"] - 1e-9) + 2
            if t.size > most:
                problems.append(f"{t.size} records, at most {most} expected (duplicates?)")
    water, oil = data.get("well_water_rate"), data.get("well_oil_rate")
    if water is not None and oil is not None and water.shape[1:] == (len(expect["wells"]),) \
            and water.size:
        total = water + oil
        scale = max(float(np.nanmax(np.abs(total))), 1e-300)
        for k, (kind, crossflow) in enumerate(expect["wells"]):
            column = total[:, k]
            if kind == "injector" and np.nanmax(column) > 1e-9 * scale:
                problems.append(f"injector {k} produces (rate {np.nanmax(column):.3g} m3/s > 0)")
            if kind == "injector" and np.nanmax(np.abs(oil[:, k])) > 1e-9 * scale:
                problems.append(f"injector {k} has an oil rate {np.nanmax(np.abs(oil[:, k])):.3g}")
            if kind == "producer" and not crossflow and np.nanmin(column) < -1e-9 * scale:
                problems.append(f"producer {k} injects (rate {np.nanmin(column):.3g} m3/s) "
                                "without allow_crossflow")
    return problems


def read_records(path):
    """(time, pressure, saturation) of a run file (None if unreadable)."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return (np.asarray(f["time"][...]), np.asarray(f["pressure"][...]),
                    np.asarray(f["water_saturation"][...]))
    except Exception:
        return None


def compare_runs(path, reference):
    """Problems of a restarted run against the continuous one at their common record times,
    and a note with the differences."""
    got, ref = read_records(path), read_records(reference)
    if got is None or ref is None:
        return ["restarted or reference file unreadable"], ""
    times, p, s = got
    common = [(i, j) for i, a in enumerate(times) for j, b in enumerate(ref[0])
              if abs(a - b) <= 1e-6 * max(abs(b), 1.0)]
    if len(common) < len(ref[0]):
        return [f"restarted run has {len(common)} of the continuous run's {len(ref[0])} report "
                "times"], ""
    i, j = map(list, zip(*common))
    ds = float(np.max(np.abs(s[i] - ref[2][j])))
    dp = float(np.max(np.abs(p[i] - ref[1][j]) / np.abs(ref[1][j])))
    note = f"vs continuous run: max |dS| = {ds:.3g}, max |dp|/p = {dp:.3g} over {len(i)} records"
    if not (ds <= RESTART_TOLERANCE and dp <= RESTART_TOLERANCE):
        return [f"restart does not reproduce the continuous run: {note}"], note
    return [], note


def sha256(path):
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as error:
        return f"unreadable: {error.strerror}"


# =============================================================================================
# Trials, observations, the classifier
# =============================================================================================

@dataclass
class Trial:
    area: str
    name: str
    runner: str                 # key of RUNNERS
    expect: str                 # "ok", "refuse" or "any"
    spec: dict = field(default_factory=dict)
    quick: bool = False
    summary: str = ""


@dataclass
class Observation:
    via: str = "cli"            # "cli" or "api"
    refused: bool = False
    timed_out: bool = False
    signal: int | None = None
    returncode: int | None = None
    stderr: str = ""
    exc_type: str = ""
    clear_type: bool = True
    message: str = ""
    problems: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    seconds: float = 0.0
    reproduce: str = ""
    skipped: str = ""


BARE_TEXTS = [
    r"could not convert", r"invalid literal for", r"could not broadcast", r"operands could not",
    r"array must not contain", r"[Ss]ingular matrix", r"setting an array element",
    r"too many indices", r"is out of bounds for", r"not aligned", r"zero-size array",
    r"math domain error", r"[Uu]nable to (open|create|synchronously|lock|truncate)",
    r"NetCDF: ", r"inhomogeneous", r"cannot reshape", r"has no len", r"codec can't decode",
    r"Failed to interpret file", r"allow_pickle", r"unsupported operand", r"not subscriptable",
    r"object is not (callable|iterable)", r"truth value of an array", r"division by zero",
    r"unhashable type", r"'NoneType'", r"has no attribute", r"must be real number",
    r"expected str, bytes", r"Cannot cast", r"ufunc", r"^\s*$", r"Expected a (value|key)",
    r"Invalid (value|statement)", r"out of range float", r"float division",
    r"not supported between",
]
ARGUMENTS = (r"^(points|mobility|dirichlet|neumann|source|rtol|spacing|volumes|scheme|smoothing|"
             r"solver|nonlinear|initial|jitter|amplitude|radius|centre|lower|upper|layout|"
             r"boundary_mask|boundary_normals|smoothing_ratio|swc|sor|nw|no|krw_max|kro_max)\b")
"""A message that starts with the argument's name names it."""
INTERNALS = r"\.py\", line \d+|\.py:\d+|site-packages|<module>|object at 0x|\bnumba\.|\bllvm"
NAMES = (ARGUMENTS + r"|^[\w\[\].-]+: |\[\[?\w+\]\]?|[A-Za-z_]+(\[\d+\])?\.[A-Za-z_]+|\.(toml|nc|npy|lock|txt)\b|/"
         r"|'[^']*'|\"[^\"]*\"|\d|=|\b[a-z]+_[a-z_]+\b")
"""What a clear message names: a key (``wells[0].rate``, ``model: ...``), a file, a value."""
CONTEXT = ARGUMENTS + r"|^[\w\[\].-]+: |[A-Za-z_]+(\[\d+\])?\.[A-Za-z_]+|\.(toml|nc|npy|lock|txt)\b|/"
"""What resim's own words before a library text must name (a key or a file)."""


def unclear(text, full=None):
    """Why a refusal's message is not a clear one (None if it is). text: the message without
    the CLI's ``resim run: scene.toml:`` prefix; full: with it (for what it names). A library
    text counts as bare unless resim's own words before it name the key or file."""
    full = text if full is None else full
    if not text.strip():
        return "empty message"
    if re.search(INTERNALS, text):
        return "message points into internals"
    for pattern in BARE_TEXTS:
        match = re.search(pattern, text)
        if match and not re.search(CONTEXT, text[:match.start()]):
            return f"bare library text ({pattern!r})"
    if not re.search(NAMES, full):
        return "message names no key, file or value"
    return None


def cli_message(stderr):
    """(the resim lines of a CLI's stderr, the other lines)."""
    lines = [line for line in stderr.splitlines() if line.strip()]
    ours = [line for line in lines if line.startswith("resim ")]
    return ours, [line for line in lines if not line.startswith("resim ")]


def _strip_prefix(line):
    """The message of ``resim run: [path: ]message``: without the command and the scene path
    the CLI puts in front (so a bare library text behind the path still shows)."""
    text = re.sub(r"^resim \w+: ", "", line)
    return re.sub(r"^\S+\.toml: ", "", text)


def classify(trial, obs):
    """(outcome, what happened) of a trial's observation."""
    if obs.timed_out:
        return "hang", f"no result after {obs.seconds:.0f} s" + _tail(obs)
    if obs.signal is not None:
        return "crash", f"died by {signal.Signals(obs.signal).name}" + _tail(obs)
    if "Traceback (most recent call last)" in obs.stderr:
        lines = [line for line in obs.stderr.splitlines() if line.strip()]
        return "raw traceback", " | ".join(lines[-3:])
    if obs.refused:
        if obs.via == "api":
            text = f"{obs.exc_type}: {obs.message}"
            if not obs.clear_type:
                return "raw traceback", text
            why = unclear(obs.message)
        else:
            ours, other = cli_message(obs.stderr)
            text = " | ".join(ours) or (" | ".join(other[-3:]) if other else "(no stderr)")
            why = None if len(ours) == 1 else (f"{len(ours)} resim lines on stderr" if ours else
                                                "no resim message on stderr")
            why = why or unclear(_strip_prefix(ours[0]), ours[0])
        if obs.problems:
            return "silently wrong", "; ".join(obs.problems) + f" [refused: {text}]"
        if why:
            return "raw traceback", f"{why}: {text}"
        return ("fine" if trial.expect == "refuse" else "clear error"), text
    if obs.problems:
        return "silently wrong", "; ".join(obs.problems)
    if trial.expect == "refuse":
        return "silently wrong", "accepted, a refusal was expected" + (
            f" ({trial.summary})" if trial.summary else "")
    return "fine", "ok" + (f" ({'; '.join(obs.notes)})" if obs.notes else "")


def _tail(obs):
    lines = [line for line in (obs.stderr or obs.message).splitlines() if line.strip()]
    return (": " + " | ".join(lines[-2:])) if lines else ""


# =============================================================================================
# Processes
# =============================================================================================

def resim_command():
    script = Path(sys.executable).with_name("resim")
    return [str(script)] if script.exists() else [sys.executable, "-m", "resim.cli"]


def _limits(fsize=None):
    def apply():
        for number in (signal.SIGINT, signal.SIGTERM):   # as from a terminal, whatever ours are
            signal.signal(number, signal.SIG_DFL)
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    return apply


class Child:
    """A child process in its own session, stdout and stderr into files of the trial."""

    def __init__(self, argv, cwd, tag="cli", fsize=None):
        self.argv, self.cwd, self.tag = argv, Path(cwd), tag
        self.out_path, self.err_path = self.cwd / f"{tag}.stdout", self.cwd / f"{tag}.stderr"
        self.start = time.perf_counter()
        with open(self.out_path, "wb") as out, open(self.err_path, "wb") as err:
            self.proc = subprocess.Popen(argv, cwd=cwd, stdout=out, stderr=err,
                                         stdin=subprocess.DEVNULL, start_new_session=True,
                                         preexec_fn=_limits(fsize))

    @property
    def pid(self):
        return self.proc.pid

    def wait(self, timeout=CLI_TIMEOUT):
        """Observation of the finished child (killed after ``timeout``)."""
        obs = Observation(via="cli")
        try:
            self.proc.wait(timeout=max(0.0, timeout - (time.perf_counter() - self.start)))
        except subprocess.TimeoutExpired:
            self.kill()
            obs.timed_out = True
        obs.seconds = time.perf_counter() - self.start
        obs.returncode = self.proc.returncode
        obs.stderr = self.err_path.read_text(errors="replace")
        if not obs.timed_out and obs.returncode is not None and obs.returncode < 0:
            obs.signal = -obs.returncode
        obs.refused = not obs.timed_out and obs.returncode not in (0, None) and obs.signal is None
        obs.reproduce = f"cd {self.cwd} && {' '.join(_quote(a) for a in self.argv)}"
        if obs.returncode == 0:
            obs.notes += [line[:160] for line in cli_message(obs.stderr)[1] if "Warning" in line][:2]
        return obs

    def kill(self):
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()


def _quote(arg):
    return arg if re.fullmatch(r"[\w./=:+-]+", arg) else "'" + arg.replace("'", "'\\''") + "'"


def resim_run(directory, scene="scene.toml", output="out.nc", *extra, tag="cli", fsize=None,
              timeout=CLI_TIMEOUT, start_only=False):
    """``resim run scene -o output --quiet [extra]`` in ``directory``: its Observation (or the
    running Child with ``start_only``)."""
    argv = resim_command() + ["run", str(scene)] + (["-o", str(output)] if output else []) + \
        ["--quiet", *extra]
    child = Child(argv, directory, tag, fsize)
    return child if start_only else child.wait(timeout)


def wait_for_records(path, changes, timeout=60.0, child=None):
    """Wait until the file at ``path`` has grown ``changes`` times (a record each, after the
    static arrays); True if it did (without opening the file)."""
    sizes, deadline = [], time.perf_counter() + timeout
    while time.perf_counter() < deadline:
        if child is not None and child.proc.poll() is not None:
            return False
        try:
            size = os.stat(path).st_size
        except FileNotFoundError:
            size = None
        if size is not None and (not sizes or size != sizes[-1]):
            sizes.append(size)
            if len(sizes) > changes:
                return True
        time.sleep(0.05)
    return False


# =============================================================================================
# The in-process worker (scene and API trials)
# =============================================================================================

class Worker:
    """A ``--worker`` subprocess that runs in-process trials one by one; restarted after it
    dies or hangs."""

    def __init__(self, workdir):
        self.workdir, self.proc = Path(workdir), None
        self.log = self.workdir / "worker.stderr"

    def _start(self):
        self.workdir.mkdir(parents=True, exist_ok=True)
        self._err = open(self.log, "ab")
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--worker"],
                                     cwd=self.workdir, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=self._err, start_new_session=True,
                                     preexec_fn=_limits(), text=True, bufsize=1)

    def request(self, payload, timeout):
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        start = time.perf_counter()
        err_offset = self.log.stat().st_size if self.log.exists() else 0
        self.proc.stdin.write(json.dumps(payload) + "\n")
        self.proc.stdin.flush()
        deadline = start + timeout
        while True:
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                self.stop()
                return {"timeout": True, "seconds": time.perf_counter() - start,
                        "stderr": self._stderr_since(err_offset)}
            ready, _, _ = select.select([self.proc.stdout], [], [], remaining)
            if not ready:
                continue
            line = self.proc.stdout.readline()
            if not line:
                code = self.proc.wait()
                self.proc = None
                return {"died": code, "seconds": time.perf_counter() - start,
                        "stderr": self._stderr_since(err_offset)}
            if line.startswith(RESULT_PREFIX):
                return json.loads(line[len(RESULT_PREFIX):])

    def _stderr_since(self, offset):
        try:
            with open(self.log, "rb") as f:
                f.seek(offset)
                return f.read().decode(errors="replace")[-3000:]
        except OSError:
            return ""

    def stop(self):
        if self.proc is not None and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()
        self.proc = None


def worker_observation(result, reproduce):
    obs = Observation(via="api", reproduce=reproduce, seconds=result.get("seconds", 0.0))
    if result.get("timeout"):
        obs.timed_out, obs.message = True, result.get("stderr", "")
    elif "died" in result:
        code = result["died"]
        if code is not None and code < 0:
            obs.signal = -code
        else:
            obs.refused, obs.clear_type = True, False
            obs.exc_type, obs.message = "worker exit", f"worker exited with {code}"
        obs.message += " " + result.get("stderr", "")[-500:]
    elif result["ok"]:
        obs.problems, obs.notes = result.get("problems", []), result.get("notes", [])
    else:
        obs.refused, obs.clear_type = True, result["clear_type"]
        obs.exc_type, obs.message = result["exc_type"], result["message"]
        obs.notes.append(result.get("where", ""))
    return obs


def worker_main():
    """Loop of ``--worker``: one JSON request per stdin line, one result line per request on
    the real stdout (anything the trials print goes to stderr)."""
    results = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    import resim

    clear = (ValueError, FileNotFoundError, resim.OutputError, resim.RestartError,
             resim.SimulationError, resim.RunInterrupted)
    library = (np.linalg.LinAlgError, UnicodeError, json.JSONDecodeError)
    registry = {trial.name: trial for trial in api_trials()}
    for line in sys.stdin:
        request = json.loads(line)
        start = time.perf_counter()
        try:
            if request["op"] == "scene":
                problems, notes = worker_scene(request)
            else:
                trial = registry[request["name"]]
                problems, notes = API_FUNCTIONS[trial.name](Path(request["dir"]), request)
            result = {"ok": True, "problems": problems, "notes": notes}
        except BaseException as error:        # noqa: B902 - classifying is the point
            frames = traceback.extract_tb(error.__traceback__)
            where = f"{Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else ""
            # a TypeError resim raises itself about an argument's type is the Python
            # convention, not a leak: clear if raised in resim's own code (its message is
            # still judged by unclear())
            own_type_error = isinstance(error, TypeError) and bool(frames) and \
                f"{os.sep}resim{os.sep}" in frames[-1].filename and \
                "site-packages" not in frames[-1].filename
            result = {"ok": False, "exc_type": f"{type(error).__module__}.{type(error).__qualname__}",
                      "clear_type": (isinstance(error, clear) or own_type_error)
                      and not isinstance(error, library),
                      "message": str(error)[:2000], "where": f"raised at {where}"}
        result["seconds"] = time.perf_counter() - start
        results.write(RESULT_PREFIX + json.dumps(result) + "\n")
        results.flush()


def worker_scene(request):
    import resim

    dataset = resim.run(resim.load_case(request["scene"]), output=request["output"])
    dataset.close()
    return check_run_file(request["output"], json.loads(request["doc"])), []


# =============================================================================================
# Area "scene": every key of the quarter five-spot and of the effect sections, mutated
# =============================================================================================

WRONG_UNIT = {"bar": "10 m", "default": "300 bar"}
QTY_MUTATIONS = ("neg", "zero", "nan", "inf", "huge", "wrong_unit", "string", "list", "bool",
                 "missing", "misspelt")
EFFECT_MUTATIONS = ("neg", "zero", "nan", "wrong_unit", "string", "missing", "misspelt")
CHOICE_MUTATIONS = ("bad", "upper", "number", "empty", "missing", "misspelt")
VECTOR_MUTATIONS = ("neg", "nan", "huge", "wrong_unit", "short", "long", "string", "missing")
TEXT_MUTATIONS = ("empty", "number", "list", "missing")
BOOL_MUTATIONS = ("string", "number", "list", "missing")
INT_MUTATIONS = ("neg", "float", "string", "huge", "bool", "missing")

# (base, key, kind, expectations that differ from the defaults of the kind)
Q, M = "q5", "model:"
SCENE_KEYS = [
    (Q, "description", "text", {"missing": "ok", "empty": "ok"}),
    (Q, "model", "text", {}),
    (Q, "effects", "effects", {}),
    (Q, "relperm.model", "choice", {}),
    (Q, "relperm.swc", "qty", {"zero": "ok", "huge": "refuse"}),
    (Q, "relperm.sor", "qty", {"zero": "ok", "huge": "refuse"}),
    (Q, "relperm.nw", "qty", {"zero": "any", "huge": "any"}),
    (Q, "relperm.no", "qty", {"zero": "any", "huge": "any"}),
    (Q, "relperm.krw_max", "qty", {"zero": "any", "huge": "any", "missing": "ok"}),
    (Q, "relperm.kro_max", "qty", {"zero": "any", "huge": "any", "missing": "ok"}),
    (Q, "fluid.water.viscosity", "qty", {}),
    (Q, "fluid.oil.viscosity", "qty", {}),
    (Q, "wells[0].name", "text", {"empty": "any"}),
    (Q, "wells[0].type", "choice", {}),
    (Q, "wells[0].position", "vector", {}),
    (Q, "wells[0].rate", "qty", {}),
    (Q, "wells[0].bhp_limit", "qty", {"missing": "ok"}),
    (Q, "wells[0].radius", "qty", {"missing": "ok", "huge": "refuse"}),
    (Q, "wells[0].skin", "qty", {"neg": "any", "zero": "ok", "missing": "ok"}),
    (Q, "wells[1].name", "text", {"empty": "any"}),
    (Q, "wells[1].type", "choice", {}),
    (Q, "wells[1].position", "vector", {}),
    (Q, "wells[1].bhp", "qty", {}),
    (Q, "wells[1].allow_crossflow", "bool", {"missing": "ok"}),
    (Q, "schedule.end_pvi", "qty", {"huge": None}),
    (Q, "schedule.report_every_pvi", "qty", {"huge": "refuse"}),
    (Q, "particles.spacing", "qty", {"huge": "refuse"}),
    (Q, "particles.layout", "choice", {"missing": "ok"}),
    (Q, "particles.jitter", "qty", {"zero": "ok", "missing": "ok", "huge": "refuse"}),
    (Q, "particles.seed", "int", {"missing": "ok", "huge": "any"}),
    (Q, "particles.smoothing", "qty", {"missing": "ok", "huge": "any"}),
    (Q, "numerics.scheme", "choice", {"missing": "ok"}),
    (Q, "numerics.cfl", "qty", {"missing": "ok", "huge": "refuse"}),
    (Q, "numerics.saturation_change", "qty", {"missing": "ok", "huge": "refuse"}),
    (Q, "numerics.linear_solver", "choice", {"missing": "ok"}),
    (Q, "numerics.min_step", "qty", {"missing": "ok", "huge": "any"}),
    (Q, "numerics.pressure_interval", "qty", {"missing": "ok", "huge": "ok"}),
    (Q, "numerics.max_step", "qty", {"missing": "ok", "huge": "ok"}),
    (Q, "initial.water_saturation", "qty", {"missing": "ok", "huge": "refuse"}),
    (Q, "initial.pressure", "qty", {"missing": "ok", "huge": "any"}),
    (Q, M + "description", "text", {"missing": "ok", "empty": "ok"}),
    (Q, M + "geometry.lower", "vector", {"neg": "any", "short": "refuse"}),
    (Q, M + "geometry.upper", "vector", {"huge": "any"}),
    (Q, M + "geometry.thickness", "qty", {"huge": "any", "missing": "ok"}),
    (Q, M + "rock.porosity", "qty", {"huge": "refuse"}),
    (Q, M + "rock.permeability.type", "choice", {}),
    (Q, M + "rock.permeability.value", "qty", {"huge": "any"}),
    # effect sections and keys of the other shipped cases
    ("grav", "gravity.water_density", "effect", {"zero": "any"}),
    ("grav", "gravity.oil_density", "effect", {"zero": "any"}),
    ("grav", "gravity.acceleration", "effect", {"missing": "ok", "zero": "any"}),
    ("grav", "initial.zones[0].water_saturation", "effect", {}),
    ("grav", "initial.zones[0].lower", "vector", {"neg": "any", "huge": "any"}),
    ("xsec", "capillarity.model", "choice", {}),
    ("xsec", "capillarity.entry_pressure", "effect", {"zero": "any"}),
    ("xsec", "capillarity.pore_size_index", "effect", {}),
    ("xsec", "capillarity.max_pressure", "effect", {"missing": "ok"}),
    ("xsec", "gravity.water_density", "effect", {"zero": "any"}),
    ("comp", "compressibility.rock", "effect", {"zero": "ok", "neg": "any"}),
    ("comp", "compressibility.water", "effect", {"zero": "ok", "neg": "any"}),
    ("comp", "compressibility.oil", "effect", {"zero": "ok", "neg": "any"}),
    ("comp", "numerics.pressure_interval", "effect", {}),
    ("comp", "wells[0].bhp_limit", "effect", {"missing": "any"}),
    ("stress", "pressure_dependence.permeability_coefficient", "effect",
     {"zero": "any", "neg": "any", "missing": "any"}),
    ("stress", "pressure_dependence.reference_pressure", "effect", {}),
    ("stress", "pressure_dependence.method", "choice", {"missing": "ok"}),
    ("bl", "boundary[0].face", "choice", {}),
    ("bl", "boundary[0].rate", "effect", {}),
    ("bl", "boundary[1].pressure", "effect", {}),
    ("theis", "mode", "choice", {"missing": "any"}),
    ("theis", "schedule.end", "effect", {}),
    ("theis", "schedule.report_every", "effect", {}),
    ("het", M + "rock.permeability.sigma_log", "effect", {"zero": "ok", "missing": "any"}),
    ("het", M + "rock.permeability.correlation_length", "effect", {}),
    ("het", M + "rock.permeability.seed", "int", {"missing": "any", "huge": "any"}),
    ("aniso", M + "rock.permeability.k_min", "effect", {}),
    ("aniso", M + "rock.permeability.angle", "effect", {"neg": "ok", "zero": "ok", "wrong_unit": "refuse"}),
    ("incl", M + "rock.permeability.radius", "effect", {}),
    ("incl", M + "rock.permeability.centre", "vector", {}),
]
SECTIONS = [
    # (base, table, expected with an unknown key, expected empty)
    (Q, "", "refuse", None), (Q, "relperm", "refuse", "refuse"),
    (Q, "fluid", "refuse", "refuse"), (Q, "fluid.water", "refuse", "refuse"),
    (Q, "wells[0]", "refuse", "refuse"), (Q, "schedule", "refuse", "refuse"),
    (Q, "particles", "refuse", "refuse"), (Q, "numerics", "refuse", "ok"),
    (Q, "initial", "refuse", "ok"), (Q, M + "geometry", "refuse", "refuse"),
    (Q, M + "rock", "refuse", "refuse"), (Q, M + "rock.permeability", "refuse", "refuse"),
    ("grav", "gravity", "refuse", "refuse"), ("xsec", "capillarity", "refuse", "refuse"),
    ("comp", "compressibility", "refuse", "refuse"),
    ("stress", "pressure_dependence", "refuse", "refuse"),
    ("bl", "boundary[0]", "refuse", "refuse"), ("grav", "initial.zones[0]", "refuse", "refuse"),
]
DEFAULT_EXPECT = {"huge": "any", "ok": "ok"}


def _split_quantity(value):
    """(number, unit or "") of a scene value (a number or "<number> <unit>")."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value), ""
    number, _, unit = str(value).strip().partition(" ")
    return float(number), unit.strip()


def _quantity(number, unit):
    if not unit:
        return number
    return f"{number:g} {unit}" if math.isfinite(number) else f"{number} {unit}"


def _typo(key):
    """A misspelling of ``key``: two middle letters swapped, or one dropped if they are equal."""
    i = max(1, len(key) // 2 - 1)
    if len(key) <= 2:
        return key + key[-1]
    if key[i] == key[i + 1]:
        return key[:i] + key[i + 1:]
    return key[:i] + key[i + 1] + key[i] + key[i + 2:]


def mutate(original, mutation, kind, key):
    """The new value of a mutation (DELETE, a rename, or a value)."""
    if mutation == "missing":
        return DELETE
    if mutation == "misspelt":
        return ("rename", _typo(key))
    if kind in ("qty", "effect"):
        number, unit = _split_quantity(original)
        if mutation == "neg":
            return _quantity(-abs(number) if number else -1.0, unit)
        if mutation == "zero":
            return _quantity(0.0, unit)
        if mutation == "nan":
            return _quantity(float("nan"), unit) if unit else float("nan")
        if mutation == "inf":
            return float("inf")
        if mutation == "huge":
            return _quantity((abs(number) or 1.0) * 1e30, unit)
        if mutation == "wrong_unit":
            return WRONG_UNIT["bar"] if "bar" in unit else WRONG_UNIT["default"]
        if mutation == "string":
            return "abc"
        if mutation == "list":
            return [original, original]
        if mutation == "bool":
            return True
    if kind == "vector":
        first, unit = _split_quantity(original[0])
        rest = list(original[1:])
        return {"neg": [_quantity(-abs(first) - 100.0, unit or "m")] + rest,
                "nan": [f"nan {unit or 'm'}"] + rest,
                "huge": [_quantity(1e30, unit or "m")] + rest,
                "wrong_unit": ["300 bar"] + rest,
                "short": [original[0]],
                "long": list(original) + [original[0]],
                "string": original[0]}[mutation]
    if kind == "choice":
        return {"bad": "no-such-choice", "upper": str(original).upper(), "number": 5,
                "empty": ""}[mutation]
    if kind == "text":
        return {"empty": "", "number": 5, "list": [original, original]}[mutation]
    if kind == "bool":
        return {"string": "yes", "number": 1, "list": [True]}[mutation]
    if kind == "int":
        return {"neg": -1, "float": 1.5, "string": "seven", "huge": 2 ** 63 - 1,
                "bool": True}[mutation]
    if kind == "effects":
        return {"unknown": ["no-such-effect"], "string": "gravity", "no_section": ["gravity"],
                "duplicate": ["gravity", "gravity"], "number": 5}[mutation]
    raise KeyError((kind, mutation))


def _mutations(kind):
    return {"qty": QTY_MUTATIONS, "effect": EFFECT_MUTATIONS, "choice": CHOICE_MUTATIONS,
            "vector": VECTOR_MUTATIONS, "text": TEXT_MUTATIONS, "bool": BOOL_MUTATIONS,
            "int": INT_MUTATIONS,
            "effects": ("unknown", "string", "no_section", "duplicate", "number")}[kind]


def _default_expect(mutation, kind):
    if kind == "effects" and mutation == "duplicate":
        return "any"
    if mutation == "upper":
        return "any"
    return DEFAULT_EXPECT.get(mutation, "refuse")


COMMENTED_DEFAULTS = {"particles.smoothing": 1.2, "numerics.pressure_interval": "30 day",
                      "numerics.max_step": "10 day"}


def scene_trials():
    trials = []
    for base, key, kind, overrides in SCENE_KEYS:
        docs = base_docs(base)
        present = True
        try:
            original = lookup(docs, key)
        except (KeyError, IndexError):
            original, present = COMMENTED_DEFAULTS[key], False
        leaf = _parts(key.removeprefix(M))[-1]
        for k, mutation in enumerate(_mutations(kind)):
            expect = overrides.get(mutation, _default_expect(mutation, kind))
            if expect is None:
                continue
            if mutation == "missing" and not present:
                continue
            edits = [] if present else [(key, original)]
            edits.append((key, mutate(original, mutation, kind, leaf)))
            name = f"scene/{base}.{key.replace(M, 'model.')}.{mutation}"
            trials.append(Trial("scene", name, "worker-scene", expect,
                                {"base": base, "edits": edits}, summary=f"{key} {mutation}"))
    for base, table, unknown_expect, empty_expect in SECTIONS:
        prefix = f"{table}." if table else ""
        trials.append(Trial("scene", f"scene/{base}.{table or 'top'}.unknown_key", "worker-scene",
                            unknown_expect, {"base": base, "edits": [(prefix + "bogus_key", 1.0)]}))
        if empty_expect is not None:
            trials.append(Trial("scene", f"scene/{base}.{table}.empty_table", "worker-scene",
                                empty_expect, {"base": base, "edits": [(table, {})]}))
    # one CLI twin per key (rotating the mutation), to see the command's one-line messages
    by_key = {}
    for trial in trials:
        by_key.setdefault(trial.name.rsplit(".", 1)[0], []).append(trial)
    for k, (key, group) in enumerate(sorted(by_key.items())):
        if k % 3:
            continue
        twin = group[(k // 3) % len(group)]
        trials.append(Trial("scene", twin.name + "@cli", "cli-scene", twin.expect, twin.spec,
                            summary=twin.summary))
    for index in (0, 1, 2, 5):
        trials[index].quick = True
    trials[-1].quick = True
    return trials


def run_worker_scene(trial, ctx):
    scene, docs = write_scene(ctx.trial_dir(trial), trial.spec["base"], trial.spec["edits"],
                              trial.spec.get("files"))
    output = scene.with_name("out.nc")
    result = ctx.worker.request({"op": "scene", "scene": str(scene), "output": str(output),
                                 "doc": json.dumps(docs[0], default=str)}, ctx.worker_timeout)
    return worker_observation(result, f"{ctx.rerun(trial)}   # in-process: resim.run(resim."
                                      f"load_case({str(scene)!r}), output={str(output)!r})")


def run_cli_scene(trial, ctx):
    directory = ctx.trial_dir(trial)
    _, docs = write_scene(directory, trial.spec["base"], trial.spec.get("edits", ()),
                          trial.spec.get("files"))
    obs = resim_run(directory, timeout=ctx.cli_timeout)
    if obs.returncode == 0 and not obs.timed_out:
        obs.problems += check_run_file(directory / "out.nc", docs[0])
    limit = trial.spec.get("max_seconds")
    if limit and obs.refused and obs.seconds > limit:
        obs.notes.append(f"refused only after {obs.seconds:.1f} s")
        obs.problems.append(f"refusal took {obs.seconds:.1f} s (> {limit} s)")
    return obs


# =============================================================================================
# Area "run": scenarios through the CLI
# =============================================================================================

def _npy(array):
    return lambda path: np.save(path, np.asarray(array), allow_pickle=True)


PERM_FILE = [(M + "rock.permeability", {"type": "file", "path": "perm.npy", "unit": "mD"})]
RUN_SCENARIOS = [
    # (name, base, edits, expect, files)
    *[(f"base_{b}", b, [], "ok", None) for b in BASES if b != "q5fine"],
    ("wells_same_place", Q, [("wells[1].position", ["0 m", "0 m"])], "any", None),
    ("wells_same_particle", Q, [("wells[1].position", ["5 m", "5 m"])], "any", None),
    ("well_outside_box", Q, [("wells[0].position", ["-100 m", "0 m"])], "refuse", None),
    ("well_far_outside", Q, [("wells[1].position", ["1e6 m", "1e6 m"])], "refuse", None),
    ("well_on_edge", Q, [("wells[1].position", ["600 m", "300 m"])], "ok", None),
    ("well_3_coordinates", Q, [("wells[0].position", ["0 m", "0 m", "0 m"])], "refuse", None),
    ("radius_larger_than_spacing", Q, [("wells[0].radius", "50 m")], "refuse", None),
    ("radius_equal_re", Q, [("wells[0].radius", "8 m")], "any", None),
    ("skin_minus5", Q, [("wells[0].skin", -5.0)], "any", None),
    ("skin_minus5_producer", Q, [("wells[1].skin", -5.0)], "any", None),
    ("skin_minus3", Q, [("wells[0].skin", -3.0)], "ok", None),
    ("skin_huge", Q, [("wells[1].skin", 1e6)], "any", None),
    ("both_bhp_150bar", Q, [("wells[0].rate", DELETE), ("wells[0].bhp_limit", DELETE),
                            ("wells[0].bhp", "150 bar")], "refuse", None),
    ("both_bhp_200_150", Q, [("wells[0].rate", DELETE), ("wells[0].bhp_limit", DELETE),
                             ("wells[0].bhp", "200 bar")], "ok", None),
    ("injector_bhp_below_producer", Q, [("wells[0].rate", DELETE), ("wells[0].bhp_limit", DELETE),
                                        ("wells[0].bhp", "100 bar")], "refuse", None),
    ("producer_rate_zero", Q, [("wells[1].bhp", DELETE), ("wells[1].rate", "0 m3/day")], "refuse", None),
    ("producer_no_control", Q, [("wells[1].bhp", DELETE)], "refuse", None),
    ("producer_rate_and_bhp", Q, [("wells[1].rate", "100 m3/day")], "refuse", None),
    ("producer_bhp_limit_with_bhp", Q, [("wells[1].bhp_limit", "100 bar")], "refuse", None),
    ("producer_bhp_at_initial", Q, [("initial.pressure", "150 bar")], "ok", None),
    ("producer_bhp_1bar", Q, [("wells[1].bhp", "1 bar")], "ok", None),
    ("rate_only_balanced", Q, [("wells[1].bhp", DELETE), ("wells[1].rate", "200 m3/day"),
                               ("wells[0].bhp_limit", DELETE)], "ok", None),
    ("rate_only_unbalanced", Q, [("wells[1].bhp", DELETE), ("wells[1].rate", "100 m3/day"),
                                 ("wells[0].bhp_limit", DELETE)], "refuse", None),
    ("rate_only_with_limits", Q, [("wells[1].bhp", DELETE), ("wells[1].rate", "200 m3/day"),
                                  ("wells[1].bhp_limit", "100 bar")], "ok", None),
    ("injector_only", Q, [("wells", [base_docs(Q)[0]["wells"][0]])], "refuse", None),
    ("producer_only_bhp", Q, [("wells", [base_docs(Q)[0]["wells"][1]])], "refuse", None),
    ("no_wells", Q, [("wells", DELETE)], "refuse", None),
    ("duplicate_well_names", Q, [("wells[1].name", "I1")], "refuse", None),
    ("crossflow_allowed", Q, [("wells[1].allow_crossflow", True)], "ok", None),
    ("huge_cloud_0.02m", Q, [("particles.spacing", "0.02 m")], "refuse", None),
    ("huge_cloud_0.1m", Q, [("particles.spacing", "0.1 m")], "refuse", None),
    ("max_memory_1MB", Q, [("particles.max_memory", "1 MB")], "refuse", None),
    ("spacing_not_dividing", Q, [("particles.spacing", "7 m")], "refuse", None),
    ("spacing_whole_box", Q, [("particles.spacing", "600 m")], "refuse", None),
    ("spacing_half_box", Q, [("particles.spacing", "300 m")], "any", None),
    ("report_pvi_beyond_end", Q, [("schedule.report_every_pvi", 2.0)], "refuse", None),
    ("report_time_beyond_end", Q, [("schedule.end_pvi", DELETE), ("schedule.report_every_pvi", DELETE),
                                   ("schedule.end", "100 day"), ("schedule.report_every", "180 day")],
     "refuse", None),
    ("end_in_time", Q, [("schedule.end_pvi", DELETE), ("schedule.report_every_pvi", DELETE),
                        ("schedule.end", "3600 day"), ("schedule.report_every", "180 day")], "ok", None),
    ("end_and_end_pvi", Q, [("schedule.end", "3600 day")], "refuse", None),
    ("end_pvi_report_time", Q, [("schedule.report_every_pvi", DELETE),
                                ("schedule.report_every", "180 day")], "any", None),
    ("end_pvi_without_injector", "comp", [("schedule.end", DELETE), ("schedule.report_every", DELETE),
                                          ("schedule.end_pvi", 0.5), ("schedule.report_every_pvi", 0.1)],
     "refuse", None),
    ("compressible_no_bhp_limit", "comp", [("wells[0].bhp_limit", DELETE)], "any", None),
    ("compressible_overproduced", "comp", [("wells[0].bhp_limit", DELETE),
                                           ("wells[0].rate", "3000 m3/day")], "any", None),
    ("npy_perm_ok", Q, PERM_FILE, "ok", {"perm.npy": _npy(np.full((15, 15), 300.0))}),
    ("npy_perm_other_grid", Q, PERM_FILE, "ok", {"perm.npy": _npy(np.full((7, 9), 300.0))}),
    ("npy_perm_1x1", Q, PERM_FILE, "any", {"perm.npy": _npy(np.full((1, 1), 300.0))}),
    ("npy_perm_int", Q, PERM_FILE, "ok", {"perm.npy": _npy(np.full((15, 15), 300))}),
    ("npy_perm_nan", Q, PERM_FILE, "refuse", {"perm.npy": _npy(np.where(np.eye(15) > 0, np.nan, 300.0))}),
    ("npy_perm_inf", Q, PERM_FILE, "refuse", {"perm.npy": _npy(np.where(np.eye(15) > 0, np.inf, 300.0))}),
    ("npy_perm_negative", Q, PERM_FILE, "refuse", {"perm.npy": _npy(np.full((15, 15), -300.0))}),
    ("npy_perm_zero", Q, PERM_FILE, "refuse", {"perm.npy": _npy(np.zeros((15, 15)))}),
    ("npy_perm_3d", Q, PERM_FILE, "refuse", {"perm.npy": _npy(np.full((15, 15, 2), 300.0))}),
    ("npy_perm_1d", Q, PERM_FILE, "refuse", {"perm.npy": _npy(np.full(15, 300.0))}),
    ("npy_perm_empty", Q, PERM_FILE, "refuse", {"perm.npy": _npy(np.zeros((0, 0)))}),
    ("npy_perm_missing", Q, PERM_FILE, "refuse", None),
    ("npy_perm_text", Q, PERM_FILE, "refuse", {"perm.npy": "300 300 300\n"}),
    ("npy_perm_object", Q, PERM_FILE, "refuse",
     {"perm.npy": _npy(np.array([[{"k": 1}, None]], dtype=object))}),
    ("npy_perm_bool", Q, PERM_FILE, "refuse", {"perm.npy": _npy(np.ones((15, 15), bool))}),
    ("npy_perm_complex", Q, PERM_FILE, "refuse", {"perm.npy": _npy(np.full((15, 15), 300 + 1j))}),
    ("npy_perm_directory", Q, PERM_FILE, "refuse", {"perm.npy": lambda p: p.mkdir()}),
    ("npy_perm_not_npy", Q, [(M + "rock.permeability", {"type": "file", "path": "perm.txt"})],
     "refuse", {"perm.txt": "300\n"}),
    ("npy_porosity_above_1", Q, [(M + "rock.porosity", {"type": "file", "path": "phi.npy"})],
     "refuse", {"phi.npy": _npy(np.full((15, 15), 1.5))}),
    ("npy_porosity_ok", Q, [(M + "rock.porosity", {"type": "file", "path": "phi.npy"})],
     "ok", {"phi.npy": _npy(np.full((15, 15), 0.2))}),
    ("scene_empty_file", Q, [], "refuse", {"scene.toml": ""}),
    ("scene_not_toml", Q, [], "refuse", {"scene.toml": "this is [not toml\n"}),
    ("scene_binary", Q, [], "refuse", {"scene.toml": b"\xff\xfe\x00garbage\x80"}),
    ("scene_missing", Q, [], "refuse", {"scene.toml": lambda p: p.unlink()}),
    ("scene_is_directory", Q, [], "refuse", {"scene.toml": lambda p: (p.unlink(), p.mkdir())}),
    ("model_is_the_scene", Q, [("model", "scene.toml")], "refuse", None),
    ("model_is_directory", Q, [("model", ".")], "refuse", None),
    ("model_missing", Q, [("model", "no_such_model.toml")], "refuse", None),
    ("model_binary", Q, [], "refuse", {"model.toml": b"\xff\xfe\x00\x80"}),
    ("scheme_consistent", Q, [("numerics.scheme", "consistent")], "ok", None),
    ("scheme_scalar", Q, [("numerics.scheme", "scalar")], "ok", None),
    ("scheme_split", Q, [("numerics.scheme", "split")], "ok", None),
    ("scheme_tensor", Q, [("numerics.scheme", "tensor")], "ok", None),
    ("scheme_monotone", Q, [("numerics.scheme", "monotone")], "refuse", None),
    ("scheme_consistent_aniso", "aniso", [("numerics.scheme", "consistent")], "ok", None),
    *[(f"solver_{s}", Q, [("numerics.linear_solver", s)], "ok", None)
      for s in ("direct", "gmres-amg", "bicgstab-amg", "gmres-ilu", "bicgstab-ilu")],
    ("transport_explicit", Q, [("numerics.transport", "explicit")], "ok", None),
    ("jitter_0.3", Q, [("particles.jitter", 0.3)], "ok", None),
    ("jitter_0.5", Q, [("particles.jitter", 0.5)], "refuse", None),
    ("layout_vertex", Q, [("particles.layout", "vertex")], "ok", None),
    ("pressure_interval_30d", Q, [("numerics.pressure_interval", "30 day")], "ok", None),
    ("max_step_10d", Q, [("numerics.max_step", "10 day")], "ok", None),
    ("max_step_below_min_step", Q, [("numerics.max_step", "1e-9 day")], "refuse", None),
    ("min_step_huge", Q, [("numerics.min_step", "1e6 day")], "any", None),
    ("model_3d", Q, [(M + "geometry.lower", ["0 m", "0 m", "0 m"]),
                     (M + "geometry.upper", ["600 m", "600 m", "80 m"]),
                     (M + "geometry.thickness", DELETE),
                     ("wells[0].position", ["0 m", "0 m", "40 m"]),
                     ("wells[1].position", ["600 m", "600 m", "40 m"])], "ok", None),
    ("model_3d_with_2d_wells", Q, [(M + "geometry.lower", ["0 m", "0 m", "0 m"]),
                                   (M + "geometry.upper", ["600 m", "600 m", "80 m"]),
                                   (M + "geometry.thickness", DELETE)], "refuse", None),
    ("model_1d", Q, [(M + "geometry.lower", ["0 m"]), (M + "geometry.upper", ["600 m"]),
                     ("wells[0].position", ["0 m"]), ("wells[1].position", ["600 m"])], "any", None),
    ("model_upper_below_lower", Q, [(M + "geometry.upper", ["-600 m", "600 m"])], "refuse", None),
    ("model_flat_box", Q, [(M + "geometry.upper", ["600 m", "0 m"])], "refuse", None),
    ("zone_outside_box", "grav", [("initial.zones[0].lower", ["100 m", "100 m"]),
                                  ("initial.zones[0].upper", ["200 m", "200 m"])], "any", None),
    ("zone_inverted", "grav", [("initial.zones[0].lower", ["40 m", "20 m"]),
                               ("initial.zones[0].upper", ["0 m", "10 m"])], "refuse", None),
    ("face_zmin_in_2d", "bl", [("boundary[0].face", "zmin")], "refuse", None),
    ("face_twice", "bl", [("boundary[1].face", "xmin")], "refuse", None),
    ("face_rate_only", "bl", [("boundary", [base_docs("bl")[0]["boundary"][0]])], "refuse", None),
    ("face_pressure_with_rate_key", "bl", [("boundary[1].rate", "60 m3/day")], "refuse", None),
    ("section_without_effect", Q, [("gravity", {"water_density": "1000 kg/m3",
                                                "oil_density": "800 kg/m3"})], "refuse", None),
    ("effect_without_section", Q, [("effects", ["gravity"])], "refuse", None),
    ("unknown_effect", Q, [("effects", ["magnetism"])], "refuse", None),
    ("gravity_on_q5", Q, [("effects", ["gravity"]), ("gravity", {"water_density": "1000 kg/m3",
                                                                "oil_density": "800 kg/m3"})],
     "any", None),
    ("density_in_fluid", Q, [("fluid.water.density", "1000 kg/m3")], "refuse", None),
    ("stress_newton", "stress", [("pressure_dependence.method", "newton")], "ok", None),
    ("relperm_table", Q, [("relperm", {"model": "table", "sw": [0.1, 0.5, 0.9],
                                       "krw": [0.0, 0.3, 1.0], "kro": [1.0, 0.2, 0.0]})], "ok", None),
    ("relperm_table_unsorted", Q, [("relperm", {"model": "table", "sw": [0.5, 0.1, 0.9],
                                                "krw": [0.3, 0.0, 1.0], "kro": [0.2, 1.0, 0.0]})],
     "refuse", None),
    ("relperm_table_nan", Q, [("relperm", {"model": "table", "sw": [0.1, 0.5, 0.9],
                                           "krw": [0.0, float("nan"), 1.0], "kro": [1.0, 0.2, 0.0]})],
     "refuse", None),
    ("relperm_swc_plus_sor_1", Q, [("relperm.swc", 0.5), ("relperm.sor", 0.5),
                                   ("initial.water_saturation", 0.5)], "refuse", None),
    ("initial_sw_at_1_minus_sor", Q, [("initial.water_saturation", 0.9)], "ok", None),
    ("pressure_mode_q5", Q, [("mode", "pressure")], "any", None),
    ("capillarity_table", "xsec", [("capillarity", {"model": "table", "sw": [0.15, 0.5, 0.8],
                                                    "pc": ["1 bar", "0.2 bar", "0 bar"]})],
     "ok", None),
    ("capillarity_vg", "xsec", [("capillarity", {"model": "van-genuchten", "alpha": "1 1/bar",
                                                 "n": 2.0})], "any", None),
]


def run_trials():
    trials = [Trial("run", f"run/{name}", "cli-scene", expect,
                    {"base": base, "edits": edits, "files": files,
                     **({"max_seconds": 20} if name.startswith("huge_cloud") else {})},
                    quick=name in ("base_q5", "well_outside_box", "huge_cloud_0.02m"))
              for name, base, edits, expect, files in RUN_SCENARIOS]
    return trials


# =============================================================================================
# Area "restart"
# =============================================================================================

def _prepare_finished(directory, ctx, base="q5", edits=()):
    """A finished run of ``base`` (with edits) as directory/out.nc; its scene written there."""
    write_scene(directory, base, edits)
    obs = resim_run(directory, tag="prepare", timeout=ctx.cli_timeout)
    if obs.returncode != 0:
        raise RuntimeError(f"preparing a finished run failed: {obs.stderr[-500:]}")


def _h5_edit(path, action):
    import h5py

    with h5py.File(path, "r+") as f:
        action(f)


def _zero_last(f, names=("pressure", "water_saturation")):
    for name in names:
        f[name][-1, ...] = 0


def _zero_all_last(f):
    for name, dataset in f.items():
        if dataset.shape and dataset.shape[0] == f["time"].shape[0] and name != "well":
            dataset[-1, ...] = 0


def _set_time_nan(f):
    f["time"][-1] = np.nan


def _drop_fingerprint(f):
    del f.attrs["run_fingerprint"]


def _status_running(f):
    f.attrs["run_status"] = "running"


def _foreign_netcdf(path):
    import xarray as xr

    xr.Dataset({"pressure": (("time", "particle"), np.ones((3, 225)))},
               coords={"time": [0.0, 1.0, 2.0]}).to_netcdf(path, engine="h5netcdf")


def _truncate(fraction):
    def action(path):
        size = path.stat().st_size
        with open(path, "r+b") as f:
            f.truncate(int(size * fraction) if fraction < 1 else int(fraction))
    return action


RESTART_REFUSALS = [
    # (name, how the output is prepared: None = no file, "file:<action>", "h5:<action>",
    #  "other:<edits>" = a finished run of another case), expect
    ("missing_file", None, "refuse"),
    ("text_file", ("file", lambda p: p.write_text("not a netcdf file\n")), "refuse"),
    ("empty_file", ("file", lambda p: p.write_bytes(b"")), "refuse"),
    ("truncated_half", ("finished", _truncate(0.5)), "refuse"),
    ("truncated_to_header", ("finished", _truncate(2048)), "refuse"),
    ("foreign_netcdf", ("file", _foreign_netcdf), "refuse"),
    ("no_fingerprint", ("h5", _drop_fingerprint), "refuse"),
    ("zero_filled_last_record", ("h5", _zero_last), "refuse"),
    ("zero_filled_last_record_all", ("h5", _zero_all_last), "refuse"),
    ("nan_last_time", ("h5", _set_time_nan), "any"),
    ("other_case_viscosity", ("other", [("fluid.oil.viscosity", "3 cP")]), "refuse"),
    ("other_case_spacing", ("other", [("particles.spacing", "30 m")]), "refuse"),
    ("other_case_porosity", ("other", [(M + "rock.porosity", 0.25)]), "refuse"),
    ("other_case_three_wells", ("other", [("wells", base_docs(Q)[0]["wells"] +
                                           [dict(base_docs(Q)[0]["wells"][1], name="P2",
                                                 position=["600 m", "0 m"])])]), "refuse"),
    ("other_case_gravity", ("other", [("effects", ["gravity"]),
                                      ("gravity", {"water_density": "1000 kg/m3",
                                                   "oil_density": "800 kg/m3"})]), "refuse"),
]


def restart_trials():
    trials = [Trial("restart", f"restart/{name}", "restart-refusal", expect,
                    {"prepare": prepare}, quick=name in ("missing_file", "text_file"))
              for name, prepare, expect in RESTART_REFUSALS]
    trials += [
        Trial("restart", "restart/finished_run_unchanged", "restart-finished", "ok", {}),
        Trial("restart", "restart/finished_run_twice", "restart-finished", "ok", {"times": 2}),
        Trial("restart", "restart/finished_run_extended", "restart-extended", "ok", {}),
        Trial("restart", "restart/status_running_continues", "restart-running", "ok", {}),
        Trial("restart", "restart/pressure_only_scene", "restart-pressure-only", "refuse", {}),
        Trial("restart", "restart/output_is_directory", "restart-directory", "refuse", {}),
        Trial("restart", "restart/foreign_lock_sidecar", "restart-foreign-lock", "refuse", {}),
        Trial("restart", "restart/moved_file", "restart-moved", "ok", {}),
    ]
    for sig in ("SIGINT", "SIGTERM", "SIGKILL"):
        trials.append(Trial("restart", f"restart/{sig.lower()}_mid_run_then_restart",
                            "restart-signal", "ok", {"signal": sig, "records": 3}))
    trials += [
        Trial("restart", "restart/sigint_twice", "restart-signal", "ok",
              {"signal": "SIGINT", "records": 3, "twice": True}),
        Trial("restart", "restart/sigint_two_stops", "restart-signal", "ok",
              {"signal": "SIGINT", "records": 3, "stops": 2}),
        Trial("restart", "restart/sigint_at_start", "restart-signal", "ok",
              {"signal": "SIGINT", "delay": 0.8}),
        Trial("restart", "restart/sigterm_at_start", "restart-signal", "ok",
              {"signal": "SIGTERM", "delay": 0.8}),
        Trial("restart", "restart/sigterm_after_first_record", "restart-signal", "ok",
              {"signal": "SIGTERM", "records": 1}),
    ]
    return trials


def _prepare_output(directory, prepare, ctx):
    output = directory / "out.nc"
    if prepare is None:
        write_scene(directory, Q)
        return output
    kind, how = prepare
    if kind == "file":
        write_scene(directory, Q)
        how(output)
    elif kind in ("finished", "h5"):
        _prepare_finished(directory, ctx)
        if kind == "finished":
            how(output)
        else:
            _h5_edit(output, how)
    elif kind == "other":
        _prepare_finished(directory, ctx, Q, how)
        write_scene(directory, Q)         # the restart is asked for the unedited case
    return output


def run_restart_refusal(trial, ctx):
    directory = ctx.trial_dir(trial)
    output = _prepare_output(directory, trial.spec["prepare"], ctx)
    before = sha256(output) if output.exists() else None
    obs = resim_run(directory, "scene.toml", "out.nc", "--restart", timeout=ctx.cli_timeout)
    after = sha256(output) if output.exists() else None
    if before != after and (obs.refused or trial.expect == "refuse"):
        obs.problems.append("the output file changed" + (" by a refused restart" if obs.refused
                                                         else ""))
    if obs.returncode == 0 and not obs.timed_out:
        obs.problems += check_run_file(output)
    return obs


def run_restart_finished(trial, ctx):
    directory = ctx.trial_dir(trial)
    _prepare_finished(directory, ctx)
    output = directory / "out.nc"
    before = sha256(output)
    for k in range(trial.spec.get("times", 1)):
        obs = resim_run(directory, "scene.toml", "out.nc", "--restart", tag=f"restart{k}",
                        timeout=ctx.cli_timeout)
        if obs.returncode != 0:
            return obs
        if "nothing to continue" not in _stdout(directory, f"restart{k}"):
            obs.notes.append("no 'nothing to continue' line")
    if sha256(output) != before:
        obs.problems.append("restart of a finished run changed the file (sha256 differs)")
    return obs


def run_restart_extended(trial, ctx):
    directory = ctx.trial_dir(trial)
    _prepare_finished(directory, ctx)
    write_scene(directory, Q, [("schedule.end_pvi", 1.3)])
    obs = resim_run(directory, "scene.toml", "out.nc", "--restart", timeout=ctx.cli_timeout)
    if obs.returncode == 0:
        _, docs = write_scene(directory, Q, [("schedule.end_pvi", 1.3)])
        obs.problems += check_run_file(directory / "out.nc", docs[0])
    return obs


def run_restart_running(trial, ctx):
    """A finished run marked 'running' (as after kill -9 at the very end) continues."""
    directory = ctx.trial_dir(trial)
    _prepare_finished(directory, ctx)
    _h5_edit(directory / "out.nc", _status_running)
    obs = resim_run(directory, "scene.toml", "out.nc", "--restart", timeout=ctx.cli_timeout)
    if obs.returncode == 0:
        obs.problems += check_run_file(directory / "out.nc")
    return obs


def run_restart_pressure_only(trial, ctx):
    directory = ctx.trial_dir(trial)
    write_scene(directory, "theis")
    first = resim_run(directory, tag="prepare", timeout=ctx.cli_timeout)
    if first.returncode != 0:
        return first
    before = sha256(directory / "out.nc")
    obs = resim_run(directory, "scene.toml", "out.nc", "--restart", timeout=ctx.cli_timeout)
    if sha256(directory / "out.nc") != before:
        obs.problems.append("the output file changed")
    return obs


def run_restart_directory(trial, ctx):
    directory = ctx.trial_dir(trial)
    write_scene(directory, Q)
    (directory / "out.nc").mkdir()
    return resim_run(directory, "scene.toml", "out.nc", "--restart", timeout=ctx.cli_timeout)


def run_restart_foreign_lock(trial, ctx):
    directory = ctx.trial_dir(trial)
    _prepare_finished(directory, ctx)
    _h5_edit(directory / "out.nc", _status_running)
    lock = directory / "out.nc.lock"
    lock.write_text("my notes, not a lock\n")
    before = (sha256(lock), sha256(directory / "out.nc"))
    obs = resim_run(directory, "scene.toml", "out.nc", "--restart", timeout=ctx.cli_timeout)
    if (sha256(lock), sha256(directory / "out.nc")) != before:
        obs.problems.append("the foreign .lock file or the output changed")
    return obs


def run_restart_moved(trial, ctx):
    """Interrupt a run, move its file to another directory, continue it there."""
    directory = ctx.trial_dir(trial)
    write_scene(directory, "q5fine")
    child = resim_run(directory, start_only=True, tag="first")
    wait_for_records(directory / "out.nc", 3, child=child)
    child.proc.send_signal(signal.SIGINT)
    first = child.wait(ctx.cli_timeout)
    if first.returncode != 130:
        first.problems.append(f"SIGINT gave exit code {first.returncode}, not 130")
        return first
    moved = directory / "moved"
    moved.mkdir()
    shutil.move(directory / "out.nc", moved / "out.nc")
    write_scene(moved, "q5fine")
    obs = resim_run(moved, "scene.toml", "out.nc", "--restart", timeout=ctx.cli_timeout)
    if obs.returncode == 0:
        obs.problems += check_run_file(moved / "out.nc")
        problems, note = compare_runs(moved / "out.nc", ctx.reference())
        obs.problems += problems
        obs.notes.append(note)
    return obs


def run_restart_signal(trial, ctx):
    """Signal a run (after some records, or at start), check how it stopped, continue it with
    --restart and compare with the continuous run."""
    directory = ctx.trial_dir(trial)
    write_scene(directory, "q5fine")
    output, sig = directory / "out.nc", getattr(signal, trial.spec["signal"])
    problems, notes = [], []
    for stop in range(trial.spec.get("stops", 1)):
        extra = ("--restart",) if stop else ()
        child = resim_run(directory, "scene.toml", "out.nc", *extra, start_only=True,
                          tag=f"stop{stop}")
        if "delay" in trial.spec:
            time.sleep(trial.spec["delay"])
        elif not wait_for_records(output, trial.spec["records"] + (1 if not stop else 0),
                                  child=child):
            notes.append("the run ended before the signal")
        child.proc.send_signal(sig)
        if trial.spec.get("twice"):
            time.sleep(0.05)
            child.proc.send_signal(sig)
        first = child.wait(ctx.cli_timeout)
        if first.timed_out or "Traceback" in first.stderr:
            return first
        if first.signal == sig and sig == signal.SIGTERM and "delay" in trial.spec:
            notes.append("SIGTERM before resim installed its handler: the default action "
                         "ended the process")
        elif sig == signal.SIGKILL:
            if first.signal != signal.SIGKILL:
                notes.append(f"kill -9 gave {first.returncode}")
        else:
            expected = {signal.SIGINT: 130, signal.SIGTERM: 143}[sig]
            ours, other = cli_message(first.stderr)
            if first.signal is not None:
                return first                      # died by the signal: a crash
            if first.returncode == 0:
                notes.append("the run finished before the signal took effect")
            elif first.returncode != expected:
                problems.append(f"{trial.spec['signal']} gave exit code {first.returncode}, "
                                f"not {expected}: {' | '.join(ours or other[-2:])}")
            elif len(ours) != 1 or other:
                problems.append(f"stop message of {len(ours)} resim lines and {len(other)} other "
                                f"lines: {' | '.join((ours + other)[:3])}")
            else:
                notes.append(f"stop: {ours[0][:200]}")
    if output.exists():
        obs = resim_run(directory, "scene.toml", "out.nc", "--restart", tag="restart",
                        timeout=ctx.cli_timeout)
    else:       # stopped before it wrote anything: there is nothing to restart, run again
        notes.append("no output before the stop: ran again without --restart")
        obs = resim_run(directory, "scene.toml", "out.nc", tag="restart", timeout=ctx.cli_timeout)
    obs.notes = notes + obs.notes
    if obs.returncode == 0 and not obs.timed_out:
        obs.problems += check_run_file(output)
        more, note = compare_runs(output, ctx.reference())
        obs.problems += more
        obs.notes.append(note)
    obs.problems = problems + obs.problems
    return obs


# =============================================================================================
# Area "output"
# =============================================================================================

def _other_case_run(directory, ctx):
    sub = directory / "other"
    _prepare_finished(sub, ctx, Q, [("fluid.oil.viscosity", "3 cP")])
    shutil.copy(sub / "out.nc", directory / "out.nc")


def _same_case_run(directory, ctx):
    sub = directory / "same"
    _prepare_finished(sub, ctx)
    shutil.copy(sub / "out.nc", directory / "out.nc")


def _unfinished_same_case(directory, ctx):
    _same_case_run(directory, ctx)
    _h5_edit(directory / "out.nc", _status_running)


OUTPUT_GUARDS = [
    # (name, output argument, how to prepare (directory, ctx) -> None, protected files,
    #  expect, extra CLI arguments)
    ("existing_text_file", "notes.txt", lambda d, c: (d / "notes.txt").write_text("keep me\n"),
     ["notes.txt"], "refuse", ()),
    ("existing_empty_file", "empty.nc", lambda d, c: (d / "empty.nc").write_bytes(b""),
     [], "any", ()),
    ("the_scene_itself", "scene.toml", None, ["scene.toml"], "refuse", ()),
    ("the_scene_itself_overwrite", "scene.toml", None, ["scene.toml"], "refuse", ("--overwrite",)),
    ("the_model_file", "model.toml", None, ["model.toml"], "refuse", ("--overwrite",)),
    ("the_npy_input", "perm.npy", None, ["perm.npy"], "refuse", ("--overwrite",)),
    ("symlink_to_scene", "link.nc", lambda d, c: (d / "link.nc").symlink_to(d / "scene.toml"),
     ["scene.toml"], "refuse", ("--overwrite",)),
    ("hardlink_to_scene", "hard.nc", lambda d, c: os.link(d / "scene.toml", d / "hard.nc"),
     ["scene.toml"], "refuse", ()),
    ("hardlink_to_scene_overwrite", "hard.nc", lambda d, c: os.link(d / "scene.toml", d / "hard.nc"),
     ["scene.toml"], "refuse", ("--overwrite",)),
    ("dev_null", "/dev/null", None, [], "refuse", ()),
    ("dev_null_overwrite", "/dev/null", None, [], "refuse", ("--overwrite",)),
    ("a_directory", "adir", lambda d, c: (d / "adir").mkdir(), [], "refuse", ()),
    ("trailing_slash", "newdir/", None, [], "refuse", ()),
    ("parent_is_a_file", "notes.txt/out.nc", lambda d, c: (d / "notes.txt").write_text("x\n"),
     ["notes.txt"], "refuse", ()),
    ("nonexistent_directory", "a/b/c/out.nc", None, [], "ok", ()),
    ("name_with_spaces_unicode", "résultat final.nc", None, [], "ok", ()),
    ("readonly_directory", "ro/out.nc", lambda d, c: ((d / "ro").mkdir(), os.chmod(d / "ro", 0o555)),
     [], "any", ()),
    ("readonly_finished_file", "out.nc", lambda d, c: (_same_case_run(d, c), os.chmod(d / "out.nc", 0o444)),
     [], "any", ()),
    ("other_case_run", "out.nc", _other_case_run, ["out.nc"], "refuse", ()),
    ("other_case_run_overwrite", "out.nc", _other_case_run, [], "ok", ("--overwrite",)),
    ("same_case_finished", "out.nc", _same_case_run, [], "ok", ()),
    ("same_case_unfinished", "out.nc", _unfinished_same_case, ["out.nc"], "refuse", ()),
    ("foreign_netcdf", "out.nc", lambda d, c: _foreign_netcdf(d / "out.nc"), ["out.nc"], "refuse", ()),
    ("foreign_lock_sidecar", "out.nc", lambda d, c: (d / "out.nc.lock").write_text("mine\n"),
     ["out.nc.lock"], "refuse", ()),
    ("stale_lock_of_dead_run", "out.nc",
     lambda d, c: (d / "out.nc.lock").write_text('resim output lock\n{"pid": 999999, "host": "x", '
                                                 '"owner": "q5", "started": "2020-01-01"}\n'),
     [], "ok", ()),
    ("default_output_path", None, None, [], "ok", ()),
]


def output_trials():
    trials = [Trial("output", f"output/{name}", "output-guard", expect,
                    {"output": out, "prepare": prepare, "protected": protected, "extra": extra},
                    quick=name in ("dev_null", "a_directory"))
              for name, out, prepare, protected, expect, extra in OUTPUT_GUARDS]
    trials += [
        Trial("output", "output/tmpfs_1MiB", "output-tmpfs", "refuse", {"size": "1m", "base": Q}),
        Trial("output", "output/tmpfs_fills_mid_run", "output-tmpfs", "refuse",
              {"size": "2300k", "base": "q5fine", "continue": True}),
        Trial("output", "output/ulimit_f_64KiB", "output-fsize", "refuse", {"fsize": 64 << 10, "base": Q}),
        Trial("output", "output/ulimit_f_mid_run", "output-fsize", "refuse",
              {"fsize": 2300 << 10, "base": "q5fine", "continue": True}),
        Trial("output", "output/deleted_during_run", "output-tamper", "refuse", {"action": "delete"}),
        Trial("output", "output/replaced_during_run", "output-tamper", "refuse", {"action": "replace"}),
        Trial("output", "output/truncated_during_run", "output-tamper", "refuse", {"action": "truncate"}),
        Trial("output", "output/two_writers", "output-two-writers", "ok", {}),
        Trial("output", "output/reader_xarray_open", "output-reader", "ok", {"reader": "xarray"}),
        Trial("output", "output/reader_h5py_open", "output-reader", "ok", {"reader": "h5py"}),
    ]
    return trials


def run_output_guard(trial, ctx):
    spec = trial.spec
    directory = ctx.trial_dir(trial)
    files = {"perm.npy": _npy(np.full((15, 15), 300.0))} if spec["output"] == "perm.npy" else None
    edits = PERM_FILE if files else ()
    _, docs = write_scene(directory, Q, edits, files)
    if spec["prepare"] is not None:
        spec["prepare"](directory, ctx)
    protected = {name: sha256(directory / name) for name in spec["protected"]}
    obs = resim_run(directory, "scene.toml", spec["output"], *spec["extra"], timeout=ctx.cli_timeout)
    for name, digest in protected.items():
        if sha256(directory / name) != digest:
            obs.problems.append(f"{name} (not the run's own file) was changed")
    if obs.returncode == 0 and not obs.timed_out:
        target = directory / (spec["output"] or "outputs/scene.nc")
        if spec["output"] and spec["output"].startswith("/"):
            target = Path(spec["output"])
        obs.problems += check_run_file(target, docs[0])
    return obs


def _records_intact(path):
    """Problems of a file left by a refused run: it must open and hold sane records."""
    records = read_records(path)
    if records is None:
        return [f"the records written before the refusal are unreadable ({path.name})"]
    times, p, s = records
    good = np.isfinite(times)
    if good.sum() == 0:
        return ["no complete record survived"]
    if not (np.all(np.isfinite(p[good])) and np.all(np.isfinite(s[good]))):
        return ["the surviving records hold non-finite values"]
    return []


def run_output_tmpfs(trial, ctx):
    directory = ctx.trial_dir(trial)
    write_scene(directory, trial.spec["base"])
    mount = directory / "mnt"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={trial.spec['size']}", "tmpfs",
                           str(mount)], capture_output=True, text=True)
    if done.returncode != 0:
        return Observation(skipped=f"mount failed: {done.stderr.strip()}")
    try:
        obs = resim_run(directory, "scene.toml", "mnt/out.nc", timeout=ctx.cli_timeout)
        left = mount / "out.nc"
        if obs.refused and left.exists() and trial.spec.get("continue"):
            obs.problems += _records_intact(left)
            shutil.copy(left, directory / "out.nc")
        elif obs.returncode == 0:
            obs.problems += check_run_file(left)
        obs.notes.append(f"left on the tmpfs: {sorted(p.name for p in mount.iterdir())}")
    finally:
        subprocess.run(["umount", str(mount)], capture_output=True)
    if obs.refused and trial.spec.get("continue") and (directory / "out.nc").exists() \
            and not obs.problems:
        _continue_elsewhere(directory, obs, ctx)
    return obs


def _continue_elsewhere(directory, obs, ctx):
    again = resim_run(directory, "scene.toml", "out.nc", "--restart", tag="continue",
                      timeout=ctx.cli_timeout)
    if again.returncode != 0:
        obs.problems.append(f"--restart of the surviving records failed: "
                            f"{' | '.join(cli_message(again.stderr)[0] or again.stderr.splitlines()[-2:])}")
        return
    obs.problems += check_run_file(directory / "out.nc")
    problems, note = compare_runs(directory / "out.nc", ctx.reference())
    obs.problems += problems
    obs.notes.append("continued with --restart: " + note)


def run_output_fsize(trial, ctx):
    directory = ctx.trial_dir(trial)
    write_scene(directory, trial.spec["base"])
    obs = resim_run(directory, "scene.toml", "out.nc", fsize=trial.spec["fsize"],
                    timeout=ctx.cli_timeout)
    output = directory / "out.nc"
    if obs.refused and output.exists() and trial.spec.get("continue"):
        obs.problems += _records_intact(output)
        if not obs.problems:
            _continue_elsewhere(directory, obs, ctx)
    elif obs.returncode == 0:
        obs.problems += check_run_file(output)
    return obs


def run_output_tamper(trial, ctx):
    directory = ctx.trial_dir(trial)
    write_scene(directory, "q5fine")
    output = directory / "out.nc"
    child = resim_run(directory, start_only=True)
    if not wait_for_records(output, 3, child=child):
        child.kill()
        return Observation(skipped="the run ended before it could be tampered with")
    action = trial.spec["action"]
    foreign = directory / "foreign.txt"
    if action == "delete":
        output.unlink()
    elif action == "replace":
        foreign.write_text("someone else's file\n")
        shutil.copy(foreign, directory / "incoming.tmp")
        os.replace(directory / "incoming.tmp", output)
    elif action == "truncate":
        with open(output, "r+b") as f:
            f.truncate(4096)
    digest = sha256(output) if output.exists() else None
    obs = child.wait(ctx.cli_timeout)
    if action == "replace" and sha256(output) != digest:
        obs.problems.append("the file that replaced the output was overwritten")
    if obs.returncode == 0:
        obs.problems.append(f"the run reported success although its output was {action}d "
                            "mid-run")
        if output.exists() and action == "delete":
            records = read_records(output)
            obs.problems.append(f"a new {output.name} holds "
                                f"{'?' if records is None else len(records[0])} records")
    return obs


def run_output_two_writers(trial, ctx):
    directory = ctx.trial_dir(trial)
    write_scene(directory, "q5fine")
    output = directory / "out.nc"
    first = resim_run(directory, start_only=True, tag="first")
    if not wait_for_records(output, 2, child=first):
        first.kill()
        return Observation(skipped="the first run ended before the second started")
    second = resim_run(directory, "scene.toml", "out.nc", "--overwrite", tag="second",
                       timeout=ctx.cli_timeout)
    obs_first = first.wait(ctx.cli_timeout)
    if second.timed_out or second.signal is not None or "Traceback" in second.stderr:
        return second
    obs = second
    if second.returncode == 0:
        obs.problems.append("the second writer was not refused")
    elif str(first.pid) not in second.stderr:
        obs.problems.append(f"the refusal does not name the first writer (pid {first.pid})")
    if obs_first.returncode != 0:
        obs.problems.append(f"the first run failed (exit {obs_first.returncode}): "
                            f"{' | '.join(obs_first.stderr.splitlines()[-2:])}")
    else:
        obs.problems += check_run_file(output)
        obs.problems += compare_runs(output, ctx.reference())[0]
    # the second was refused as it must be: classify the trial on the first run's result
    obs.refused = False if not obs.problems else obs.refused
    obs.notes.append(f"second writer: {' | '.join(cli_message(second.stderr)[0])[:200]}")
    return obs


READERS = {
    "xarray": "import sys, time, xarray as xr\nds = xr.open_dataset(sys.argv[1])\n"
              "print(ds.sizes['time'], flush=True)\ntime.sleep(600)\n",
    "h5py": "import sys, time, h5py\nf = h5py.File(sys.argv[1], 'r')\n"
            "print(f['time'].shape[0], flush=True)\ntime.sleep(600)\n",
}


def run_output_reader(trial, ctx):
    directory = ctx.trial_dir(trial)
    write_scene(directory, "q5fine")
    output = directory / "out.nc"
    writer = resim_run(directory, start_only=True, tag="writer")
    if not wait_for_records(output, 2, child=writer):
        writer.kill()
        return Observation(skipped="the run ended before the reader opened the file")
    reader = Child([sys.executable, "-c", READERS[trial.spec["reader"]], str(output)], directory,
                   tag="reader")
    try:
        obs = writer.wait(ctx.cli_timeout)
    finally:
        reader.kill()
    obs.notes.append(f"reader saw: {reader.out_path.read_text().strip() or '(nothing)'}; "
                     f"{' | '.join(reader.err_path.read_text().splitlines()[-1:])[:200]}")
    if obs.returncode == 0:
        obs.problems += check_run_file(output)
        obs.problems += compare_runs(output, ctx.reference())[0]
    return obs


# =============================================================================================
# Area "api": resim.solve_pressure, the cloud generators, resim.load_case, resim.run
# =============================================================================================

API_FUNCTIONS = {}


class Lattice:
    """The base problem of the solve_pressure trials: 11 x 11 vertex lattice of the unit
    square, M = I, p = 1 + x + 2y prescribed on the boundary (exact for every scheme)."""

    def __init__(self, n=11):
        x = np.linspace(0.0, 1.0, n)
        self.points = np.array([(a, b) for a in x for b in x])
        self.boundary = np.isclose(self.points, 0.0).any(1) | np.isclose(self.points, 1.0).any(1)
        self.exact = 1.0 + self.points[:, 0] + 2.0 * self.points[:, 1]
        self.n = len(self.points)

    def kw(self, **changes):
        base = {"points": self.points, "mobility": np.eye(2),
                "dirichlet": (self.boundary, self.exact[self.boundary])}
        base.update(changes)
        return base


L = Lattice()
N = L.n
ZERO_FLUX = (L.boundary, np.zeros((int(L.boundary.sum()), 2)) + [1.0, 0.0],
             np.zeros(int(L.boundary.sum())))
SOLVE_TRIALS = [
    # (name, keyword arguments of solve_pressure, expect, check: "linear", "finite" or None)
    ("base", L.kw(), "ok", "linear"),
    *[(f"scheme_{s}", L.kw(scheme=s), "ok", "linear" if s in ("default", "conservative",
                                                             "consistent", "monotone") else "finite")
      for s in ("default", "conservative", "monotone", "consistent", "scalar", "split", "tensor")],
    *[(f"solver_{s}", L.kw(solver=s), "ok", "linear")
      for s in ("auto", "direct", "gmres-amg", "bicgstab-amg", "gmres-ilu", "bicgstab-ilu")],
    ("return_info", L.kw(return_info=True), "ok", "linear"),
    ("points_1d", {"points": np.linspace(0, 1, 11)[:, None], "mobility": np.eye(1),
                   "dirichlet": (np.isin(np.arange(11), [0, 10]), np.array([0.0, 1.0]))}, "ok", "finite"),
    ("points_3d", {"points": np.array([(a, b, c) for a in np.linspace(0, 1, 5)
                                       for b in np.linspace(0, 1, 5) for c in np.linspace(0, 1, 5)]),
                   "mobility": np.eye(3), "dirichlet": (np.arange(125) < 25, np.zeros(25))},
     "ok", "finite"),
    ("points_flat_1d_array", {"points": np.linspace(0, 1, 11), "mobility": np.eye(1),
                              "dirichlet": (np.isin(np.arange(11), [0, 10]), np.array([0.0, 1.0]))},
     "any", "finite"),
    ("empty_points", L.kw(points=np.zeros((0, 2)), dirichlet=None), "refuse", None),
    ("empty_points_with_mask", L.kw(points=np.zeros((0, 2)),
                                    dirichlet=(np.zeros(0, bool), np.zeros(0))), "refuse", None),
    ("one_point", L.kw(points=np.array([[0.5, 0.5]]), dirichlet=None), "refuse", None),
    ("one_point_fixed", L.kw(points=np.array([[0.5, 0.5]]), dirichlet=(np.array([True]), np.ones(1))),
     "any", "finite"),
    ("two_points", L.kw(points=np.array([[0.0, 0.0], [1.0, 1.0]]),
                        dirichlet=(np.array([True, False]), np.ones(1))), "any", "finite"),
    ("three_collinear", L.kw(points=np.array([[0.0, 0.0], [0.5, 0.5], [1.0, 1.0]]),
                             dirichlet=(np.array([True, False, True]), np.array([0.0, 1.0]))),
     "any", "finite"),
    ("eleven_collinear", L.kw(points=np.column_stack([np.linspace(0, 1, 11)] * 2),
                              dirichlet=(np.isin(np.arange(11), [0, 10]), np.array([0.0, 1.0]))),
     "any", "finite"),
    ("nan_point", L.kw(points=np.where(np.arange(N)[:, None] == 60, np.nan, L.points)), "refuse", None),
    ("inf_point", L.kw(points=np.where(np.arange(N)[:, None] == 60, np.inf, L.points)), "refuse", None),
    ("duplicate_point", L.kw(points=np.vstack([L.points[:-1], L.points[60:61]])), "refuse", None),
    ("points_4d", L.kw(points=np.zeros((N, 4)) + np.arange(N)[:, None], mobility=np.eye(4)), "refuse", None),
    ("points_strings", L.kw(points=[["a", "b"]] * N), "refuse", None),
    ("points_ragged", L.kw(points=[[0.0, 0.0], [1.0]] * (N // 2)), "refuse", None),
    ("points_none", L.kw(points=None), "refuse", None),
    ("points_3d_array", L.kw(points=L.points[:, :, None]), "refuse", None),
    ("mobility_3x3_for_2d", L.kw(mobility=np.eye(3)), "refuse", None),
    ("mobility_per_particle_short", L.kw(mobility=np.tile(np.eye(2), (N - 1, 1, 1))), "refuse", None),
    ("mobility_n_by_2", L.kw(mobility=np.ones((N, 2))), "refuse", None),
    ("mobility_scalar", L.kw(mobility=1.0), "any", "linear"),
    ("mobility_vector_n", L.kw(mobility=np.ones(N)), "any", "linear"),
    ("mobility_negative", L.kw(mobility=-np.eye(2)), "refuse", None),
    ("mobility_zero", L.kw(mobility=np.zeros((2, 2))), "refuse", None),
    ("mobility_nonsymmetric", L.kw(mobility=np.array([[1.0, 0.5], [0.0, 1.0]])), "refuse", None),
    ("mobility_indefinite", L.kw(mobility=np.array([[1.0, 2.0], [2.0, 1.0]])), "refuse", None),
    ("mobility_nan", L.kw(mobility=np.full((2, 2), np.nan)), "refuse", None),
    ("mobility_inf", L.kw(mobility=np.where(np.eye(2) > 0, np.inf, 0.0)), "refuse", None),
    ("mobility_string", L.kw(mobility="isotropic"), "refuse", None),
    ("mobility_one_particle_negative",
     L.kw(mobility=np.where(np.arange(N)[:, None, None] == 60, -1.0, 1.0) * np.eye(2)), "refuse", None),
    ("mobility_contrast_1e12",
     L.kw(mobility=np.where(np.arange(N)[:, None, None] < 60, 1e12, 1.0) * np.eye(2)), "ok", "finite"),
    ("mobility_callable_wrong_shape", L.kw(mobility=lambda x, p: np.eye(2)), "any", "linear"),
    ("mobility_callable_bad_shape", L.kw(mobility=lambda x, p: np.ones((3, 3, 3))), "refuse", None),
    ("mobility_callable_nan", L.kw(mobility=lambda x, p: np.full((len(x), 2, 2), np.nan)),
     "refuse", None),
    ("mobility_callable_ok", L.kw(mobility=lambda x, p: np.tile(np.eye(2), (len(x), 1, 1)) *
                                  (1.0 + 0.1 * np.asarray(p))[:, None, None]), "ok", "finite"),
    ("rtol_zero", L.kw(rtol=0.0, solver="gmres-amg"), "any", "linear"),
    ("rtol_negative", L.kw(rtol=-1e-8), "refuse", None),
    ("rtol_nan", L.kw(rtol=float("nan")), "refuse", None),
    ("rtol_above_one", L.kw(rtol=2.0, solver="gmres-amg"), "any", "finite"),
    ("rtol_string", L.kw(rtol="tight"), "refuse", None),
    ("rtol_tiny", L.kw(rtol=1e-300, solver="gmres-amg"), "any", "linear"),
    ("scheme_unknown", L.kw(scheme="no-such-scheme"), "refuse", None),
    ("scheme_none", L.kw(scheme=None), "any", "linear"),
    ("scheme_number", L.kw(scheme=5), "refuse", None),
    ("scheme_empty", L.kw(scheme=""), "refuse", None),
    ("scheme_upper", L.kw(scheme="DEFAULT"), "any", "linear"),
    ("solver_unknown", L.kw(solver="no-such-solver"), "refuse", None),
    ("nonlinear_unknown", L.kw(mobility=lambda x, p: np.tile(np.eye(2), (len(x), 1, 1)),
                               nonlinear="no-such-method"), "refuse", None),
    ("initial_wrong_shape", L.kw(mobility=lambda x, p: np.tile(np.eye(2), (len(x), 1, 1)),
                                 initial=np.zeros(3)), "refuse", None),
    ("smoothing_zero", L.kw(smoothing=0.0), "refuse", None),
    ("smoothing_negative", L.kw(smoothing=-1.0), "refuse", None),
    ("smoothing_nan", L.kw(smoothing=float("nan")), "refuse", None),
    ("smoothing_small_kernel", L.kw(smoothing=0.3, scheme="scalar"), "refuse", None),
    ("smoothing_small_conservative", L.kw(smoothing=0.3), "any", "linear"),
    ("smoothing_huge", L.kw(smoothing=100.0, scheme="scalar"), "any", "finite"),
    ("dirichlet_mask_short", L.kw(dirichlet=(L.boundary[:-1], L.exact[L.boundary][:-1])), "refuse", None),
    ("dirichlet_mask_long", L.kw(dirichlet=(np.append(L.boundary, True), L.exact[L.boundary])),
     "refuse", None),
    ("dirichlet_values_short", L.kw(dirichlet=(L.boundary, L.exact[L.boundary][:-1])), "refuse", None),
    ("dirichlet_values_nan", L.kw(dirichlet=(L.boundary, np.full(int(L.boundary.sum()), np.nan))),
     "refuse", None),
    ("dirichlet_indices_not_mask", L.kw(dirichlet=(np.flatnonzero(L.boundary),
                                                   L.exact[L.boundary])), "any", "linear"),
    ("dirichlet_float_mask", L.kw(dirichlet=(L.boundary.astype(float), L.exact[L.boundary])),
     "any", "linear"),
    ("dirichlet_not_a_pair", L.kw(dirichlet=L.boundary), "refuse", None),
    ("dirichlet_one_tuple", L.kw(dirichlet=(L.boundary,)), "refuse", None),
    ("dirichlet_all_false", L.kw(dirichlet=(np.zeros(N, bool), np.zeros(0))), "any", "finite"),
    ("dirichlet_all_true", L.kw(dirichlet=(np.ones(N, bool), L.exact)), "any", "linear"),
    ("neumann_zero_flux_only", L.kw(dirichlet=None, neumann=ZERO_FLUX), "any", "finite"),
    ("neumann_normals_wrong_shape", L.kw(neumann=(L.boundary, np.ones((3, 2)), np.zeros(3))),
     "refuse", None),
    ("neumann_zero_normals", L.kw(dirichlet=(np.arange(N) == 0, np.ones(1)),
                                  neumann=(L.boundary & (np.arange(N) != 0),
                                           np.zeros((int(L.boundary.sum()) - 1, 2)),
                                           np.zeros(int(L.boundary.sum()) - 1))), "refuse", None),
    ("neumann_unbalanced", L.kw(dirichlet=None, neumann=(ZERO_FLUX[0], ZERO_FLUX[1],
                                                         np.ones(int(L.boundary.sum()))),),
     "refuse", None),
    ("source_wrong_length", L.kw(source=np.ones(3)), "refuse", None),
    ("source_nan", L.kw(source=np.full(N, np.nan)), "refuse", None),
    ("source_unbalanced_no_dirichlet", L.kw(dirichlet=None, source=np.ones(N)), "refuse", None),
    ("source_scalar", L.kw(source=1.0), "any", "finite"),
    ("volumes_negative", L.kw(volumes=-np.ones(N), scheme="scalar"), "refuse", None),
    ("volumes_zero", L.kw(volumes=np.zeros(N), scheme="scalar"), "refuse", None),
    ("volumes_wrong_length", L.kw(volumes=np.ones(3), scheme="scalar"), "refuse", None),
]

GENERATOR_TRIALS = [
    # (name, call(resim) -> cloud, expect)
    ("lattice_ok", lambda r: r.lattice([0, 0], [1, 1], 0.1), "ok"),
    ("lattice_cell", lambda r: r.lattice([0, 0], [1, 1], 0.1, layout="cell"), "ok"),
    ("lattice_3d", lambda r: r.lattice([0, 0, 0], [1, 1, 1], 0.25), "ok"),
    ("lattice_1d", lambda r: r.lattice([0], [1], 0.1), "ok"),
    ("lattice_spacing_zero", lambda r: r.lattice([0, 0], [1, 1], 0.0), "refuse"),
    ("lattice_spacing_negative", lambda r: r.lattice([0, 0], [1, 1], -0.1), "refuse"),
    ("lattice_spacing_nan", lambda r: r.lattice([0, 0], [1, 1], float("nan")), "refuse"),
    ("lattice_spacing_inf", lambda r: r.lattice([0, 0], [1, 1], float("inf")), "refuse"),
    ("lattice_spacing_string", lambda r: r.lattice([0, 0], [1, 1], "0.1"), "refuse"),
    ("lattice_spacing_not_dividing", lambda r: r.lattice([0, 0], [1, 1], 0.3), "refuse"),
    ("lattice_spacing_larger_than_box", lambda r: r.lattice([0, 0], [1, 1], 2.0), "refuse"),
    ("lattice_lower_above_upper", lambda r: r.lattice([1, 1], [0, 0], 0.1), "refuse"),
    ("lattice_flat_box", lambda r: r.lattice([0, 0], [1, 0], 0.1), "refuse"),
    ("lattice_mismatched_corners", lambda r: r.lattice([0, 0], [1, 1, 1], 0.1), "refuse"),
    ("lattice_4d", lambda r: r.lattice([0] * 4, [1] * 4, 0.5), "refuse"),
    ("lattice_nan_corner", lambda r: r.lattice([0, float("nan")], [1, 1], 0.1), "refuse"),
    ("lattice_layout_unknown", lambda r: r.lattice([0, 0], [1, 1], 0.1, layout="hex"), "refuse"),
    ("lattice_smoothing_zero", lambda r: r.lattice([0, 0], [1, 1], 0.1, smoothing_ratio=0.0), "refuse"),
    ("lattice_smoothing_negative", lambda r: r.lattice([0, 0], [1, 1], 0.1, smoothing_ratio=-1.2),
     "refuse"),
    ("lattice_smoothing_nan", lambda r: r.lattice([0, 0], [1, 1], 0.1, smoothing_ratio=float("nan")),
     "refuse"),
    ("lattice_huge_0.02m_on_600m", lambda r: r.lattice([0, 0], [600, 600], 0.02), "refuse"),
    ("lattice_huge_1e-4_unit_square", lambda r: r.lattice([0, 0], [1, 1], 1e-4), "refuse"),
    ("perturbed_ok", lambda r: r.perturbed_lattice([0, 0], [1, 1], 0.1, 0.3), "ok"),
    ("perturbed_jitter_0.6", lambda r: r.perturbed_lattice([0, 0], [1, 1], 0.1, 0.6), "refuse"),
    ("perturbed_jitter_negative", lambda r: r.perturbed_lattice([0, 0], [1, 1], 0.1, -0.1), "refuse"),
    ("perturbed_jitter_nan", lambda r: r.perturbed_lattice([0, 0], [1, 1], 0.1, float("nan")), "refuse"),
    ("distorted_ok", lambda r: r.distorted_lattice([0, 0], [1, 1], 0.1, 0.1), "ok"),
    ("distorted_amplitude_1", lambda r: r.distorted_lattice([0, 0], [1, 1], 0.1, 1.0), "any"),
    ("distorted_amplitude_nan", lambda r: r.distorted_lattice([0, 0], [1, 1], 0.1, float("nan")),
     "refuse"),
    ("inclusion_ok", lambda r: r.inclusion_lattice([0, 0], [1, 1], 0.05, [0.5, 0.5], 0.2), "ok"),
    ("inclusion_radius_zero", lambda r: r.inclusion_lattice([0, 0], [1, 1], 0.05, [0.5, 0.5], 0.0),
     "refuse"),
    ("inclusion_radius_negative", lambda r: r.inclusion_lattice([0, 0], [1, 1], 0.05, [0.5, 0.5], -0.2),
     "refuse"),
    ("inclusion_radius_huge", lambda r: r.inclusion_lattice([0, 0], [1, 1], 0.05, [0.5, 0.5], 5.0),
     "refuse"),
    ("inclusion_centre_outside", lambda r: r.inclusion_lattice([0, 0], [1, 1], 0.05, [5.0, 5.0], 0.2),
     "refuse"),
    ("inclusion_centre_wrong_length", lambda r: r.inclusion_lattice([0, 0], [1, 1], 0.05, [0.5], 0.2),
     "refuse"),
    ("cloud_ok", lambda r: r.cloud_from_points(np.random.default_rng(0).random((200, 2))), "ok"),
    ("cloud_empty", lambda r: r.cloud_from_points(np.zeros((0, 2))), "refuse"),
    ("cloud_one_point", lambda r: r.cloud_from_points(np.array([[0.5, 0.5]])), "refuse"),
    ("cloud_two_points", lambda r: r.cloud_from_points(np.array([[0.0, 0.0], [1.0, 0.0]])), "any"),
    ("cloud_duplicates", lambda r: r.cloud_from_points(np.zeros((10, 2))), "refuse"),
    ("cloud_nan", lambda r: r.cloud_from_points(np.where(np.arange(200)[:, None] == 3, np.nan,
                                                         np.random.default_rng(0).random((200, 2))))
     , "refuse"),
    ("cloud_flat_array", lambda r: r.cloud_from_points(np.arange(10.0)), "refuse"),
    ("cloud_mask_wrong_length", lambda r: r.cloud_from_points(np.random.default_rng(0).random((50, 2)),
                                                              np.zeros(10, bool)), "refuse"),
    ("cloud_spacing_zero", lambda r: r.cloud_from_points(np.random.default_rng(0).random((50, 2)),
                                                         spacing=0.0), "refuse"),
    ("cloud_spacing_negative", lambda r: r.cloud_from_points(np.random.default_rng(0).random((50, 2)),
                                                             spacing=-0.1), "refuse"),
    ("cloud_spacing_nan", lambda r: r.cloud_from_points(np.random.default_rng(0).random((50, 2)),
                                                        spacing=float("nan")), "refuse"),
    ("cloud_volumes_negative", lambda r: r.cloud_from_points(np.random.default_rng(0).random((50, 2)),
                                                             volumes=-np.ones(50)), "refuse"),
    ("cloud_zero_normals", lambda r: r.cloud_from_points(np.random.default_rng(0).random((50, 2)),
                                                         np.arange(50) < 5,
                                                         boundary_normals=np.zeros((5, 2))), "refuse"),
    ("cloud_normals_wrong_shape", lambda r: r.cloud_from_points(
        np.random.default_rng(0).random((50, 2)), np.arange(50) < 5,
        boundary_normals=np.ones((4, 2))), "refuse"),
    ("cloud_strings", lambda r: r.cloud_from_points([["a", "b"]] * 10), "refuse"),
]


def _solve_check(kind, value):
    if kind is None:
        return []
    pressure = value[0] if isinstance(value, tuple) else value
    pressure = np.asarray(pressure, dtype=float)
    if not np.all(np.isfinite(pressure)):
        return [f"{int(np.sum(~np.isfinite(pressure)))} non-finite pressures"]
    if kind == "linear":
        if pressure.shape != (N,):
            return [f"pressure shape {pressure.shape}, expected ({N},)"]
        error = float(np.max(np.abs(pressure - L.exact)))
        if not error <= 1e-6:
            return [f"max |p - exact| = {error:.3g} for the linear field (exact for every scheme)"]
    return []


def _cloud_check(cloud):
    problems = []
    points = np.asarray(cloud.points)
    if points.size == 0 or not np.all(np.isfinite(points)):
        problems.append("empty cloud or non-finite points")
    volumes = np.asarray(cloud.volumes)
    if not (np.all(np.isfinite(volumes)) and np.all(volumes > 0)):
        problems.append("non-positive or non-finite volumes")
    if not np.all(np.isfinite(np.asarray(cloud.boundary_normals))):
        problems.append("non-finite boundary normals")
    if len(np.unique(points.round(12), axis=0)) < len(points):
        problems.append("duplicate points")
    lower, upper = getattr(cloud, "lower", None), getattr(cloud, "upper", None)
    if lower is not None and upper is not None and \
            (np.any(points < np.asarray(lower) - 1e-9) or np.any(points > np.asarray(upper) + 1e-9)):
        problems.append("points outside the box")
    return problems


def _base_case(request):
    import resim

    return resim.load_case(request["base"])


def _edited(**changes):
    """A resim.run trial on the base case edited in Python: changes {"attr.path": value}."""
    def trial(directory, request):
        import resim

        case = _base_case(request)
        for path, value in changes.items():
            _set_attribute(case, _parts(path), value)
        output = directory / "out.nc"
        dataset = resim.run(case, output=str(output))
        dataset.close()
        return check_run_file(output), []
    return trial


def _set_attribute(root, parts, value):
    """root.<parts> = value; a frozen dataclass on the way (the relperm) is replaced by a copy."""
    import dataclasses

    chain = [root]
    for part in parts[:-1]:
        chain.append(chain[-1][part] if isinstance(part, int) else getattr(chain[-1], part))
    target, last = chain[-1], parts[-1]
    if isinstance(last, int):
        target[last] = value
    elif dataclasses.is_dataclass(target) and type(target).__dataclass_params__.frozen:
        _set_attribute(root, parts[:-1], dataclasses.replace(target, **{last: value}))
    else:
        setattr(target, last, value)


def _call_run(make_args):
    def trial(directory, request):
        import resim

        args, kwargs = make_args(directory, request)
        result = resim.run(*args, **kwargs)
        dataset = result[0] if isinstance(result, tuple) else result
        problems = []
        output = kwargs.get("output")
        if output and Path(output).is_file():
            problems = check_run_file(output)
        elif not np.all(np.isfinite(dataset["water_saturation"].values)):
            problems = ["non-finite saturations"]
        dataset.close()
        return problems, []
    return trial


RUN_EDITS = [
    # (name, {attribute path: value}, expect)
    ("case_unchanged", {}, "ok"),
    ("spacing_negative", {"particles.spacing": -40.0}, "refuse"),
    ("spacing_zero", {"particles.spacing": 0.0}, "refuse"),
    ("spacing_nan", {"particles.spacing": float("nan")}, "refuse"),
    ("spacing_not_dividing", {"particles.spacing": 7.0}, "refuse"),
    ("spacing_string", {"particles.spacing": "40 m"}, "refuse"),
    ("spacing_none", {"particles.spacing": None}, "refuse"),
    ("spacing_tiny_huge_cloud", {"particles.spacing": 0.02}, "refuse"),
    ("jitter_0.7", {"particles.jitter": 0.7}, "refuse"),
    ("layout_unknown", {"particles.layout": "hex"}, "refuse"),
    ("swc_plus_sor_above_1", {"relperm.swc": 0.6, "relperm.sor": 0.6}, "refuse"),
    ("swc_negative", {"relperm.swc": -0.1}, "refuse"),
    ("nw_nan", {"relperm.nw": float("nan")}, "refuse"),
    ("krw_max_negative", {"relperm.krw_max": -1.0}, "refuse"),
    ("water_viscosity_zero", {"fluid.water.viscosity": 0.0}, "refuse"),
    ("oil_viscosity_negative", {"fluid.oil.viscosity": -0.005}, "refuse"),
    ("oil_viscosity_nan", {"fluid.oil.viscosity": float("nan")}, "refuse"),
    ("porosity_negative", {"model.porosity.value": -0.2}, "refuse"),
    ("porosity_zero", {"model.porosity.value": 0.0}, "refuse"),
    ("porosity_above_1", {"model.porosity.value": 2.0}, "refuse"),
    ("porosity_nan", {"model.porosity.value": float("nan")}, "refuse"),
    ("permeability_negative", {"model.permeability.value": -3e-13}, "refuse"),
    ("permeability_zero", {"model.permeability.value": 0.0}, "refuse"),
    ("permeability_nan", {"model.permeability.value": float("nan")}, "refuse"),
    ("thickness_negative", {"model.geometry.thickness": -10.0}, "refuse"),
    ("thickness_zero", {"model.geometry.thickness": 0.0}, "refuse"),
    ("box_inverted", {"model.geometry.upper": np.array([-600.0, 600.0])}, "refuse"),
    ("rate_negative", {"wells[0].rate": -0.002}, "refuse"),
    ("rate_zero", {"wells[0].rate": 0.0}, "refuse"),
    ("rate_nan", {"wells[0].rate": float("nan")}, "refuse"),
    ("rate_inf", {"wells[0].rate": float("inf")}, "refuse"),
    ("rate_string", {"wells[0].rate": "200 m3/day"}, "refuse"),
    ("well_outside", {"wells[0].position": np.array([1e6, 0.0])}, "refuse"),
    ("well_position_nan", {"wells[0].position": np.array([np.nan, 0.0])}, "refuse"),
    ("well_position_1d", {"wells[0].position": np.array([0.0])}, "refuse"),
    ("well_position_list", {"wells[0].position": [0.0, 0.0]}, "ok"),
    ("well_type_unknown", {"wells[0].type": "observer"}, "refuse"),
    ("well_radius_negative", {"wells[0].radius": -0.1}, "refuse"),
    ("well_radius_huge", {"wells[0].radius": 1e3}, "refuse"),
    ("well_skin_nan", {"wells[0].skin": float("nan")}, "refuse"),
    ("well_skin_minus5", {"wells[0].skin": -5.0}, "any"),
    ("producer_bhp_negative", {"wells[1].bhp": -1e5}, "refuse"),
    ("producer_bhp_nan", {"wells[1].bhp": float("nan")}, "refuse"),
    ("producer_bhp_and_rate", {"wells[1].rate": 0.002}, "refuse"),
    ("wells_empty", {"wells": []}, "refuse"),
    ("wells_none", {"wells": None}, "refuse"),
    ("duplicate_names", {"wells[1].name": "I1"}, "refuse"),
    ("end_pvi_negative", {"schedule.end_pvi": -1.0}, "refuse"),
    ("end_pvi_nan", {"schedule.end_pvi": float("nan")}, "refuse"),
    ("end_pvi_inf", {"schedule.end_pvi": float("inf")}, "refuse"),
    ("report_pvi_zero", {"schedule.report_every_pvi": 0.0}, "refuse"),
    ("end_and_end_pvi", {"schedule.end": 1e8}, "refuse"),
    ("cfl_5", {"numerics.cfl": 5.0}, "refuse"),
    ("cfl_nan", {"numerics.cfl": float("nan")}, "refuse"),
    ("scheme_unknown", {"numerics.scheme": "no-such-scheme"}, "refuse"),
    ("scheme_monotone", {"numerics.scheme": "monotone"}, "refuse"),
    ("solver_unknown", {"numerics.linear_solver": "no-such-solver"}, "refuse"),
    ("min_step_zero", {"numerics.min_step": 0.0}, "refuse"),
    ("transport_unknown", {"numerics.transport": "teleport"}, "refuse"),
    ("initial_pressure_negative", {"initial.pressure": -1e5}, "refuse"),
    ("initial_pressure_nan", {"initial.pressure": float("nan")}, "refuse"),
    ("initial_sw_2", {"initial.water_saturation": 2.0}, "refuse"),
    ("initial_sw_nan", {"initial.water_saturation": float("nan")}, "refuse"),
    ("mode_unknown", {"mode": "magic"}, "refuse"),
    ("effects_unknown", {"effects": {"magnetism": None}}, "refuse"),
    ("effects_gravity_none", {"effects": {"gravity": None}}, "refuse"),
    ("relperm_none", {"relperm": None}, "refuse"),
    ("model_none", {"model": None}, "refuse"),
]

RUN_CALLS = [
    # (name, (directory, request) -> (args, kwargs), expect)
    ("path_string", lambda d, r: ((r["base"],), {"output": str(d / "out.nc")}), "ok"),
    ("path_return_summary", lambda d, r: ((r["base"],), {"output": str(d / "out.nc"),
                                                         "return_summary": True}), "ok"),
    ("no_output_in_memory", lambda d, r: ((r["base"],), {}), "ok"),
    ("path_missing", lambda d, r: ((str(d / "missing.toml"),), {}), "refuse"),
    ("path_directory", lambda d, r: ((str(d),), {}), "refuse"),
    ("case_none", lambda d, r: ((None,), {}), "refuse"),
    ("case_number", lambda d, r: ((5,), {}), "refuse"),
    ("case_dict", lambda d, r: (({"model": "x"},), {}), "refuse"),
    ("path_empty_string", lambda d, r: (("",), {}), "refuse"),
    ("restart_without_output", lambda d, r: ((r["base"],), {"restart": True}), "refuse"),
    ("restart_new_output", lambda d, r: ((r["base"],), {"restart": True,
                                                        "output": str(d / "none.nc")}), "refuse"),
    ("output_directory", lambda d, r: ((r["base"],), {"output": str(d)}), "refuse"),
    ("output_dev_null", lambda d, r: ((r["base"],), {"output": "/dev/null"}), "refuse"),
    ("output_the_scene", lambda d, r: ((r["base"],), {"output": r["base"], "overwrite": True}),
     "refuse"),
    ("output_missing_parent", lambda d, r: ((r["base"],), {"output": str(d / "no" / "dir" / "o.nc")}),
     "any"),
    ("output_number", lambda d, r: ((r["base"],), {"output": 5}), "refuse"),
    ("output_pathlib", lambda d, r: ((r["base"],), {"output": d / "out.nc"}), "ok"),
    ("restart_string_flag", lambda d, r: ((r["base"],), {"output": str(d / "out.nc"),
                                                         "restart": "no"}), "any"),
]

LOAD_CASE_CALLS = [
    ("ok", lambda d, r: r["base"], "ok"),
    ("missing", lambda d, r: str(d / "missing.toml"), "refuse"),
    ("directory", lambda d, r: str(d), "refuse"),
    ("empty_file", lambda d, r: _write(d / "e.toml", ""), "refuse"),
    ("binary_file", lambda d, r: _write(d / "b.toml", b"\xff\xfe\x80"), "refuse"),
    ("netcdf_file", lambda d, r: (_foreign_netcdf(d / "x.nc"), str(d / "x.nc"))[1], "refuse"),
    ("none", lambda d, r: None, "refuse"),
    ("number", lambda d, r: 5, "refuse"),
    ("bytes_path", lambda d, r: r["base"].encode(), "any"),
]


def _write(path, content):
    path.write_bytes(content) if isinstance(content, bytes) else path.write_text(content)
    return str(path)


def _register(name, function):
    API_FUNCTIONS[name] = function
    return name


def _solve_function(kwargs, check):
    def trial(directory, request):
        import resim

        return _solve_check(check, resim.solve_pressure(**kwargs)), []
    return trial


def _generator_function(call):
    def trial(directory, request):
        import resim

        return _cloud_check(call(resim)), []
    return trial


def _load_function(make_path):
    def trial(directory, request):
        import resim

        resim.load_case(make_path(directory, request))
        return [], []
    return trial


def api_trials():
    trials = []
    for name, kwargs, expect, check in SOLVE_TRIALS:
        trials.append(Trial("api", _register(f"api/solve_pressure.{name}", _solve_function(kwargs, check)),
                            "worker-api", expect))
    for name, call, expect in GENERATOR_TRIALS:
        trials.append(Trial("api", _register(f"api/generators.{name}", _generator_function(call)),
                            "worker-api", expect))
    for name, make_path, expect in LOAD_CASE_CALLS:
        trials.append(Trial("api", _register(f"api/load_case.{name}", _load_function(make_path)),
                            "worker-api", expect))
    for name, changes, expect in RUN_EDITS:
        trials.append(Trial("api", _register(f"api/run.edited.{name}", _edited(**changes)),
                            "worker-api", expect))
    for name, make_args, expect in RUN_CALLS:
        trials.append(Trial("api", _register(f"api/run.{name}", _call_run(make_args)),
                            "worker-api", expect))
    for trial in trials:
        trial.quick = trial.name in ("api/solve_pressure.base", "api/solve_pressure.empty_points",
                                     "api/generators.lattice_huge_0.02m_on_600m",
                                     "api/run.edited.porosity_negative", "api/load_case.missing")
    return trials


def run_worker_api(trial, ctx):
    directory = ctx.trial_dir(trial)
    result = ctx.worker.request({"op": "api", "name": trial.name, "dir": str(directory),
                                 "base": str(ctx.api_base())}, ctx.worker_timeout)
    return worker_observation(result, ctx.rerun(trial))


# =============================================================================================
# The campaign
# =============================================================================================

RUNNERS = {
    "worker-scene": run_worker_scene, "cli-scene": run_cli_scene, "worker-api": run_worker_api,
    "restart-refusal": run_restart_refusal, "restart-finished": run_restart_finished,
    "restart-extended": run_restart_extended, "restart-running": run_restart_running,
    "restart-pressure-only": run_restart_pressure_only, "restart-directory": run_restart_directory,
    "restart-foreign-lock": run_restart_foreign_lock, "restart-moved": run_restart_moved,
    "restart-signal": run_restart_signal, "output-guard": run_output_guard,
    "output-tmpfs": run_output_tmpfs, "output-fsize": run_output_fsize,
    "output-tamper": run_output_tamper, "output-two-writers": run_output_two_writers,
    "output-reader": run_output_reader,
}


def _stdout(directory, tag):
    try:
        return (Path(directory) / f"{tag}.stdout").read_text(errors="replace")
    except OSError:
        return ""


def all_trials():
    return run_trials() + restart_trials() + output_trials() + scene_trials() + api_trials()


class Context:
    """Shared state of a campaign: the work directory, the worker, cached reference runs."""

    def __init__(self, args):
        self.workdir = Path(args.workdir).resolve()
        self.cli_timeout, self.worker_timeout = args.timeout, args.worker_timeout
        self.worker = Worker(self.workdir / "_worker")
        self.script = Path(__file__).resolve()
        self.args = args
        self._reference, self._api_base = None, None

    def trial_dir(self, trial):
        directory = self.workdir / trial.name.replace("@", "_at_")
        if directory.exists():
            _make_writable(directory)
            shutil.rmtree(directory)
        directory.mkdir(parents=True)
        return directory

    def rerun(self, trial):
        return (f"{sys.executable} {self.script} --only '{trial.name}' --workdir {self.workdir} "
                f"--output {self.workdir / 'rerun.csv'}")

    def reference(self):
        """The continuous run of the q5fine base (for the restart comparisons)."""
        if self._reference is None:
            directory = self.workdir / "_reference"
            if directory.exists():
                shutil.rmtree(directory)
            _prepare_finished(directory, self, "q5fine")
            self._reference = directory / "out.nc"
        return self._reference

    def api_base(self):
        if self._api_base is None:
            directory = self.workdir / "_api_base"
            if directory.exists():
                shutil.rmtree(directory)
            self._api_base, _ = write_scene(directory, Q)
        return self._api_base


def _make_writable(directory):
    for root, dirs, _ in os.walk(directory):
        for name in dirs:
            try:
                os.chmod(Path(root) / name, 0o755)
            except OSError:
                pass


def prepare_workdir(path):
    path = Path(path)
    if path.exists() and any(path.iterdir()) and not (path / SENTINEL).exists():
        sys.exit(f"fault_campaign: {path} exists and is not a campaign work directory (no "
                 f"{SENTINEL}); choose another --workdir")
    path.mkdir(parents=True, exist_ok=True)
    (path / SENTINEL).write_text("work directory of benchmarks/fault_campaign.py\n")


def execute(trial, ctx):
    start = time.perf_counter()
    try:
        obs = RUNNERS[trial.runner](trial, ctx)
    except Exception as error:      # the campaign's own failure: shown, never hidden
        obs = Observation(skipped=f"campaign error: {type(error).__name__}: {error}")
        traceback.print_exc()
    obs.seconds = obs.seconds or (time.perf_counter() - start)
    if obs.skipped:
        return {"area": trial.area, "name": trial.name, "outcome": "skipped", "expect": trial.expect,
                "what": obs.skipped, "seconds": round(time.perf_counter() - start, 2),
                "returncode": "", "exception": "", "message": "", "problems": "", "notes": "",
                "reproduce": ctx.rerun(trial)}
    outcome, what = classify(trial, obs)
    return {"area": trial.area, "name": trial.name, "outcome": outcome, "expect": trial.expect,
            "what": what[:2000], "seconds": round(time.perf_counter() - start, 2),
            "returncode": "" if obs.returncode is None else obs.returncode,
            "exception": obs.exc_type, "message": (obs.message or
                                                   " | ".join(cli_message(obs.stderr)[0]))[:2000],
            "problems": "; ".join(obs.problems)[:2000], "notes": "; ".join(n for n in obs.notes if n)[:1000],
            "reproduce": obs.reproduce or ctx.rerun(trial)}


def print_report(rows, wall):
    areas = [a for a in AREAS if any(r["area"] == a for r in rows)]
    columns = list(OUTCOMES) + (["skipped"] if any(r["outcome"] == "skipped" for r in rows) else [])
    width = max(len(c) for c in columns)
    print("\n" + "area".ljust(9) + "".join(c.rjust(width + 2) for c in columns) + "total".rjust(8))
    for area in areas + ["all"]:
        chosen = [r for r in rows if area in ("all", r["area"])]
        print(area.ljust(9) + "".join(str(sum(r["outcome"] == c for r in chosen)).rjust(width + 2)
                                      for c in columns) + str(len(chosen)).rjust(8))
    bad = [r for r in rows if r["outcome"] not in ("fine", "clear error")]
    print(f"\n{len(rows)} trials in {wall:.0f} s; {len(bad)} neither fine nor a clear error:")
    for row in bad:
        print(f"\n[{row['outcome']}] {row['name']} (expect {row['expect']}, {row['seconds']} s)")
        for line in _wrap(row["what"])[:4]:
            print("    " + line)
        if row["notes"]:
            print("    notes: " + row["notes"][:300])
        print("    reproduce: " + row["reproduce"])


def _wrap(text, width=110):
    lines = []
    for piece in str(text).split(" | "):
        while len(piece) > width:
            lines.append(piece[:width])
            piece = "  " + piece[width:]
        lines.append(piece)
    return lines


def write_results(rows, output):
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    fields = ["area", "name", "outcome", "expect", "seconds", "returncode", "exception", "message",
              "problems", "notes", "what", "reproduce"]
    with open(output, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    output.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    return output


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a handful of trials per area (< 60 s)")
    parser.add_argument("--areas", default=",".join(AREAS),
                        help=f"comma-separated areas (default {','.join(AREAS)})")
    parser.add_argument("--jobs", type=int, default=1,
                        help="parallel CLI scene trials (default 1; the rest always run alone)")
    parser.add_argument("--output", default=str(REPO / "outputs" / "fault_campaign.csv"),
                        help="per-trial CSV (a .json twin is written next to it)")
    parser.add_argument("--workdir", default=str(REPO / "outputs" / "fault_campaign_work"),
                        help="directory for the trials' files (re-created per trial)")
    parser.add_argument("--timeout", type=float, default=CLI_TIMEOUT, help="seconds per CLI trial")
    parser.add_argument("--worker-timeout", type=float, default=WORKER_TIMEOUT,
                        help="seconds per in-process trial")
    parser.add_argument("--only", action="append", default=None, metavar="GLOB",
                        help="run only trials whose name matches (repeatable)")
    parser.add_argument("--list", action="store_true", help="list the selected trials and exit")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    unknown = set(args.areas.split(",")) - set(AREAS)
    if unknown:
        parser.error(f"--areas: unknown {', '.join(sorted(unknown))}; areas are {', '.join(AREAS)}")
    if args.jobs < 1:
        parser.error("--jobs must be at least 1")
    return args


def main(argv=None):
    args = parse_args(argv)
    if args.worker:
        return worker_main()
    areas = args.areas.split(",")
    trials = [t for t in all_trials() if t.area in areas]
    if args.only:
        trials = [t for t in trials if any(fnmatch.fnmatch(t.name, g) for g in args.only)]
    elif args.quick:
        trials = [t for t in trials if t.quick]
    if args.list:
        for trial in trials:
            print(f"{trial.area:8s} {trial.expect:7s} {trial.runner:22s} {trial.name}")
        print(f"{len(trials)} trials")
        return 0
    prepare_workdir(args.workdir)
    ctx = Context(args)
    started = time.perf_counter()
    rows = []
    parallel = [t for t in trials if t.runner == "cli-scene"] if args.jobs > 1 else []
    try:
        if parallel:
            with ThreadPoolExecutor(args.jobs) as pool:
                rows += list(pool.map(lambda t: execute(t, ctx), parallel))
        for k, trial in enumerate(t for t in trials if t not in parallel):
            row = execute(trial, ctx)
            rows.append(row)
            print(f"[{len(rows):4d}/{len(trials)}] {row['outcome']:14s} {row['seconds']:6.1f} s  "
                  f"{trial.name}" + ("" if row["outcome"] in ("fine", "clear error") else
                                     f"\n        {row['what'][:300]}"), flush=True)
    finally:
        ctx.worker.stop()
    rows.sort(key=lambda r: (AREAS.index(r["area"]), r["name"]))
    path = write_results(rows, args.output)
    print_report(rows, time.perf_counter() - started)
    print(f"\nper-trial results: {path} and {path.with_suffix('.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
