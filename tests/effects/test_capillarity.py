"""Capillarity (resim.effects.capillarity): capillary-gravity equilibrium exact and reached,
the diffusion step limit, the end effect at a permeability jump, scene errors."""

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from resim.scene.reader import InitialZone, load_case
from resim.scene.effect_sections import read_effects
from resim.simulator.run import run
from resim.simulator.setup import build_setup
from resim.simulator.state import initial_state
from resim.simulator import stepper
from effect_cases import effect

from effect_cases import box_model, case_of, scene

DAY = 86400.0
HEIGHT, SPACING = 20.0, 1.0
DENSITY_GRAVITY = 300.0 * 9.80665          # (rho_w - rho_o) g [Pa/m]
CASES_DIR = Path(__file__).resolve().parents[2] / "cases"


def column(end_days, water_saturation=0.5):
    """A closed 2 m x 20 m column with gravity and Brooks-Corey capillarity (p_e 0.1 bar)."""
    data = scene(["gravity", "capillarity"], f"{SPACING} m", end=f"{end_days} day",
                 report=f"{end_days / 4} day", initial={"water_saturation": water_saturation})
    return case_of(box_model([2 * SPACING, HEIGHT], {"type": "constant", "value": "1000 mD"}), data)


def equilibrium(curve, heights, free_water_level):
    """S(z) = p_c^-1((rho_w - rho_o) g (z - z_fwl)): the profile at capillary-gravity rest."""
    return curve.saturation(np.maximum(DENSITY_GRAVITY * (heights - free_water_level), 0.0))


def test_the_equilibrium_profile_is_at_rest_to_round_off():
    case = column(50)
    curve = effect(build_setup(case), "capillarity").curve
    levels = np.arange(SPACING / 2, HEIGHT, SPACING)
    profile = equilibrium(curve, levels, 4.0)
    case.initial.zones = [InitialZone(np.array([0.0, z - 0.1]), np.array([2.0, z + 0.1]), s)
                          for z, s in zip(levels, profile)]
    setup = build_setup(case)
    state = initial_state(setup)
    assert np.ptp(state.saturation) > 0.5            # a real transition zone
    interval = stepper.pressure_interval(setup, state)
    before = state.saturation.copy()
    stepper.advance_to(setup, state, interval, 50 * DAY, stepper.Timers())
    # measured: max |dS| 2.4e-14 after 877 steps: the face fluxes vanish to round-off
    assert np.abs(state.saturation - before).max() <= 1e-13
    assert state.steps > 100


@pytest.fixture(scope="module")
def drained():
    case = column(1000)
    return case, run(case, return_summary=True)


def test_a_uniform_column_ends_at_the_profile_the_curve_predicts(drained):
    case, (dataset, summary) = drained
    curve = effect(build_setup(case), "capillarity").curve
    heights = dataset["y"].values
    saturation = dataset["water_saturation"].values
    mean = saturation[0].mean()
    level = brentq(lambda z: equilibrium(curve, heights, z).mean() - mean, -50, 50)
    assert level == pytest.approx(3.92, abs=0.01)      # free water level of the volume balance
    deviation = [np.abs(s - equilibrium(curve, heights, level)).max() for s in saturation]
    # measured 0.40 (start), then 0.024, 0.014, 0.011, 0.0082 every 250 days
    assert deviation[-1] < 0.01
    assert np.all(np.diff(deviation) < 0)              # and it keeps approaching
    assert np.abs(dataset["water_volume_balance_relative"].values).max() < 1e-13


def test_the_capillary_diffusion_limit_sets_the_step(drained):
    _, (dataset, summary) = drained
    # measured: capillarity limits 16305 of 16422 steps, gravity 113
    assert summary.limit_counts.get("capillarity", 0) > 0.9 * summary.steps
    assert 3 in set(dataset["limiting_effect"].values)
    assert summary.failures == 0


def test_the_step_limit_is_what_keeps_the_explicit_step_bounded():
    # a sharp saturation jump in a horizontal core: pure capillary diffusion. At the limit
    # (cfl 0.9) it stays monotone and bounded; with the limit switched off it would not.
    data = scene(["capillarity"], "0.5 m", end="2 day", report="1 day",
                 initial={"water_saturation": 0.1,
                          "zones": [{"lower": [0, 0], "upper": [5, 1], "water_saturation": 0.9}]})
    case = case_of(box_model([10, 1], {"type": "constant", "value": "1000 mD"}), data)
    dataset, summary = run(case, return_summary=True)
    saturation = dataset["water_saturation"].values[-1]
    order = np.argsort(dataset["x"].values)
    assert saturation.min() >= 0.1 - 1e-10 and saturation.max() <= 0.9 + 1e-10
    assert np.all(np.diff(saturation[order][::2]) <= 1e-12)   # still monotone in x
    assert summary.failures == 0 and summary.limit_counts.get("capillarity", 0) > 0


def test_capillary_end_effect_at_a_low_permeability_inclusion_stays_bounded():
    case = load_case(CASES_DIR / "inclusion_low_perm.toml")
    case.particles.spacing = 40.0
    case.schedule.end_pvi = 0.3
    case.numerics.transport = "explicit"
    case.effects = read_effects({"effects": ["capillarity"], "capillarity": {
        "model": "brooks-corey", "entry_pressure": "0.3 bar", "pore_size_index": 2.0,
        "leverett": True}})
    setup = build_setup(case)
    scale = effect(setup, "capillarity").scale
    assert scale.max() / scale.min() > 3.0              # J-scaling: the inclusion holds water
    dataset, summary = run(case, return_summary=True)
    saturation = dataset["water_saturation"].values
    assert saturation.min() >= 0.1 - 1e-10 and saturation.max() <= 0.9 + 1e-10
    assert np.abs(dataset["water_volume_balance_relative"].values).max() < 1e-12
    assert summary.failures == 0


def test_adding_capillarity_adds_exactly_its_terms():
    wells = [{"name": "I", "type": "injector", "position": [0, 0], "rate": "5 m3/day"},
             {"name": "P", "type": "producer", "position": [50, 50], "bhp": "100 bar"}]
    plain = build_setup(case_of(box_model([50, 50]), scene([], "5 m", wells=wells)))
    wet = build_setup(case_of(box_model([50, 50]), scene(["capillarity"], "5 m", wells=wells)))
    assert [t for t in wet.effects.terms if t not in plain.effects.terms] == \
        ["pressure:capillary", "transport:capillary-diffusion"]
    both = build_setup(case_of(box_model([50, 50]),
                               scene(["gravity", "capillarity"], "5 m", wells=wells)))
    assert both.effects.terms == [*plain.effects.terms, "pressure:gravity", "transport:buoyancy",
                                  "pressure:capillary", "transport:capillary-diffusion"]


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(effects=[]), r"\[capillarity\]: the scene gives parameters of effect "
                                     r"'capillarity' but does not call for it; add 'capillarity'"),
    (lambda d: d.pop("capillarity"), "effects: 'capillarity' is called for but the scene has no "
                                     r"\[capillarity\] section"),
    (lambda d: d["capillarity"].pop("entry_pressure"), "capillarity.entry_pressure"),
    (lambda d: d.update(capillarity={"model": "van-genuchten", "alpha": "1e-4 1/Pa", "n": 0.8}),
     "capillarity: .*n"),
    (lambda d: d["capillarity"].update(reference_porosity=0.2), "capillarity.reference_porosity: "
                                                                "only used with Leverett"),
    (lambda d: d["capillarity"].update(leverett=True, reference_porosity=0.0),
     r"capillarity.reference_porosity: 0 is out of range; valid values lie in \(0, 1\]"),
    (lambda d: d["numerics"].update(transport="local-implicit"), "numerics.transport"),
])
def test_capillarity_scene_errors_name_the_key(change, message):
    data = scene(["capillarity"], "5 m", numerics={},
                 wells=[{"name": "I", "type": "injector", "position": [0, 0], "rate": "5 m3/day"},
                        {"name": "P", "type": "producer", "position": [50, 50], "bhp": "100 bar"}])
    change(data)
    with pytest.raises(ValueError, match=message):
        build_setup(case_of(box_model([50, 50]), data))
