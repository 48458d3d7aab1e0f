"""From a validated case to what the stepper works on, built once per run and not changed.

Everything here is SI: the case has already converted units. A 2D model has a thickness
H; particle bulk volumes are ``V_I * H`` and pore volumes ``phi_I V_I H``. The effects the
case names are built here (and only those); nothing of the run's changing state is kept
here (that is :class:`resim.simulator.state.State`), except the linear solvers' reused
preconditioners, which are caches.
"""

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from ..effects import build_effects
from ..effects.base import EffectContext
from ..fluids.mobility import PhaseMobility
from ..pressure.linear_solvers import ReusedPreconditioner
from ..pressure.system import PressureSystem, build_scheme
from .faces import face_conditions, face_particles
from .fluxes import RECOVERY_TOLERANCE
from .transport.phase import pair_list
from .transport.stencil import pair_stencil
from .wells import place_wells

PRESSURE_TOLERANCE = 1e-9
"""Relative residual of the IMPES pressure solves of a scheme that is not a flux form (its
fluxes are recovered and balanced exactly anyway)."""

CONSERVATIVE_PRESSURE_TOLERANCE = 1e-12
"""Relative residual of the IMPES pressure solves of a flux form: its fluxes are the
operator's, so the residual is what the particle balances are off by (routed exactly, but
it is the run's conservation error)."""

BOUND_TOLERANCE = 1e-10
"""Saturations must stay within their accepted range to this."""


@dataclass(frozen=True, eq=False)
class Setup:
    """What the stepper needs, built once (arrays (N,) unless noted)."""

    case: object
    cloud: object
    permeability: np.ndarray      # (N, d, d) [m^2]
    bulk_volume: np.ndarray       # [m^3]
    pore_volume: np.ndarray       # [m^3]
    thickness: float              # [m] of a 2D model (1 in 3D): bulk = cell volume * thickness
    mobility: PhaseMobility       # lambda_w(S), lambda_o(S), f_w(S)
    wells: tuple                  # resim.simulator.wells.PlacedWell
    system: PressureSystem
    face_inflow: np.ndarray       # water entering through rate faces [m^3/s]
    outlet_saturation: float      # saturation of fluid entering through pressure faces
    initial_saturation: np.ndarray
    effects: object               # resim.effects.ActiveEffects: only what the case names
    pairs: object = None          # resim.simulator.transport.phase.PairList (phase form only)
    initial_pressure: np.ndarray | None = None   # [Pa] (time-dependent runs)
    pressure_solver: object = None
    recovery_solver: object = None
    pressure_level: float = 0.0   # [Pa] a closed reservoir's mean level: the simulator's pressure
                                  # is its departure from it; records add it back
    well_sensitivity: np.ndarray | None = None   # (W, N) weights, rows summing to one: how a
                                  # well's rate feels a mobility change (stepper.mobility_change)
    stencil: object = None        # resim.simulator.transport.stencil.PairStencil (order 2 only)

    @property
    def total_pore_volume(self):
        return float(self.pore_volume.sum())

    @property
    def fixed_pressure(self):
        """(N,) True at the Dirichlet (pressure-face) particles."""
        return self.system.dirichlet.mask

    def fractional_flow(self, saturation):
        return self.mobility.fractional_flow(saturation)

    def saturation_bounds(self):
        """(low, high) accepted water saturations: the mobile range [S_wc, 1 - S_or] (widened
        by an effect that may move S_w past it), to BOUND_TOLERANCE."""
        low, high = self.effects.saturation_range(self.mobility.lowest, self.mobility.highest)
        return low - BOUND_TOLERANCE, high + BOUND_TOLERANCE


def build_setup(case):
    """Build the :class:`Setup` of a case (cloud, rock, wells, pressure system); the case is
    validated first, so a case edited in Python is checked like a read one."""
    case.validate()
    cloud, rock = case.model.build(case.particles)
    thickness = rock.thickness
    mobility = PhaseMobility(case.relperm, case.fluid.water.viscosity, case.fluid.oil.viscosity)
    scheme = build_scheme(case.numerics.scheme, cloud)
    dirichlet, flux, inflow = face_conditions(case.boundary, cloud, thickness, scheme)
    system = PressureSystem(cloud, scheme, dirichlet, flux)
    bulk = rock.bulk_volumes(system.volumes)
    initial = case.initial.saturation_at(cloud.points, case.relperm)
    context = EffectContext(cloud, rock.porosity, rock.permeability, case.relperm, mobility)
    effects = build_effects(case.effects, context, case.mode)
    injected = float(mobility.water(np.array([mobility.highest]))[0])
    weight = effects.wellbore_weight()
    wells = tuple(replace(well, injected_mobility=injected) if well.is_injector else well
                  for well in place_wells(case.wells, cloud, rock.permeability, thickness,
                                          system.scheme.name, case.model,
                                          None if weight is None else weight[0],
                                          getattr(system.scheme, "faces", None)))
    pairs = None
    if effects.phase_form and case.mode != "pressure":
        pairs = pair_list(system, rock.permeability, thickness)
    stencil = None
    if case.numerics.order == 2 and case.mode != "pressure":
        stencil = pair_stencil(system.scheme, cloud.points)
    _hydrostatic_faces(case.boundary, cloud, scheme, dirichlet, effects, initial)
    level = 0.0
    if not system.has_datum and not case.wells and not effects.time_dependent:
        level = _closed_level(case, cloud, effects, initial, system.volumes)
        effects.pressure_level = level
    initial_pressure = None
    if effects.time_dependent:
        initial_pressure = np.full(cloud.n_particles, float(case.initial.pressure))
        head = effects.hydrostatic_head(np.ones(cloud.n_particles, bool), initial)
        if head is not None:
            initial_pressure += head
    method = case.numerics.linear_solver
    return Setup(case, cloud, rock.permeability, bulk, rock.pore_volumes(system.volumes), thickness,
                 mobility, wells,
                 system, inflow, float(case.initial.uniform_saturation(case.relperm)), initial,
                 effects, pairs, initial_pressure,
                 ReusedPreconditioner(method, CONSERVATIVE_PRESSURE_TOLERANCE
                                      if system.conservative else PRESSURE_TOLERANCE),
                 ReusedPreconditioner(method, RECOVERY_TOLERANCE), level, stencil=stencil,
                 well_sensitivity=well_sensitivity(wells, cloud, bulk)
                 if case.mode != "pressure" else None)


def well_sensitivity(wells, cloud, bulk_volume):
    """(W, N) weights V_I / max(r_I, h)^2 about each well (r the distance to its position, h
    the spacing), normalised per well, or None without wells: a BHP well's rate goes with
    the integral of dr / (r lambda), so each decade of distance from it counts alike."""
    if not wells:
        return None
    weights = np.empty((len(wells), cloud.n_particles))
    for row, well in zip(weights, wells):      # one (N,) row at a time: no (W, N, d) temporary
        if well.by_drawdown:                   # a 3D well: the distance to its connections
            distance = cKDTree(cloud.points[well.particles]).query(cloud.points)[0]
        else:
            distance = np.linalg.norm(cloud.points - np.asarray(well.spec.position, float),
                                      axis=1)
        row[:] = bulk_volume / np.maximum(distance, cloud.spacing) ** 2
        row /= row.sum()
    return weights


def _closed_level(case, cloud, effects, saturation, volumes):
    """[Pa] the volume-weighted mean pressure of a closed incompressible reservoir (no wells,
    no pressure face, moved by gravity or capillarity): its initial pressure with the
    hydrostatic head of the initial fluids, kept for the run (the incompressible limit of a
    closed reservoir, whose mean pressure changes only with a net inflow)."""
    pressure = np.full(cloud.n_particles, float(case.initial.pressure))
    head = effects.hydrostatic_head(np.ones(cloud.n_particles, bool), saturation)
    if head is not None:
        pressure += head
    return float(volumes @ pressure / volumes.sum())


def _hydrostatic_faces(faces, cloud, scheme, dirichlet, effects, saturation):
    """A pressure face holds its pressure at its shallowest particle and the hydrostatic
    pressure of the initial fluid below it, when an effect gives a head (gravity: a uniform
    value would drive a circulation through the face)."""
    for face in faces or []:
        if face.type != "pressure":
            continue
        on_face = face_particles(face, cloud, scheme) & dirichlet.mask
        head = effects.hydrostatic_head(on_face, saturation)
        if head is not None:
            dirichlet.values[on_face] = face.pressure + head[on_face]
