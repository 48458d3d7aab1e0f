"""The effects layer: physics a scene may call for, each a plug-in built only when named.

Owns the :class:`~resim.effects.base.Effect` base class with its neutral hooks, the
parameter description the scene reads (``base``), the registry of effects and their
composition (this module) and one module per effect.

An effect contributes terms to the pressure equation and to the transport through the
hooks of :class:`resim.effects.base.Effect`; the stepper composes the active ones
(:class:`ActiveEffects`) and never asks for an effect by name. An effect a scene does not
name is never imported nor built, so it runs no code and allocates nothing.

===================  =========================================  ===============================
effect               pressure equation                          transport
===================  =========================================  ===============================
gravity              phase potentials p - rho_a g.x             buoyancy pair fluxes, limit
capillarity          water potential p - p_c(S)                 capillary pair fluxes, limit
compressibility      accumulation phi c_t dp/dt                 phase expansion
pressure-dependence  k(p), mu(p): nonlinear (Newton / Picard)   --
===================  =========================================  ===============================

Adding an effect: a module here with an :class:`~resim.effects.base.Effect` subclass (its
``name``, ``schema`` and ``Parameters``, and the hooks it needs), one entry in
:data:`REGISTRY`, and a step-limit code in :data:`STEP_LIMIT_CODES` if it limits the step.

May import :mod:`resim.fluids`, :mod:`resim.constants` and the standard scientific stack.
"""

from importlib import import_module

REGISTRY = {
    "gravity": ("gravity", "Gravity"),
    "capillarity": ("capillarity", "Capillarity"),
    "compressibility": ("compressibility", "Compressibility"),
    "pressure-dependence": ("pressure_dependence", "PressureDependence"),
}
"""Effect name -> (module, class) of every effect, in the order a scene lists them."""

EFFECT_NAMES = tuple(REGISTRY)

from .base import StepLimit

ADVECTION = StepLimit.ADVECTION
"""Name of the CFL limit of the total-flux advection."""

STEP_LIMIT_CODES = {StepLimit.REPORT: 0, StepLimit.MAX_STEP: 0, StepLimit.PRESSURE_STEP: 0,
                    ADVECTION: 1, "gravity": 2, "capillarity": 3}
"""What limited a transport step -> its code in the output (0: the schedule or max_step)."""

BASE_TERMS = ("pressure:darcy", "transport:upwind")
"""Terms of the plain incompressible two-phase model, built for every scene."""


def effect_class(name):
    """The :class:`~resim.effects.base.Effect` subclass of effect ``name`` (imported now)."""
    if name not in REGISTRY:
        raise ValueError(f"unknown effect {name!r}; available: "
                         f"{', '.join(map(repr, EFFECT_NAMES))}")
    module, cls = REGISTRY[name]
    return getattr(import_module(f"{__name__}.{module}"), cls)


def section_names():
    """{scene section: effect name} of every registered effect."""
    return {name.replace("-", "_"): name for name in EFFECT_NAMES}


def effect_taking(key):
    """Name of the effect with a parameter ``key`` (e.g. "water_density"), or None."""
    for name in EFFECT_NAMES:
        cls = effect_class(name)
        keys = {p.key for p in cls.schema} | {p.key for group in cls.variants.values()
                                               for p in group}
        if key in keys:
            return name
    return None


class ActiveEffects:
    """The effects a run calls for, built in the scene's order; every hook composed."""

    def __init__(self, effects, mode="two-phase"):
        self.effects = list(effects)
        self.mode = mode
        self.pressure_level = 0.0
        """[Pa] added to the simulator's pressure where an effect needs the absolute one
        (a closed reservoir is solved for its departure from its mean level)."""

    @property
    def names(self):
        return [effect.name for effect in self.effects]

    @property
    def terms(self):
        """Every term that was built, base terms first (no transport term in pressure mode)."""
        terms = [*BASE_TERMS, *(term for effect in self.effects for term in effect.terms)]
        if self.mode == "pressure":
            return [term for term in terms if not term.startswith("transport:")]
        return terms

    @property
    def phase_form(self):
        """True if some effect shifts the phase potentials (the pressure equation in phase form)."""
        return any(effect.shifts_potentials for effect in self.effects)

    @property
    def shifts_depend_on_saturation(self):
        """True if a potential shift changes with the saturation (capillary pressure)."""
        return any(effect.shifts_depend_on_saturation for effect in self.effects)

    @property
    def time_dependent(self):
        """True if the pressure is a state integrated in time (backward-Euler pressure steps)."""
        return any(effect.time_dependent for effect in self.effects)

    @property
    def nonlinear_method(self):
        """"newton" or "picard" if an effect makes the pressure equation nonlinear, else None."""
        methods = [effect.nonlinear_method for effect in self.effects if effect.nonlinear_method]
        return methods[0] if methods else None

    @property
    def stepping(self):
        """The effects with an explicit step limit of their own."""
        return [effect for effect in self.effects if effect.step_limit]

    @property
    def saturation_dependent_limit(self):
        """True if a step limit must be re-evaluated before every sub-step."""
        return any(effect.saturation_dependent_limit for effect in self.effects)

    def potential_shifts(self, saturation):
        """(water, oil) [Pa] (N,) or 0.0: Phi_w = p - water, Phi_o = p - oil."""
        water = oil = 0.0
        for effect in self.effects:
            shifts = effect.potential_shifts(saturation)
            if shifts is not None:
                water, oil = water + shifts[0], oil + shifts[1]
        return water, oil

    def accumulation(self, saturation, dt):
        """(N,) [1/(Pa s)] or None: the diagonal of a backward-Euler pressure step dt [s]."""
        return _sum(effect.accumulation(saturation, dt) for effect in self.effects)

    def mobility_factor(self, pressure):
        """(N,) factor of the total mobility at pressure (N,) [Pa], or None (factor 1)."""
        factor = None
        if self.pressure_level:
            pressure = pressure + self.pressure_level
        for effect in self.effects:
            value = effect.mobility_factor(pressure)
            if value is not None:
                factor = value if factor is None else factor * value
        return factor

    def hydrostatic_head(self, particles, saturation):
        """(N,) [Pa] the head below the shallowest of ``particles``, or None."""
        return _sum(effect.hydrostatic_head(particles, saturation) for effect in self.effects)

    def wellbore_weight(self):
        """(g (d,) [m/s^2], water density, oil density [kg/m^3]) of the effect that weighs
        the fluid in wellbores, or None (no wellbore heads)."""
        return next((weight for weight in (e.wellbore_weight() for e in self.effects)
                     if weight is not None), None)

    def expansion(self, pore_volume, saturation, pressure_rate):
        """(water, total) (N,) [m^3/s] released at dp/dt (N,) [Pa/s], or None."""
        parts = [effect.expansion(pore_volume, saturation, pressure_rate)
                 for effect in self.effects]
        parts = [part for part in parts if part is not None]
        if not parts:
            return None
        return sum(part[0] for part in parts), sum(part[1] for part in parts)

    def saturation_range(self, lowest, highest):
        """The accepted water saturations, the mobile range widened by the effects."""
        for effect in self.effects:
            lowest, highest = effect.saturation_range(lowest, highest)
        return lowest, highest

    def step_rates(self, pairs, pore_volume, saturation):
        """{step limit name: (N,) rate [1/s]} of every effect that limits the step."""
        return {effect.step_limit: effect.step_rates(pairs, pore_volume, saturation)
                for effect in self.stepping}


def _sum(values):
    total = None
    for value in values:
        if value is not None:
            total = value if total is None else total + value
    return total


def build_effects(parameters, context, mode="two-phase"):
    """:class:`ActiveEffects` of a case's effects ({name: parameters}, in the scene's order)
    on an :class:`~resim.effects.base.EffectContext`; only the named effects are imported."""
    return ActiveEffects([effect_class(name)(values, context)
                          for name, values in parameters.items()], mode)


__all__ = ["ActiveEffects", "build_effects", "effect_class", "EFFECT_NAMES", "REGISTRY",
           "BASE_TERMS", "ADVECTION", "STEP_LIMIT_CODES", "StepLimit", "section_names",
           "effect_taking"]
