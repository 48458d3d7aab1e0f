"""The wells and boundary faces of a case: where fluid enters and leaves (SI values).

:class:`Well` (a vertical well at a position, rate or BHP control) and :class:`FaceBoundary`
(a rate or pressure condition on a box face), each with a ``validate`` naming the key of
every problem; :mod:`resim.scene.case` holds them in a :class:`~resim.scene.case.Case`.
"""

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from .toml_values import check_range

DEFAULT_WELL_RADIUS = 0.1
"""[m]"""


class WellType(StrEnum):
    INJECTOR = "injector"
    PRODUCER = "producer"


class FaceType(StrEnum):
    RATE = "rate"
    PRESSURE = "pressure"


FACES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")

MAX_WELL_RADIUS = 1.0
"""Largest wellbore radius [m] accepted (typical 0.05-0.15 m; a larger value is a units
mistake, and a stimulated well's larger effective radius is a negative skin)."""

MAX_SKIN = 1e3
"""Largest skin accepted: beyond it the well hardly flows (shut it instead)."""


@dataclass(eq=False)
class Well:
    """A well at ``position`` (d,) [m], anywhere in the box (not necessarily on a particle).

    type "injector" (water) or "producer"; controlled by ``rate`` (magnitude
    [m^3/s]) or ``bhp`` [Pa], one of them None; ``bhp_limit`` [Pa] caps the BHP
    of a rate injector (maximum) or a rate producer (minimum); radius [m];
    skin [1]; allow_crossflow lets a BHP well flow the other way.
    """

    name: str
    position: np.ndarray
    type: WellType
    rate: float | None = None
    bhp: float | None = None
    bhp_limit: float | None = None
    radius: float = DEFAULT_WELL_RADIUS
    skin: float = 0.0
    allow_crossflow: bool = False

    @property
    def is_injector(self):
        return self.type == WellType.INJECTOR

    @property
    def sign(self):
        """+1 for an injector, -1 for a producer."""
        return 1.0 if self.is_injector else -1.0

    @property
    def control(self):
        """The control the case gives the well: "rate" or "bhp" (the run may switch it)."""
        return "rate" if self.rate is not None else "bhp"

    @property
    def active_bhp(self):
        """The BHP [Pa] the well holds under pressure control: its target, else its limit."""
        return self.bhp if self.bhp is not None else self.bhp_limit

    def validate(self, model, where):
        """Raise ValueError naming ``where`` for an inconsistent or out-of-range well."""
        if self.type not in tuple(WellType):
            raise ValueError(f"{where}.type: {self.type!r} is not valid; valid values: "
                             f"{', '.join(repr(str(t)) for t in WellType)}")
        if (self.rate is None) == (self.bhp is None):
            raise ValueError(f"{where}: give exactly one of 'rate' (a {self.type} at fixed rate) "
                             "or 'bhp' (at fixed bottom-hole pressure)")
        if self.rate is not None:
            check_range(self.rate, f"{where}.rate", None)
            if not self.rate > 0:
                raise ValueError(f"{where}.rate: give the rate as a positive magnitude (the "
                                 f"type {self.type!r} sets the direction), got {self.rate:g} "
                                 "m^3/s; a well with no flow is shut")
        if self.bhp is not None:
            check_range(self.bhp, f"{where}.bhp", 0.0, lower_open=True)
            if self.bhp_limit is not None:
                raise ValueError(f"{where}.bhp_limit: only a rate-controlled well has a BHP "
                                 "limit; this well is controlled by 'bhp'")
        if self.bhp_limit is not None:
            check_range(self.bhp_limit, f"{where}.bhp_limit", 0.0, lower_open=True)
        check_range(self.radius, f"{where}.radius", 0.0, MAX_WELL_RADIUS, lower_open=True)
        check_range(self.skin, f"{where}.skin", None, MAX_SKIN)
        position = np.asarray(self.position, dtype=float)
        if position.shape != (model.dimension,):
            raise ValueError(f"{where}.position: expected {model.dimension} coordinates, got "
                             f"{position.tolist()}")
        if not model.geometry.contains(position):
            raise ValueError(f"{where}.position: {position.tolist()} m is outside the model box "
                             f"{model.geometry.lower.tolist()} - {model.geometry.upper.tolist()} m")


@dataclass
class FaceBoundary:
    """A condition on one box face ("xmin" ... "zmax"); faces without one are no-flow.

    type "rate": water injected through the face at ``rate`` [m^3/s] in all;
    type "pressure": the face is held at ``pressure`` [Pa] and fluid leaves there.
    """

    face: str
    type: FaceType
    rate: float | None = None
    pressure: float | None = None

    @property
    def axis(self):
        """0, 1 or 2: the axis normal to the face."""
        return "xyz".index(self.face[0])

    @property
    def side(self):
        """-1 for a min face, +1 for a max face (the outward normal's sign)."""
        return -1 if self.face.endswith("min") else 1

    def validate(self, dimension, where):
        faces = FACES[:2 * dimension]
        if self.face not in faces:
            raise ValueError(f"{where}.face: {self.face!r} is not valid; valid values: "
                             f"{', '.join(map(repr, faces))}")
        value_key = "rate" if self.type == FaceType.RATE else "pressure"
        other_key = "pressure" if value_key == "rate" else "rate"
        if getattr(self, other_key) is not None:
            raise ValueError(f"{where}.{other_key}: a face of type {value_key!r} takes "
                             f"'{value_key}', not '{other_key}'")
        value = getattr(self, value_key)
        if value is None:
            raise ValueError(f"{where}.{value_key}: missing required key")
        check_range(value, f"{where}.{value_key}", 0.0, lower_open=True)
