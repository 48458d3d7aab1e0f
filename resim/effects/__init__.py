"""Physical effects on demand: each module is one effect, built only when a scene names it.

An effect contributes terms to the pressure equation and to the transport
through a few optional hooks, and the stepper composes the ones that are active
(:class:`ActiveEffects`); an effect that is absent is never built, so it runs no
code and allocates nothing.

===================  =========================================  ===============================
effect               pressure equation                          transport
===================  =========================================  ===============================
gravity              phase potentials p - rho_a g.x             buoyancy pair fluxes, limit
capillarity          water potential p - p_c(S)                 capillary pair fluxes, limit
compressibility      accumulation phi c_t dp/dt                 phase expansion
pressure-dependence  k(p), mu(p): nonlinear (Newton / Picard)   --
===================  =========================================  ===============================

Hooks (an effect defines those it needs):

* ``potential_shifts(saturation) -> (water (N,), oil (N,))`` [Pa]: the phase potentials are
  Phi_a = p - shift_a; any effect with shifts puts the pressure equation in phase form;
* ``step_rates(context) -> (N,)`` [1/s]: the effect's share of the explicit step limit
  (dt <= cfl / sum of the rates at every particle);
* compressibility and pressure dependence are used by name (``effects.compressibility``,
  ``effects.pressure_dependence``): they change the pressure equation itself.

``terms`` lists what was built, for the NetCDF attributes and the CLI summary.
"""

from ..scene.effect_sections import CAPILLARITY, COMPRESSIBILITY, EFFECT_NAMES, GRAVITY, PRESSURE_DEPENDENCE

BASE_TERMS = ("pressure:darcy", "transport:upwind")
"""Terms of the plain incompressible two-phase model, built for every scene."""


class ActiveEffects:
    """The effects a scene calls for, built in the scene's order (see module docstring)."""

    def __init__(self, effects, mode="two-phase"):
        self.effects = list(effects)
        self.by_name = {effect.name: effect for effect in self.effects}
        self.mode = mode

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
    def gravity(self):
        return self.by_name.get(GRAVITY)

    @property
    def capillarity(self):
        return self.by_name.get(CAPILLARITY)

    @property
    def compressibility(self):
        return self.by_name.get(COMPRESSIBILITY)

    @property
    def pressure_dependence(self):
        return self.by_name.get(PRESSURE_DEPENDENCE)

    @property
    def phase_form(self):
        """True if some effect shifts the phase potentials (gravity, capillarity)."""
        return any(hasattr(effect, "potential_shifts") for effect in self.effects)

    def potential_shifts(self, saturation):
        """(water (N,), oil (N,)) [Pa]: Phi_w = p - water, Phi_o = p - oil."""
        water = oil = 0.0
        for effect in self.effects:
            if hasattr(effect, "potential_shifts"):
                shift_w, shift_o = effect.potential_shifts(saturation)
                water, oil = water + shift_w, oil + shift_o
        return water, oil

    def stepping_effects(self):
        """The effects with a step limit of their own."""
        return [effect for effect in self.effects if hasattr(effect, "step_rates")]


def build_effects(specs, context, mode="two-phase"):
    """:class:`ActiveEffects` of the scene's :class:`resim.scene_effects.EffectSpecs`.

    context: what the effects are built on (cloud, rock, relperm, viscosities), see
    :mod:`resim.simulation_setup`. Only the named effects' modules are imported.
    """
    built = []
    for name in specs.names:
        if name == GRAVITY:
            from .gravity import Gravity
            built.append(Gravity(specs.gravity, context))
        elif name == CAPILLARITY:
            from .capillarity import Capillarity
            built.append(Capillarity(specs.capillarity, context))
        elif name == COMPRESSIBILITY:
            from .compressibility import Compressibility
            built.append(Compressibility(specs.compressibility, context))
        elif name == PRESSURE_DEPENDENCE:
            from .pressure_dependence import PressureDependentMobility
            built.append(PressureDependentMobility(specs.pressure_dependence))
    return ActiveEffects(built, mode)


__all__ = ["ActiveEffects", "build_effects", "BASE_TERMS", "EFFECT_NAMES"]
