"""The fingerprint of a run: hashes of its parts, stored in its output for ``--restart``.

A restart must continue the run that wrote the file: the same cloud, rock, fluids, wells,
boundary, initial state, effects and mode. Each part is hashed separately (SHA-256 of a
canonical text of the case's values, arrays by their bytes), so a refusal can say which
part differs. The schedule and the numerics may change between a run and its restart (to
extend a run, or to continue with another step control); they are hashed too, so that a
finished run restarted with the same schedule is recognised as finished.
"""

import dataclasses
import enum
import hashlib
import json
from pathlib import Path

import numpy as np

MUST_MATCH = ("cloud", "rock", "fluids", "wells", "boundary", "initial", "effects", "mode")
"""Parts a restart refuses to change."""

MAY_CHANGE = ("schedule", "numerics")
"""Parts a restart may change (reported)."""


def run_fingerprint(case, setup):
    """{part: hex digest} of a case and its built set-up (cloud and rock arrays)."""
    parts = {
        "cloud": [setup.cloud.points, setup.bulk_volume],
        "rock": [setup.pore_volume, setup.permeability],
        "fluids": [case.relperm, case.fluid],
        "wells": [case.wells, [(w.particles, w.weights, w.index) for w in setup.wells]],
        "boundary": [case.boundary],
        "initial": [case.initial, setup.initial_saturation],
        "effects": [case.effects],
        "mode": [str(case.mode)],
        "schedule": [case.schedule],
        "numerics": [case.numerics],
    }
    return {name: _digest(values) for name, values in parts.items()}


def differences(stored, current):
    """(parts that must match but differ, parts that may change and differ), each a list."""
    stored = stored or {}
    fixed = [part for part in MUST_MATCH if stored.get(part) != current.get(part)]
    free = [part for part in MAY_CHANGE if stored.get(part) != current.get(part)]
    return fixed, free


def encode(fingerprint):
    """The fingerprint as the JSON text stored in the ``run_fingerprint`` attribute."""
    return json.dumps(fingerprint, sort_keys=True)


def _digest(values):
    hasher = hashlib.sha256()
    _feed(hasher, values)
    return hasher.hexdigest()[:32]


def _feed(hasher, value):
    """Feed a canonical form of ``value`` (dataclasses, containers, arrays, scalars)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        array = np.ascontiguousarray(value)
        hasher.update(f"array{array.shape}{array.dtype.str}".encode())
        hasher.update(array.tobytes())
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        hasher.update(type(value).__name__.encode())
        for item in dataclasses.fields(value):
            if item.name in ("text", "path"):
                continue
            hasher.update(item.name.encode())
            _feed(hasher, getattr(value, item.name))
    elif isinstance(value, dict):
        hasher.update(b"{")
        for key in sorted(value, key=str):
            hasher.update(str(key).encode())
            _feed(hasher, value[key])
        hasher.update(b"}")
    elif isinstance(value, (list, tuple)):
        hasher.update(b"[")
        for item in value:
            _feed(hasher, item)
        hasher.update(b"]")
    elif isinstance(value, enum.Enum):
        hasher.update(repr(value.value).encode())
    elif isinstance(value, float):
        hasher.update(repr(float(value)).encode())
    elif value is None or isinstance(value, (bool, int, str, Path)):
        hasher.update(repr(value).encode())
    elif hasattr(value, "__dict__"):
        hasher.update(type(value).__name__.encode())
        _feed(hasher, {k: v for k, v in vars(value).items() if not k.startswith("_")})
    else:
        hasher.update(repr(value).encode())
