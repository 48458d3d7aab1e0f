"""From a validated case to the objects the IMPES stepper works on (built once per run).

Everything here is SI: the case has already converted units. A 2D model has a
thickness H; particle bulk volumes are ``V_I * H`` and pore volumes
``phi_I V_I H``.
"""

from dataclasses import dataclass

import numpy as np

from types import SimpleNamespace

from ..fluids import relperm as rp
from ..pressure.boundary import Dirichlet, FluxBoundary
from ..effects import build_effects
from .fluxes import RECOVERY_TOLERANCE
from ..pressure.linear_solvers import ReusedPreconditioner
from ..pressure.system import PressureSystem
from .phase_transport import StepContext, pair_list
from .transport import fractional_flow_table
from ..scene.reader import check_drive, check_effect_numerics
from ..scene.units import check_range
from .wells import place_wells

PRESSURE_TOLERANCE = 1e-9
"""Relative residual of the IMPES pressure solves (the fluxes are balanced exactly anyway)."""

FACE_AXES = {"xmin": (0, -1), "xmax": (0, 1), "ymin": (1, -1), "ymax": (1, 1),
             "zmin": (2, -1), "zmax": (2, 1)}


@dataclass(eq=False)
class SimulationSetup:
    """What the stepper needs, built once (arrays (N,) unless noted)."""

    case: object
    cloud: object
    permeability: np.ndarray      # (N, d, d) [m^2]
    bulk_volume: np.ndarray       # [m^3]
    pore_volume: np.ndarray       # [m^3]
    relperm: object
    water_viscosity: float        # [Pa s]
    oil_viscosity: float          # [Pa s]
    wells: list
    system: PressureSystem
    face_inflow: np.ndarray       # water entering through rate faces [m^3/s]
    outlet_saturation: float      # saturation of fluid entering through pressure faces
    max_fractional_flow_derivative: float
    initial_saturation: np.ndarray
    fraction_table: tuple         # (saturations, f_w) for the implicit particles
    effects: object = None        # resim.effects.ActiveEffects: only what the scene names
    pairs: object = None          # resim.phase_transport.PairList (phase form only)
    initial_pressure: np.ndarray | None = None   # [Pa] (compressible runs)
    pressure_solver: object = None
    recovery_solver: object = None

    def __post_init__(self):
        method = self.case.numerics.linear_solver
        self.pressure_solver = ReusedPreconditioner(method, PRESSURE_TOLERANCE)
        self.recovery_solver = ReusedPreconditioner(method, RECOVERY_TOLERANCE)

    @property
    def total_pore_volume(self):
        return float(self.pore_volume.sum())

    @property
    def fixed_pressure(self):
        return self.system.dirichlet.mask

    def fractional_flow(self, saturation):
        return rp.fractional_flow(self.relperm, saturation, self.water_viscosity, self.oil_viscosity)

    def step_context(self, saturation, pairs=None):
        """A fresh :class:`resim.phase_transport.StepContext` for one interval's step limits
        (pairs: the interval's pair list, default the run's)."""
        context = StepContext(self.pairs if pairs is None else pairs, self.pore_volume)
        context.saturation = saturation
        return context

    def mobilities(self, saturation):
        """(lambda_w, lambda_o) (N,) [1/(Pa s)]."""
        return rp.phase_mobilities(self.relperm, saturation, self.water_viscosity,
                                   self.oil_viscosity)


def build_setup(case):
    """Build the :class:`SimulationSetup` of a case (clouds, rock, wells, pressure system)."""
    cloud, rock = case.build()
    thickness = rock.thickness if cloud.dimension == 2 else 1.0
    bulk = cloud.volumes * thickness
    relperm = relperm_of(case.relperm)
    dirichlet, flux, inflow = face_conditions(case.boundary, cloud, thickness)
    system = PressureSystem(cloud, case.numerics.scheme, dirichlet, flux)
    wells = place_wells(case.wells, cloud, rock.permeability, thickness, system.scheme.name)
    mu_w, mu_o = case.fluid.water.viscosity, case.fluid.oil.viscosity
    initial = case.initial.saturation_at(cloud.points)
    check_range(float(case.initial.water_saturation), "initial.water_saturation", relperm.swc,
                1.0 - relperm.sor)
    check_drive(case.wells, case.boundary, compressible="compressibility" in case.effects,
                self_driven="gravity" in case.effects or "capillarity" in case.effects)
    check_effect_numerics(case.numerics, case.effects, case.mode)
    context = _effect_context(cloud, rock, relperm, mu_w, mu_o) if case.effects.names else None
    effects = build_effects(case.effects, context, case.mode)
    setup = SimulationSetup(
        case, cloud, rock.permeability, bulk, rock.porosity * bulk, relperm, mu_w, mu_o, wells,
        system, inflow, float(case.initial.water_saturation),
        float(rp.max_fractional_flow_derivative(relperm, mu_w, mu_o)), initial,
        None if case.mode == "pressure" else  # transport only
        fractional_flow_table(lambda s: rp.fractional_flow(relperm, s, mu_w, mu_o),
                              relperm.swc, 1.0 - relperm.sor), effects)
    if effects.phase_form and case.mode != "pressure":
        setup.pairs = pair_list(system.full_matrix(rock.permeability), bulk)
    if effects.gravity is not None:
        _hydrostatic_faces(setup)
    if effects.compressibility is not None:
        setup.initial_pressure = np.full(cloud.n_particles, float(case.initial.pressure))
        if effects.gravity is not None:
            setup.initial_pressure += _hydrostatic_head(setup, np.ones(cloud.n_particles, bool))
    return setup


def _hydrostatic_head(setup, particles):
    """(N,) rho_I g.(x_I - x_top) [Pa] on ``particles`` (N,) bool (0 elsewhere): the head below
    their shallowest one, rho_I the mobility-weighted density at the initial saturation."""
    gravity = setup.effects.gravity
    lam_w, lam_o = setup.mobilities(setup.initial_saturation)
    density = (lam_w * gravity.water_density + lam_o * gravity.oil_density) / (lam_w + lam_o)
    potential = gravity.gravity_potential
    head = np.zeros(potential.size)
    head[particles] = density[particles] * (potential[particles] - potential[particles].min())
    return head


def _hydrostatic_faces(setup):
    """With gravity a pressure face holds its pressure at its shallowest particle and the
    hydrostatic pressure of the initial fluid below it (a uniform value would drive a
    circulation through the face)."""
    values = setup.system.dirichlet.values
    for face in setup.case.boundary or []:
        if face.type == "pressure":
            on_face = face_particles(face, setup.cloud) & setup.fixed_pressure
            values[on_face] = face.pressure + _hydrostatic_head(setup, on_face)[on_face]


class _EffectContext(SimpleNamespace):
    """What the effects are built on: cloud, porosity, permeability, relperm, the phase
    mobilities and (computed on first use, by the transport limits) their largest slope."""

    @property
    def max_mobility_slope(self):
        """max |d lambda_a / d S_w| over [S_wc, 1 - S_or] and both phases [1/(Pa s)]."""
        if self.slope is None:
            relperm = self.relperm
            grid = np.linspace(relperm.swc, 1.0 - relperm.sor, 4097)
            self.slope = max(float(np.abs(relperm.water_derivative(grid)).max()) / self.mu_w,
                             float(np.abs(relperm.oil_derivative(grid)).max()) / self.mu_o)
        return self.slope


def _effect_context(cloud, rock, relperm, mu_w, mu_o):
    """The :class:`_EffectContext` of a run."""
    return _EffectContext(
        cloud=cloud, porosity=rock.porosity, permeability=rock.permeability, relperm=relperm,
        mu_w=mu_w, mu_o=mu_o, slope=None,
        water_mobility=lambda s: relperm.water(s) / mu_w,
        oil_mobility=lambda s: relperm.oil(s) / mu_o)


def relperm_of(spec):
    """The relative permeability object of the case's ``[relperm]`` section."""
    if spec.model == "corey":
        return rp.CoreyRelPerm(spec.swc, spec.sor, spec.nw, spec.no, spec.krw_max, spec.kro_max)
    return rp.TableRelPerm(spec.sw, spec.krw, spec.kro)


def face_particles(face, cloud):
    """(N,) True at the boundary particles of a [[boundary]] face."""
    axis, side = FACE_AXES[face.face]
    if axis >= cloud.dimension:
        raise ValueError(f"boundary face {face.face!r} does not exist in a "
                         f"{cloud.dimension}D model")
    outward = side * cloud.boundary_normals[:, axis] * cloud.boundary_areas
    return outward > 1e-12 * cloud.spacing ** (cloud.dimension - 1)


def face_conditions(faces, cloud, thickness):
    """Dirichlet set, flux boundary (no-flow everywhere else) and face inflow (N,) [m^3/s].

    A "rate" face injects its total rate of water spread by boundary area; a
    "pressure" face holds its pressure; every other boundary particle is no-flow.
    """
    n, d = cloud.n_particles, cloud.dimension
    area_vector = cloud.boundary_normals * cloud.boundary_areas[:, None]
    fixed = np.zeros(n, bool)
    values = np.zeros(n)
    outward_flux = np.zeros(n)
    inflow = np.zeros(n)
    for face in faces or []:
        axis, side = FACE_AXES[face.face]
        if axis >= d:
            raise ValueError(f"boundary face {face.face!r} does not exist in a {d}D model")
        share = np.maximum(side * area_vector[:, axis], 0.0)
        on_face = face_particles(face, cloud)
        if face.type == "pressure":
            fixed |= on_face
            values[on_face] = face.pressure
        else:
            weights = share / share.sum()
            inflow += face.rate * weights
            outward_flux -= np.divide(face.rate * weights, cloud.boundary_areas * thickness,
                                      out=np.zeros(n), where=on_face)
    flux_mask = cloud.boundary_mask & ~fixed
    area_per_volume = np.where(flux_mask, cloud.boundary_areas / cloud.volumes, 0.0)
    normals = np.where(flux_mask[:, None], cloud.boundary_normals, 0.0)
    flux = FluxBoundary(flux_mask, normals, np.where(flux_mask, outward_flux, 0.0), area_per_volume)
    return Dirichlet(fixed, values), flux, inflow
