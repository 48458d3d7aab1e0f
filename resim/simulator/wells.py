"""Wells as source terms: placement, connections, controls and rates (their phase split:
:mod:`resim.simulator.well_phases`).

Sign convention: a well rate ``q`` [m^3/s] is positive when fluid enters the
reservoir (injection) and negative for production; the output reports rates positive
for production (:mod:`resim.simulator.records`).

**3D wells** are completed along a trajectory and connected to every particle it passes
(:mod:`resim.simulator.well_connections`), connection c with its own index WI_c [m^3]. Its
flow is ``q_c = WI_c lambda_c (p_bhp + H_c - p_c)``: lambda_c the total mobility of the
particle (an injector's: that of the fluid it injects), H_c = rho_wb g.(x_c - x_datum) [Pa]
the wellbore's hydrostatic head from the BHP datum (zero without gravity; rho_wb the water
density for an injector, the mobility-weighted density of the fluid the producer's
connections take, lagged at the pressure update: :func:`wellbore_heads`). A BHP well adds
``WI_c lambda_c`` to the diagonal of each connection; a rate well's BHP is the extra unknown
of a bordered system, eliminated: ``p_bhp = (q + sum_j T_j (p_j - H_j)) / T`` (T_j =
WI_j lambda_j, T their sum), which couples its connections by the dense block
``-T_c T_j / T`` (:func:`well_terms`). The rate thus splits between the connections by their
mobility x index x drawdown. A connection that flows against the well's direction
(cross-flow in the wellbore) is allowed: an injector's takes its particle's fluid, a
producer's puts back the mixture its other connections produce.

A 2D well is connected to the particle nearest to its position (the particle whose cloud cell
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
from .well_connections import well_connections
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
    particles (G,) (the nearest first), weights (G,) summing to one, index J [m^3].

    A 3D well (``connection_indices`` not None) splits its rate by drawdown: particles (C,)
    its connections in trajectory order, connection_indices (C,) WI_c [m^3], weights their
    shares WI_c / J, index J = sum WI_c, potential_offsets (C,) g.(x_c - x_datum) [m^2/s^2]
    (None without gravity); see the module doc."""

    spec: object
    particles: np.ndarray
    weights: np.ndarray
    index: float
    injected_mobility: float | None = None   # [1/(Pa s)] an injector's fluid (water at 1 - S_or)
    connection_indices: np.ndarray | None = None
    potential_offsets: np.ndarray | None = None
    connection_lengths: np.ndarray | None = None   # (C,) [m] the completion in each particle

    @property
    def particle(self):
        """The particle nearest to the well."""
        return int(self.particles[0])

    @property
    def by_drawdown(self):
        """True for a 3D well whose connections share the rate by drawdown."""
        return self.connection_indices is not None

    def pressure(self, pressure, heads=None, total_mobility=None, factor=None):
        """[Pa] the reservoir pressure the well sees at a pressure (N,): the group pressure
        p_G = sum w_c p_c; a 3D well's is referred to its datum and weighted by the
        connections' transmissibilities, sum T_c (p_c - H_c) / T (heads (C,) [Pa] or None;
        total_mobility (N,) None: the indices' shares)."""
        if not self.by_drawdown:
            return float(self.weights @ pressure[self.particles])
        shares = self.weights if total_mobility is None else \
            self.transmissibilities(total_mobility, factor)
        referred = pressure[self.particles] if heads is None else pressure[self.particles] - heads
        return float(shares @ referred / shares.sum())

    def transmissibilities(self, total_mobility, factor=None):
        """(C,) T_c = WI_c lambda_c [m^3/(Pa s)] of a 3D well's connections (an injector's
        lambda_c: the injected fluid's, times the mobility factor there)."""
        if self.injected_mobility is None:
            return self.connection_indices * total_mobility[self.particles]
        scale = 1.0 if factor is None else factor[self.particles]
        return self.connection_indices * self.injected_mobility * scale

    def productivity(self, total_mobility, factor=None):
        """J lambda_G [m^3/(Pa s)] at a total mobility (N,) (times the mobility factor (N,)
        of k(p), mu(p) if any): an injector's connection carries the mobility of the fluid it
        injects, ``injected_mobility`` (times the factor there), the standard convention.
        A 3D well's: sum T_c."""
        if self.by_drawdown:
            return float(self.transmissibilities(total_mobility, factor).sum())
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


def place_wells(specs, cloud, permeability, thickness, scheme, model=None, body_force=None,
                faces=None):
    """Immutable :class:`PlacedWell` s of the case's wells.

    specs: :class:`resim.scene.case.Well` s; permeability (N, d, d) [m^2]; thickness H [m]
    (2D); scheme: the pressure scheme's name (the well index is calibrated on it); model:
    the case's model (3D: the completions' defaults); body_force: g (d,) [m/s^2] of
    the effect that weighs the wellbore's fluid (``ActiveEffects.wellbore_weight``), else
    None; faces: the flux form's virtual faces
    (3D: the cells' widths), or None.
    """
    wells = []
    for k, spec in enumerate(specs):
        if cloud.dimension == 3:
            wells.append(_place_3d(spec, cloud, permeability, scheme, model, body_force,
                                   f"wells[{k}] ({spec.name!r})", faces))
            continue
        particle = nearest_particle(cloud, spec.position)
        connection = well_connection(cloud, spec.position, permeability[particle], thickness,
                                     spec.radius, spec.skin, scheme)
        wells.append(PlacedWell(spec, np.asarray(connection.particles, dtype=np.int64),
                                np.asarray(connection.weights, dtype=float),
                                float(connection.index)))
    warn_shared_particles(wells, cloud)
    return wells


def _place_3d(spec, cloud, permeability, scheme, model, body_force, where, faces):
    """The :class:`PlacedWell` of a 3D well along its completion (module doc)."""
    cells = None
    if spec.by_cells:
        path, cells = spec.grid_completion(model, where)
    else:
        path = spec.completion(model)
    found = well_connections(cloud, path, permeability, spec.radius, spec.skin, scheme, where,
                             faces, cells)
    offsets = None
    if body_force is not None:
        datum = np.array([path[0, 0], path[0, 1], spec.datum_elevation(model)])
        offsets = (found.points - datum) @ np.asarray(body_force, dtype=float)
    total = float(found.indices.sum())
    return PlacedWell(spec, found.particles, found.indices / total, total,
                      connection_indices=found.indices, potential_offsets=offsets,
                      connection_lengths=found.path_lengths)


def wellbore_heads(wells, lam_w, lam_o, water_density=None, oil_density=None):
    """Per well the heads H_c (C,) [Pa] of its connections, or None (a 2D well, or no
    gravity): rho_wb g.(x_c - x_datum), rho_wb the water density for an injector, for a
    producer the density of what its connections take, sum T_c rho_c / T with rho_c the
    mobility-weighted density of particle c (lam_w, lam_o (N,) [1/(Pa s)]). None for all
    wells without gravity (no densities given)."""
    if water_density is None:
        return None
    heads = []
    for well in wells:
        if well.potential_offsets is None:
            heads.append(None)
            continue
        if well.is_injector:
            density = water_density
        else:
            i = well.particles
            mixture = (lam_w[i] * water_density + lam_o[i] * oil_density) / (lam_w[i] + lam_o[i])
            shares = well.connection_indices * (lam_w[i] + lam_o[i])
            density = float(shares @ mixture / shares.sum())
        heads.append(density * well.potential_offsets)
    return heads


def _head(heads, k):
    return None if heads is None else heads[k]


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


def well_terms(wells, controls, total_mobility, bulk_volumes, factor=None, heads=None):
    """(source (N,) [1/s], diagonal (N,) [1/(Pa s)], block) of the wells in the pressure
    equation, per unit bulk volume: rate wells as sources, BHP wells as implicit terms
    (total_mobility (N,) includes the mobility factor (N,) or None, which an injector's
    mobility takes; heads: :func:`wellbore_heads`).
    block: the off-diagonal couplings (N, N) CSR of BHP group wells (w_c w_j J lambda_G / V_c,
    c != j) and of 3D rate wells (-T_c T_j / (T V_c)), or None when there are none."""
    n = total_mobility.size
    source = np.zeros(n)
    diagonal = np.zeros(n)
    rows, cols, values = [], [], []

    def couple(i, couplings):
        off = ~np.eye(i.size, dtype=bool)
        rows.append(np.repeat(i, i.size).reshape(i.size, i.size)[off])
        cols.append(np.tile(i, i.size).reshape(i.size, i.size)[off])
        values.append(couplings[off])

    for k, (well, control) in enumerate(zip(wells, controls)):
        i, w = well.particles, well.weights
        if control == WellControl.SHUT:
            continue
        if well.by_drawdown:
            t = well.transmissibilities(total_mobility, factor)
            head = np.zeros(i.size) if heads is None or heads[k] is None else heads[k]
            if control == WellControl.BHP:
                np.add.at(diagonal, i, t / bulk_volumes[i])
                np.add.at(source, i, t * (well.active_bhp + head) / bulk_volumes[i])
                continue
            total = t.sum()
            share = t / total
            np.add.at(diagonal, i, (t - t * share) / bulk_volumes[i])
            np.add.at(source, i, (share * well.sign * well.rate + t * head
                                  - share * float(t @ head)) / bulk_volumes[i])
            if i.size > 1:
                couple(i, -np.outer(t / bulk_volumes[i], share))
        elif control == WellControl.RATE:
            np.add.at(source, i, well.sign * well.rate * w / bulk_volumes[i])
        elif control == WellControl.BHP:
            coefficient = well.productivity(total_mobility, factor) * w / bulk_volumes[i]
            np.add.at(diagonal, i, coefficient * w)
            np.add.at(source, i, coefficient * well.active_bhp)
            if i.size > 1:
                couple(i, np.outer(coefficient, w))
    block = None
    if rows:
        block = sp.csr_matrix((np.concatenate(values),
                               (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    return source, diagonal, block


def well_rates(wells, controls, pressure, total_mobility, factor=None, heads=None):
    """Rates (W,) [m^3/s, + into the reservoir] and BHP (W,) [Pa] at the given pressure (N,)
    (mobilities and heads as :func:`well_terms`; a shut well's BHP is the pressure it sees)."""
    rates = np.zeros(len(wells))
    bhp = np.zeros(len(wells))
    for k, (well, control) in enumerate(zip(wells, controls)):
        head = _head(heads, k)
        p = well.pressure(pressure, head, total_mobility, factor)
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


def well_pressures(wells, pressure, total_mobility, factor=None, heads=None):
    """(W,) [Pa] the reservoir pressure each well sees (:meth:`PlacedWell.pressure`)."""
    return np.array([well.pressure(pressure, _head(heads, k), total_mobility, factor)
                     for k, well in enumerate(wells)])


def connection_flows(wells, controls, rates, bhp, pressure, total_mobility, factor=None,
                     heads=None):
    """Per well its connection flows (C,) [m^3/s, + into the reservoir] summing to its rate
    (W,): w_c q of a 2D well; T_c (p_bhp + H_c - p_c) of an open 3D well, the rate's own
    imbalance (a balanced or level-shifted rate: round-off) spread over the connections in
    proportion to |flow|; zeros for a shut one."""
    flows = []
    for k, (well, control, rate) in enumerate(zip(wells, controls, rates)):
        if not well.by_drawdown:
            flows.append(rate * well.weights)
            continue
        if control == WellControl.SHUT:
            flows.append(np.zeros(well.particles.size))
            continue
        drawdown = bhp[k] - pressure[well.particles]
        head = _head(heads, k)
        if head is not None:
            drawdown = drawdown + head
        flow = well.transmissibilities(total_mobility, factor) * drawdown
        size = np.abs(flow)
        if size.sum() > 0:
            flow = flow + (rate - flow.sum()) * size / size.sum()
        else:
            flow = rate * well.weights
        flows.append(flow)
    return flows
