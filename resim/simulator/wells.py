"""Wells as source terms: placement, connections, controls, rates and their phase split.

Sign convention: a well rate ``q`` [m^3/s] is positive when fluid enters the
reservoir (injection) and negative for production; the output reports rates positive
for production (:mod:`resim.simulator.records`).

A well is connected to the particle nearest to its position (the particle whose cloud cell
contains it) with the well index of :mod:`resim.simulator.well_index`; a wellbore wider
than that particle's equivalent radius is connected to the group of particles around it
(:func:`resim.simulator.well_index.well_connection`): particles c with weights w_c (summing
to one), the group pressure ``p_G = sum w_c p_c`` and mobility ``lambda_G = sum w_c
lambda_c``, and the index J of the group. Under BHP control the well's rate is
``q = J lambda_G (p_bhp - p_G)``, under rate control q is given; either way connection c
takes ``w_c q`` (the split under which the group's equivalent radius was measured). A BHP
group well therefore couples its particles by a small dense block
(:func:`well_terms`); a well of one particle is the usual diagonal term.
Which control holds is run-time state: it
lives in the simulator's :class:`~resim.simulator.state.State` (``state.controls``, one
:class:`WellControl` per well), never in the wells themselves, which are immutable.
"""

import logging
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import scipy.sparse as sp

from ..constants import STANDARD_ATMOSPHERE
from .well_index import well_connection

log = logging.getLogger("resim")


class WellControl(IntEnum):
    """What holds a well; the value is its code in the output."""

    RATE = 0
    BHP = 1
    SHUT = 2


@dataclass(frozen=True, eq=False)
class PlacedWell:
    """A well of the case (``spec``: :class:`resim.scene.case.Well`) with its connection:
    particles (G,) (the nearest first), weights (G,) summing to one, index J [m^3]."""

    spec: object
    particles: np.ndarray
    weights: np.ndarray
    index: float
    injected_mobility: float | None = None   # [1/(Pa s)] an injector's fluid (water at 1 - S_or)

    @property
    def particle(self):
        """The particle nearest to the well."""
        return int(self.particles[0])

    def pressure(self, pressure):
        """The group pressure p_G = sum w_c p_c [Pa] of a pressure (N,)."""
        return float(self.weights @ pressure[self.particles])

    def productivity(self, total_mobility, factor=None):
        """J lambda_G [m^3/(Pa s)] at a total mobility (N,) (times the mobility factor (N,)
        of k(p), mu(p) if any): an injector's connection carries the mobility of the fluid it
        injects, ``injected_mobility`` (times the factor there), the standard convention."""
        if self.injected_mobility is None:
            return self.index * float(self.weights @ total_mobility[self.particles])
        scale = 1.0 if factor is None else float(self.weights @ factor[self.particles])
        return self.index * self.injected_mobility * scale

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
        """[Pa] the case's limit; a rate producer without one stops at one atmosphere (it
        cannot draw the reservoir below it: its pressure would go negative)."""
        if self.spec.bhp_limit is None and self.spec.rate is not None and not self.is_injector:
            return STANDARD_ATMOSPHERE
        return self.spec.bhp_limit

    @property
    def active_bhp(self):
        """The BHP [Pa] held under BHP control: the target, else the limit."""
        return self.spec.bhp if self.spec.bhp is not None else self.bhp_limit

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
        connection = well_connection(cloud, spec.position, permeability[particle], thickness,
                                     spec.radius, spec.skin, scheme)
        wells.append(PlacedWell(spec, np.asarray(connection.particles, dtype=np.int64),
                                np.asarray(connection.weights, dtype=float),
                                float(connection.index)))
    warn_shared_particles(wells, cloud)
    return wells


def warn_shared_particles(wells, cloud):
    """Log a warning (logger "resim") for every pair of wells placed in one particle, naming
    both wells, the particle, its position and what would separate them."""
    for k, first in enumerate(wells):
        for second in wells[k + 1:]:
            if first.particle == second.particle:
                log.warning(shared_particle_message(first, second, cloud))


def shared_particle_message(first, second, cloud):
    """The warning text for two wells in one particle (see :func:`warn_shared_particles`)."""
    i = first.particle
    apart = float(np.linalg.norm(np.asarray(first.spec.position, dtype=float)
                                 - np.asarray(second.spec.position, dtype=float)))
    where = (f"wells {first.name!r} and {second.name!r} are placed in the same particle {i} at "
             f"{cloud.points[i].tolist()} (they are {apart:.4g} m apart, the particle spacing is "
             f"{cloud.spacing:.4g} m)")
    if first.is_injector != second.is_injector:
        return (f"{where}: an injector and a producer in one particle short-circuit, the "
                "injected fluid is produced without crossing the reservoir. Move them apart by "
                "more than the spacing or refine the cloud.")
    return (f"{where}: they act as one well of their combined rate with one particle pressure. "
            "Move them apart by more than the spacing or refine the cloud if they are meant to "
            "be separate.")


def initial_controls(wells):
    """(W,) the controls a run starts with: rate if the well has a target rate, else BHP."""
    return np.array([WellControl.RATE if w.rate is not None else WellControl.BHP for w in wells],
                    dtype=np.int64)


def nearest_particle(cloud, position):
    """Index of the particle nearest to ``position`` (d,)."""
    position = np.asarray(position, dtype=float)
    return int(np.argmin(np.linalg.norm(cloud.points - position, axis=1)))


def well_terms(wells, controls, total_mobility, bulk_volumes, factor=None):
    """(source (N,) [1/s], diagonal (N,) [1/(Pa s)], block) of the wells in the pressure
    equation, per unit bulk volume: rate wells as sources, BHP wells as implicit terms
    (total_mobility (N,) includes the mobility factor (N,) or None, which an injector's
    mobility takes).
    block: the off-diagonal couplings w_c w_j J lambda_G / V_c (c != j) of BHP group wells,
    an (N, N) CSR matrix, or None when every BHP well has one particle."""
    n = total_mobility.size
    source = np.zeros(n)
    diagonal = np.zeros(n)
    rows, cols, values = [], [], []
    for well, control in zip(wells, controls):
        i, w = well.particles, well.weights
        if control == WellControl.RATE:
            np.add.at(source, i, well.sign * well.rate * w / bulk_volumes[i])
        elif control == WellControl.BHP:
            coefficient = well.productivity(total_mobility, factor) * w / bulk_volumes[i]
            np.add.at(diagonal, i, coefficient * w)
            np.add.at(source, i, coefficient * well.active_bhp)
            if i.size > 1:
                couplings = np.outer(coefficient, w)
                off = ~np.eye(i.size, dtype=bool)
                rows.append(np.repeat(i, i.size).reshape(i.size, i.size)[off])
                cols.append(np.tile(i, i.size).reshape(i.size, i.size)[off])
                values.append(couplings[off])
    block = None
    if rows:
        block = sp.csr_matrix((np.concatenate(values),
                               (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    return source, diagonal, block


def well_rates(wells, controls, pressure, total_mobility, factor=None):
    """Rates (W,) [m^3/s, + into the reservoir] and BHP (W,) [Pa] at the given pressure (N,)
    (mobilities as :func:`well_terms`)."""
    rates = np.zeros(len(wells))
    bhp = np.zeros(len(wells))
    for k, (well, control) in enumerate(zip(wells, controls)):
        p = well.pressure(pressure)
        productivity = well.productivity(total_mobility, factor)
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

    Each connection carries w_c q. A producing well takes the fluid of its particles (water
    fraction f_c); an injector injects water; a producer that cross-flows into the
    reservoir puts back its particles' fluid.
    """
    water = np.zeros(len(wells))
    oil = np.zeros(len(wells))
    for k, (well, rate) in enumerate(zip(wells, rates)):
        share = 1.0 if (rate > 0 and well.is_injector) else \
            float(well.weights @ fraction[well.particles])
        water[k] = -rate * share + 0.0      # + 0.0: no negative zeros
        oil[k] = -rate * (1.0 - share) + 0.0
    return water, oil


def external_terms(wells, rates, fraction, n_particles):
    """(water entering (N,), total entering (N,), total leaving (N,)) [m^3/s] through the
    wells' connections (w_c q each)."""
    water_in = np.zeros(n_particles)
    total_in = np.zeros(n_particles)
    leaving = np.zeros(n_particles)
    for well, rate in zip(wells, rates):
        i, flows = well.particles, rate * well.weights
        if rate > 0:
            water_share = 1.0 if well.is_injector else fraction[i]
            np.add.at(total_in, i, flows)
            np.add.at(water_in, i, flows * water_share)
        else:
            np.add.at(leaving, i, -flows)
    return water_in, total_in, leaving
