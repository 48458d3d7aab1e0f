"""Well events of a schedule: what changes in a well at a time, and the wells in force after.

A :class:`WellEvent` (one ``[[schedule.events]]`` entry) acts on one well by name at a time
[s] since the start: a new ``rate``, ``bhp`` or ``bhp_limit``; a switch of ``control``
("rate" | "bhp", with the new target in the same event); a switch of ``type`` (producer <->
injector, with the new target, ``rate`` or ``bhp``, which also sets the control; the old
``bhp_limit`` bounded the other direction and is dropped unless the event gives one); or
``status`` "shut" / "open" (a well shut by the schedule stays shut, whatever the control
rules would do, until an event opens it; it opens under the control it had, with the targets
the events gave it meanwhile). Several changes in one event are allowed.

:func:`wells_in_force` replays the events over the case's wells in time order (events at one
time in file order) and checks every well they make (:meth:`Well.validate`), so a schedule
that would give a well no target, a negative rate or a BHP limit under BHP control is
refused before any work, naming the event and the key.
"""

from dataclasses import dataclass, fields, replace

from .sources import WellType
from .toml_values import check_range

CONTROLS = ("rate", "bhp")
STATUSES = ("open", "shut")
CHANGE_KEYS = ("rate", "bhp", "bhp_limit", "control", "type", "status")
"""The keys an event may change, in the order they are described."""


@dataclass
class WellEvent:
    """A change to the well ``well`` (its name) at ``time`` [s] since the start; every
    other field is the new value (SI: rate [m^3/s] magnitude, bhp and bhp_limit [Pa]) or
    None (unchanged)."""

    time: float
    well: str
    rate: float | None = None
    bhp: float | None = None
    bhp_limit: float | None = None
    control: str | None = None
    type: WellType | None = None
    status: str | None = None

    def changes(self):
        """{key: new value} of the keys the event changes (in :data:`CHANGE_KEYS` order)."""
        return {key: getattr(self, key) for key in CHANGE_KEYS if getattr(self, key) is not None}

    def validate(self, where):
        """Ranges and choices of the event's own values (ValueError naming ``where.key``)."""
        check_range(self.time, f"{where}.time", 0.0)
        if not isinstance(self.well, str) or not self.well:
            raise ValueError(f"{where}.well: expected a well name, got {self.well!r}")
        if not self.changes():
            raise ValueError(f"{where}: the event changes nothing; give one or more of "
                             f"{', '.join(CHANGE_KEYS)}")
        if self.rate is not None:
            check_range(self.rate, f"{where}.rate", None)
            if not self.rate > 0:
                raise ValueError(f"{where}.rate: give the rate as a positive magnitude (the "
                                 f"type sets the direction), got {self.rate:g} m^3/s; to stop "
                                 "the well give status = 'shut'")
        for key in ("bhp", "bhp_limit"):
            if getattr(self, key) is not None:
                check_range(getattr(self, key), f"{where}.{key}", 0.0, lower_open=True)
        for key, choices in (("control", CONTROLS), ("type", tuple(WellType)),
                             ("status", STATUSES)):
            value = getattr(self, key)
            if value is not None and value not in choices:
                raise ValueError(f"{where}.{key}: {value!r} is not valid; valid values: "
                                 f"{', '.join(repr(str(c)) for c in choices)}")

    def apply(self, spec, where):
        """A new :class:`~resim.scene.sources.Well`: ``spec`` (the well in force before)
        with the event's changes; ValueError naming ``where.key`` for a change the well
        cannot take."""
        name = spec.name
        new = replace(spec)
        control = self.control
        if self.type is not None:
            if self.type == spec.type:
                raise ValueError(f"{where}.type: well {name!r} is already a {spec.type}")
            if self.rate is None and self.bhp is None:
                raise ValueError(f"{where}.type: switching {name!r} to a {self.type} needs its "
                                 "new target in the same event: give 'rate' or 'bhp'")
            new.type = WellType(self.type)
            new.bhp_limit = None            # it bounded the other direction
            control = control or ("rate" if self.rate is not None else "bhp")
        if control is not None:
            self._switch(new, control, where, name)
        else:
            self._change_targets(new, spec, where, name)
        if self.status is not None:
            if self.status == spec.status:
                raise ValueError(f"{where}.status: well {name!r} is already {spec.status} here")
            new.status = self.status
        return new

    def _switch(self, new, control, where, name):
        target, other = ("rate", "bhp") if control == "rate" else ("bhp", "rate")
        if getattr(self, target) is None:
            raise ValueError(f"{where}.control: switching {name!r} to {control} control needs "
                             f"its target in the same event: give '{target}'")
        if getattr(self, other) is not None:
            raise ValueError(f"{where}.{other}: a well switched to {control} control takes "
                             f"'{target}', not '{other}'")
        if control == "bhp" and self.bhp_limit is not None:
            raise ValueError(f"{where}.bhp_limit: only a rate-controlled well has a BHP limit; "
                             f"{name!r} is switched to bhp control")
        new.rate, new.bhp = self.rate, self.bhp
        if control == "bhp":
            new.bhp_limit = None
        elif self.bhp_limit is not None:
            new.bhp_limit = self.bhp_limit

    def _change_targets(self, new, spec, where, name):
        own = spec.control
        for key, needs in (("rate", "rate"), ("bhp", "bhp"), ("bhp_limit", "rate")):
            value = getattr(self, key)
            if value is None:
                continue
            if own != needs:
                raise ValueError(f"{where}.{key}: well {name!r} is under {own} control here; "
                                 f"to give it a {key} switch it with control = '{needs}'"
                                 + (" and its rate" if key == "bhp_limit" else ""))
            setattr(new, key, value)

    def describe(self, describe_value):
        """"P1: rate 300 m3/day, status shut" with ``describe_value(key, value)`` the text
        of a value."""
        return f"{self.well}: " + ", ".join(f"{key} {describe_value(key, value)}"
                                           for key, value in self.changes().items())


def event_order(events):
    """Indices of ``events`` in the order they fire: by time, file order at one time."""
    return sorted(range(len(events)), key=lambda k: (events[k].time, k))


def wells_in_force(wells, events, model, where="schedule.events"):
    """[(time [s], indices of the events fired then, the wells (list) in force after them)]
    for every distinct event time, in order; every event and every well it makes are
    validated (ValueError naming ``where[k].key``)."""
    names = [well.name for well in wells]
    current = list(wells)
    groups = []
    for k in event_order(events):
        event, key = events[k], f"{where}[{k}]"
        event.validate(key)
        if event.well not in names:
            raise ValueError(f"{key}.well: no well {event.well!r}; the wells are "
                             f"{', '.join(map(repr, names)) or 'none'}")
        index = names.index(event.well)
        current[index] = event.apply(current[index], key)
        current[index].validate(model, key)
        if groups and groups[-1][0] == event.time:
            groups[-1][1].append(k)
            groups[-1][2][:] = current
        else:
            groups.append((event.time, [k], list(current)))
    return groups


EVENT_FIELDS = tuple(item.name for item in fields(WellEvent))

__all__ = ["CHANGE_KEYS", "CONTROLS", "EVENT_FIELDS", "STATUSES", "WellEvent", "event_order",
           "wells_in_force"]
