"""Designs: which combinations of parameter values a study runs.

Each design turns parameters (:mod:`resim.study.parameters`) into a list of assignments,
one per member, each a dict {key path: value}:

================  ==========================================================================
design            members
================  ==========================================================================
``factorial``     every combination of the :class:`Levels` (the first parameter varies
                  slowest); the product of the level counts
``one-at-a-time`` the base case, then each parameter at each of its levels with the others
                  at the base (a level equal to the base's value is not repeated)
``list``          the assignments given, one per member
``lhs``           ``members`` samples of the :class:`Range` s by Latin hypercube
                  (``scipy.stats.qmc.LatinHypercube``, ``seed``)
``sobol``         ``members`` samples by a scrambled Sobol sequence
                  (``scipy.stats.qmc.Sobol``, ``seed``); ``members`` a power of 2
================  ==========================================================================
"""

import itertools
import math

from scipy.stats import qmc

from .parameters import Levels, Range

DESIGNS = ("factorial", "one-at-a-time", "list", "lhs", "sobol")
SAMPLED = ("lhs", "sobol")


def assignments(design, parameters, members=None, seed=0, base_values=None):
    """The list of member assignments [{path: value}, ...] of a design.

    parameters: a list of Levels (factorial, one-at-a-time), of Range (lhs, sobol), or of
    dicts {path: value} (list); members: the sample count of a sampled design; seed: its
    random seed; base_values: {path: the base case's value} (one-at-a-time).
    """
    if design not in DESIGNS:
        raise ValueError(f"study design: {design!r} is not valid; valid values: "
                         f"{', '.join(map(repr, DESIGNS))}")
    if design == "list":
        return _listed(parameters)
    _check_kinds(design, parameters)
    if design == "factorial":
        combinations = itertools.product(*(p.values for p in parameters))
        chosen = [dict(zip((p.path for p in parameters), values)) for values in combinations]
    elif design == "one-at-a-time":
        chosen = _one_at_a_time(parameters, base_values or {})
    else:
        chosen = _sampled(design, parameters, members, seed)
    if not chosen:
        raise ValueError(f"study design {design!r}: zero members")
    return chosen


def _check_kinds(design, parameters):
    if not parameters:
        raise ValueError(f"study design {design!r}: no parameters; give at least one")
    kind = Range if design in SAMPLED else Levels
    for parameter in parameters:
        if not isinstance(parameter, kind):
            wanted = ("a range {low, high, distribution}" if kind is Range
                      else "a list of values")
            raise ValueError(f"study parameter {parameter.path!r}: design {design!r} takes "
                             f"{wanted} for every parameter")
    paths = [p.path for p in parameters]
    for path in paths:
        if paths.count(path) > 1:
            raise ValueError(f"study parameter {path!r} is given twice")


def _listed(parameters):
    if not parameters:
        raise ValueError("study design 'list': zero members; give [[members]] entries")
    for index, entry in enumerate(parameters):
        if not isinstance(entry, dict) or not entry:
            raise ValueError(f"study members[{index}]: expected a table {{key path: value}}, "
                             f"got {entry!r}")
    return [dict(entry) for entry in parameters]


def _one_at_a_time(parameters, base_values):
    chosen = [{}]
    for parameter in parameters:
        for value in parameter.values:
            if value != base_values.get(parameter.path):
                chosen.append({parameter.path: value})
    return chosen


def _sampled(design, parameters, members, seed):
    if isinstance(members, bool) or not isinstance(members, int) or members < 1:
        raise ValueError(f"study members: design {design!r} needs the number of members, a "
                         f"positive integer; got {members!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"study seed: expected a non-negative integer, got {seed!r}")
    dimension = len(parameters)
    if design == "lhs":
        samples = qmc.LatinHypercube(d=dimension, seed=seed).random(members)
    else:
        power = int(math.floor(math.log2(members)))
        if 2 ** power != members:
            raise ValueError(f"study members: a Sobol design takes a power of 2 (its balance "
                             f"holds only then); got {members}, use {2 ** max(power, 0)} or "
                             f"{2 ** (power + 1)}")
        samples = qmc.Sobol(d=dimension, scramble=True, seed=seed).random_base2(power)
    return [{p.path: p.value_at(float(u)) for p, u in zip(parameters, row)} for row in samples]


__all__ = ["DESIGNS", "SAMPLED", "assignments"]
