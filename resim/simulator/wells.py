"""Wells as source terms: placement, controls, rates and their phase split.

Sign convention: a well rate ``q`` [m^3/s] is positive when fluid enters the
reservoir (injection) and negative for production; the output reports rates positive
for production (:mod:`resim.simulator.records`).

A well sits in the particle nearest to its position (the particle whose cloud cell
contains it) with the well index of :mod:`resim.simulator.well_index`. Under rate
control its rate is a source; under BHP control it is the implicit term
``q = WI lambda_t (p_bhp - p_I)``. Which control holds is run-time state: it lives in the
simulator's :class:`~resim.simulator.state.State` (``state.controls``, one
:class:`WellControl` per well), never in the wells themselves, which are immutable.
"""

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .well_index import well_index


class WellControl(IntEnum):
    """What holds a well; the value is its code in the output."""

    RATE = 0
    BHP = 1
    SHUT = 2


@dataclass(frozen=True, eq=False)
class PlacedWell:
    """A well of the case (``spec``: :class:`resim.scene.case.Well`) in its particle, with its
    well index [m^3]."""

    spec: object
    particle: int
    index: float

    @property
    def name(self):
        return self.spec.name

    @property
    def is_injector(self):
        return self.spec.is_injector

    @property
    def sign(self):
        """+1 for an injector, -1 for a producer."""
        return self.spec.sign

    @property
    def rate(self):
        """Target rate magnitude [m^3/s], or None."""
        return self.spec.rate

    @property
    def bhp_limit(self):
        return self.spec.bhp_limit

    @property
    def active_bhp(self):
        """The BHP [Pa] held under BHP control: the target, else the limit."""
        return self.spec.active_bhp

    @property
    def allow_crossflow(self):
        return self.spec.allow_crossflow


def place_wells(specs, cloud, permeability, thickness, scheme):
    """Immutable :class:`PlacedWell` s of the case's wells.

    specs: :class:`resim.scene.case.Well` s; permeability (N, d, d) [m^2]; thickness H [m]
    (2D); scheme: the pressure scheme's name (the well index is calibrated on it).
    """
    wells = []
    for spec in specs:
        particle = nearest_particle(cloud, spec.position)
        index = well_index(permeability[particle], thickness, spec.radius, spec.skin,
                           cloud.spacing, cloud.smoothing_ratio, scheme)
        wells.append(PlacedWell(spec, particle, index))
    return wells


def initial_controls(wells):
    """(W,) the controls a run starts with: rate if the well has a target rate, else BHP."""
    return np.array([WellControl.RATE if w.rate is not None else WellControl.BHP for w in wells],
                    dtype=np.int64)


def nearest_particle(cloud, position):
    """Index of the particle nearest to ``position`` (d,)."""
    position = np.asarray(position, dtype=float)
    return int(np.argmin(np.linalg.norm(cloud.points - position, axis=1)))


def well_terms(wells, controls, total_mobility, bulk_volumes):
    """(source (N,) [1/s], diagonal (N,) [1/(Pa s)]) of the wells in the pressure equation,
    per unit bulk volume: rate wells as sources, BHP wells as implicit terms."""
    n = total_mobility.size
    source = np.zeros(n)
    diagonal = np.zeros(n)
    for well, control in zip(wells, controls):
        i = well.particle
        if control == WellControl.RATE:
            source[i] += well.sign * well.rate / bulk_volumes[i]
        elif control == WellControl.BHP:
            coefficient = well.index * total_mobility[i] / bulk_volumes[i]
            diagonal[i] += coefficient
            source[i] += coefficient * well.active_bhp
    return source, diagonal


def well_rates(wells, controls, pressure, total_mobility):
    """Rates (W,) [m^3/s, + into the reservoir] and BHP (W,) [Pa] at the given pressure (N,)."""
    rates = np.zeros(len(wells))
    bhp = np.zeros(len(wells))
    for k, (well, control) in enumerate(zip(wells, controls)):
        p = pressure[well.particle]
        productivity = well.index * total_mobility[well.particle]
        if control == WellControl.RATE:
            rates[k] = well.sign * well.rate
            bhp[k] = p + rates[k] / productivity
        elif control == WellControl.BHP:
            bhp[k] = well.active_bhp
            rates[k] = productivity * (bhp[k] - p)
        else:
            bhp[k] = p
    return rates, bhp


def phase_rates(wells, rates, fraction):
    """(water (W,), oil (W,)) [m^3/s], positive for production, of well rates (W,) [+ into
    the reservoir] with the water fractional flow (N,) of the reservoir.

    A producing well takes the fluid of its particle (water fraction f_I); an injector
    injects water; a producer that cross-flows into the reservoir puts back its
    particle's fluid.
    """
    water = np.zeros(len(wells))
    oil = np.zeros(len(wells))
    for k, (well, rate) in enumerate(zip(wells, rates)):
        share = 1.0 if (rate > 0 and well.is_injector) else fraction[well.particle]
        water[k] = -rate * share + 0.0      # + 0.0: no negative zeros
        oil[k] = -rate * (1.0 - share) + 0.0
    return water, oil


def external_terms(wells, rates, fraction, n_particles):
    """(water entering (N,), total entering (N,), total leaving (N,)) [m^3/s] through the wells."""
    water_in = np.zeros(n_particles)
    total_in = np.zeros(n_particles)
    leaving = np.zeros(n_particles)
    water, _ = phase_rates(wells, rates, fraction)
    for well, rate, water_rate in zip(wells, rates, water):
        if rate > 0:
            total_in[well.particle] += rate
            water_in[well.particle] -= water_rate
        else:
            leaving[well.particle] -= rate
    return water_in, total_in, leaving
