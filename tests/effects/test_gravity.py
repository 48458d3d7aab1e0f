"""Gravity (resim.effects.gravity): hydrostatic states at rest to round-off, counter-current
overturn to the segregated state, strong anisotropy, and only-when-asked."""

import numpy as np
import pytest

from resim.simulator.transport.phase import water_pair_fluxes
from resim.simulator.run import run
from resim.simulator.setup import build_setup
from resim.simulator.state import initial_state
from resim.simulator import stepper
from effect_cases import effect

from effect_cases import box_model, case_of, scene

DAY = 86400.0
ANISOTROPIC = {"type": "anisotropic", "k_max": "1000 mD", "k_min": "1 mD", "angle": "30 deg"}


def rest_case(dimension=2, jitter=0.0, permeability=None, water_saturation=0.1, zones=None):
    upper = [20, 30] if dimension == 2 else [20, 20, 32]
    data = scene(["gravity"], "2 m" if dimension == 2 else "4 m",
                 particles={"spacing": "2 m" if dimension == 2 else "4 m", "jitter": jitter},
                 initial={"water_saturation": water_saturation, **({"zones": zones} if zones else {})})
    return case_of(box_model(upper, permeability), data)


def interval_and_transport(case, days=10.0):
    """(setup, interval, initial saturation, state after ``days`` of transport)."""
    setup = build_setup(case)
    state = initial_state(setup)
    interval = stepper.pressure_interval(setup, state)
    before = state.saturation.copy()
    stepper.advance_to(setup, state, interval, days * DAY, stepper.Timers())
    return setup, interval, before, state


def buoyancy_scale(setup, saturation):
    """Largest possible buoyancy pair flux: max T * max lambda_t * rho_w g * spacing."""
    total = sum(setup.mobility.phases(saturation))
    return setup.pairs.transmissibility.max() * total.max() * 1000 * 9.81 * setup.cloud.spacing


@pytest.mark.parametrize("label, kwargs, tolerance", [
    # measured max |F| / scale: 2.4e-14, 5.6e-15, 6.8e-15, 7.3e-15, 1.2e-14; a face flux sums
    # its stencil (13-20 potentials of ~1e5 Pa), so its round-off is not zero
    ("lattice, oil at rest", {}, 1e-13),
    ("jittered 0.3", {"jitter": 0.3}, 1e-13),
    ("anisotropy 1000 at 30 deg, jittered", {"jitter": 0.25, "permeability": ANISOTROPIC}, 1e-13),
    ("3D jittered", {"dimension": 3, "jitter": 0.2}, 1e-13),
    ("water at rest", {"jitter": 0.25, "water_saturation": 0.9}, 1e-13),
])
def test_a_hydrostatic_column_has_no_flow_to_round_off(label, kwargs, tolerance):
    setup, interval, before, state = interval_and_transport(rest_case(**kwargs))
    flux = interval.transport.operator.total_flux
    assert np.abs(flux).max() <= tolerance * buoyancy_scale(setup, before)
    assert np.array_equal(state.saturation, before)      # not one bit changes
    assert state.steps > 10                             # the transport did step
    # the pressure is the hydrostatic one of the mobile phase: rho g per metre
    density = 1000.0 if kwargs.get("water_saturation") == 0.9 else 700.0
    height = -effect(setup, "gravity").gravity_potential / 9.80665
    slope = np.polyfit(height, interval.pressure, 1)[0]
    assert slope == pytest.approx(-density * 9.80665, rel=1e-12)


def test_a_segregated_column_stays_at_rest():
    # water (S = 1 - Sor) below 15 m, oil (S = Swc) above, on a jittered cloud: each phase
    # is at rest in its own potential and immobile in the other's zone
    zones = [{"lower": [0, 0], "upper": [20, 15], "water_saturation": 0.9}]
    setup, interval, before, state = interval_and_transport(rest_case(jitter=0.25, zones=zones))
    # measured 1.1e-14 and 2.1e-13 (after 10 days): the interface faces keep 1e-15 of their
    # mean mobility (PAIR_FLOOR) so that the two zones' pressures stay coupled
    assert np.abs(interval.transport.operator.total_flux).max() <= 1e-13 * buoyancy_scale(setup, before)
    assert np.abs(state.saturation - before).max() <= 1e-12


def overturn(days=600.0):
    """Water (0.9) over oil (0.1) in a 10 m x 20 m cross-section, closed: it overturns."""
    data = scene(["gravity"], "2 m", end=f"{days} day", report=f"{days / 6} day",
                 initial={"water_saturation": 0.1,
                          "zones": [{"lower": [0, 10], "upper": [10, 20], "water_saturation": 0.9}]})
    model = box_model([10, 20], {"type": "constant", "value": "1000 mD"})
    return run(case_of(model, data), return_summary=True)


@pytest.fixture(scope="module")
def overturned():
    return overturn()


def layer_means(dataset, k):
    heights = dataset["y"].values
    levels = np.unique(heights)
    saturation = dataset["water_saturation"].values[k]
    return levels, np.array([saturation[heights == level].mean() for level in levels])


def test_heavy_over_light_overturns_to_the_segregated_state(overturned):
    dataset, summary = overturned
    levels, start = layer_means(dataset, 0)
    levels, end = layer_means(dataset, -1)
    assert np.allclose(start, np.where(levels > 10, 0.9, 0.1))
    # the interface (S = 0.5 crossing) ends at the height the volumes give: 10 m
    # (water volume 0.9 * 10 + 0.1 * 10 = 10 m of S = 0.9 under S = 0.1); measured 10.017 m
    k = int(np.flatnonzero(end < 0.5)[0])
    crossing = levels[k - 1] + (levels[k] - levels[k - 1]) * (end[k - 1] - 0.5) / (end[k - 1] - end[k])
    assert crossing == pytest.approx(10.0, abs=0.05)
    # fully segregated: layer means 0.886-0.897 below the interface, 0.102-0.126 above
    # (the last bit drains slowly: Corey mobilities vanish at the residual saturations)
    assert np.all(end[levels < 10] > 0.88) and np.all(end[levels > 10] < 0.13)
    assert np.all(end[levels > 12] < 0.11)
    # water volume is conserved to round-off (measured 2.9e-16 of the pore volume)
    assert np.abs(dataset["water_volume_balance_relative"].values).max() < 1e-13
    assert summary.failures == 0


def test_the_overturn_is_counter_current_and_gravity_limits_the_step(overturned):
    dataset, summary = overturned
    levels, early = layer_means(dataset, 1)
    # after 100 days water has gone down and oil up at the same time: the top layer is
    # oil-rich and the bottom layer water-rich
    assert early[-1] < 0.2 and early[0] > 0.8
    assert summary.limit_counts.get("gravity", 0) > 0.9 * summary.steps
    assert set(dataset["limiting_effect"].values[1:]) <= {0, 2}
    assert "pressure:gravity" in dataset.attrs["terms"].split(",")


def reference_water_fluxes(rows, cols, total, transmissibility, psi, lam_w, lam_o):
    """Numpy twin: try the four upwind choices, keep the one consistent with the signs."""
    out = np.zeros(rows.size)
    for k, (i, j) in enumerate(zip(rows, cols)):
        a = transmissibility[k] * (psi[i] - psi[j])
        found = []
        for water_side in (i, j):
            for oil_side in (i, j):
                lw, lo = lam_w[water_side], lam_o[oil_side]
                water_dir = total[k] - lo * a
                oil_dir = total[k] + lw * a
                if ((water_dir > 0) == (water_side == i)) and ((oil_dir > 0) == (oil_side == i)):
                    found.append(lw / (lw + lo) * (total[k] - lo * a) if lw + lo > 0 else 0.0)
        assert len(found) == 1, "exactly one consistent upwind choice"
        out[k] = found[0]
    return out


def test_phase_potential_upwind_kernel_matches_its_twin():
    rng = np.random.default_rng(4)
    n, pairs = 30, 400
    rows = rng.integers(0, n - 1, pairs)
    cols = np.minimum(rows + 1 + rng.integers(0, 5, pairs), n - 1)
    total = rng.normal(size=pairs) * 1e-3 * (rng.random(pairs) < 0.8)
    transmissibility = rng.random(pairs) * 1e-6
    psi = rng.normal(size=n) * 1e3
    lam_w = rng.random(n) * 500 * (rng.random(n) < 0.8)
    lam_o = rng.random(n) * 300 * (rng.random(n) < 0.8) + 1e-3
    ours = np.empty(pairs)
    water_pair_fluxes(rows, cols, total, transmissibility, psi, lam_w, lam_o, ours)
    twin = reference_water_fluxes(rows, cols, total, transmissibility, psi, lam_w, lam_o)
    assert np.allclose(ours, twin, rtol=1e-14, atol=1e-300)


def test_counter_current_pair_moves_water_down_and_oil_up():
    # particle 0 above particle 1, no total flux: water goes 0 -> 1, as much oil 1 -> 0
    rows, cols = np.array([0]), np.array([1])
    psi = np.array([-1000.0, 0.0])        # psi = (rho_w - rho_o) g.x: lower above
    out = np.empty(1)
    water_pair_fluxes(rows, cols, np.zeros(1), np.ones(1), psi, np.array([2.0, 0.0]),
                      np.array([0.0, 3.0]), out)
    # G = lw lo / (lw + lo) = 2 * 3 / 5 = 1.2; flux = G * T * (psi_1 - psi_0) = 1200
    assert out[0] == pytest.approx(1200.0, rel=1e-15)


def test_gravity_with_strong_anisotropy_stays_bounded():
    # a water flood of a cross-section with 1000:1 anisotropy at 30 deg and gravity
    # (1 pore volume injected; measured: S in [0.589, 0.681] at the end, balance 9.3e-14,
    # 5920 steps, no retries; the meshless operator's rate imbalance absorbed by the
    # producer is 15% with this anisotropy)
    data = scene(["gravity"], "5 m", end="100 day", report="25 day",
                 particles={"spacing": "5 m", "jitter": 0.2},
                 wells=[{"name": "I", "type": "injector", "position": [12.5, 7.5],
                         "rate": "10 m3/day"},
                        {"name": "P", "type": "producer", "position": [87.5, 42.5],
                         "bhp": "100 bar"}])
    dataset, summary = run(case_of(box_model([100, 50], ANISOTROPIC), data), return_summary=True)
    saturation = dataset["water_saturation"].values
    assert saturation.min() >= 0.1 - 1e-10 and saturation.max() <= 0.9 + 1e-10
    assert saturation[-1].max() > 0.5                  # water did enter
    assert np.abs(dataset["water_volume_balance_relative"].values).max() < 1e-12
    assert summary.failures == 0


def test_a_scene_without_gravity_builds_no_gravity_term(monkeypatch):
    import resim.effects.gravity as gravity

    def refuse(*args, **kwargs):
        raise AssertionError("gravity code ran in a scene without gravity")

    monkeypatch.setattr(gravity.Gravity, "__init__", refuse)
    import resim.simulator.pressure_equation as pressure_terms
    import resim.simulator.setup as simulation_setup
    import resim.simulator.transport as transport
    import resim.simulator.transport.phase as phase
    for module, name in ((simulation_setup, "pair_list"), (transport, "PhaseTransport"),
                         (phase, "phase_operator"), (phase, "advance_phases"),
                         (pressure_terms, "upwind_face_mobilities")):
        monkeypatch.setattr(module, name, refuse)     # no effect code, no phase form
    data = scene([], "5 m", end="20 day", report="10 day",
                 wells=[{"name": "I", "type": "injector", "position": [0, 0], "rate": "5 m3/day"},
                        {"name": "P", "type": "producer", "position": [50, 50], "bhp": "100 bar"}])
    case = case_of(box_model([50, 50]), data)
    setup = build_setup(case)
    assert setup.pairs is None and not setup.effects.phase_form
    dataset = run(case)
    assert dataset.attrs["effects"] == ""
    assert dataset.attrs["terms"] == "pressure:darcy,transport:upwind"


def test_adding_gravity_adds_exactly_its_terms():
    wells = [{"name": "I", "type": "injector", "position": [0, 0], "rate": "5 m3/day"},
             {"name": "P", "type": "producer", "position": [50, 50], "bhp": "100 bar"}]
    plain = build_setup(case_of(box_model([50, 50]), scene([], "5 m", wells=wells)))
    heavy = build_setup(case_of(box_model([50, 50]), scene(["gravity"], "5 m", wells=wells)))
    added = [term for term in heavy.effects.terms if term not in plain.effects.terms]
    assert added == ["pressure:gravity", "transport:buoyancy"]
    assert plain.effects.terms == heavy.effects.terms[:2]


def test_a_restart_with_gravity_and_capillarity_continues_like_the_continuous_run(tmp_path):
    # report-time pressure updates take self-consistent upwind directions, so the restart
    # solves the same system; measured max |dS| 2.0e-15 at the end
    from resim.scene.reader import load_case
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "cases" / "cross_section_waterflood.toml"

    def shortened(end_pvi):
        case = load_case(path)
        case.particles.spacing, case.schedule.end_pvi = 6.0, end_pvi
        return case

    continuous = run(shortened(0.2), tmp_path / "full.nc")
    run(shortened(0.1), tmp_path / "part.nc")
    restarted = run(shortened(0.2), tmp_path / "part.nc", restart=True)
    assert restarted.sizes["time"] == continuous.sizes["time"]
    assert np.abs(restarted["water_saturation"].values[-1]
                  - continuous["water_saturation"].values[-1]).max() < 1e-12


def test_a_pressure_face_with_gravity_is_hydrostatic():
    # an oil column at rest beside a vertical pressure face: the face holds its pressure at
    # its top and the oil's hydrostatic pressure below (measured max |F| 3.8e-18 m3/s, 1.1e-12
    # of the buoyancy scale: the round-off of 100 bar; a uniform face pressure drove
    # 1.7 m3/day through the face of a 120 m3 column)
    data = scene(["gravity"], "2 m",
                 boundary=[{"face": "xmax", "type": "pressure", "pressure": "100 bar"}])
    setup, interval, before, state = interval_and_transport(case_of(box_model([20, 30]), data))
    assert np.abs(interval.transport.operator.total_flux).max() <= 1e-11 * buoyancy_scale(setup, before)
    assert interval.transport.external_outflow.sum() < 1e-15
    assert np.array_equal(state.saturation, before)
    face = setup.fixed_pressure
    top = face & (setup.cloud.points[:, 1] == setup.cloud.points[face, 1].max())
    assert np.allclose(interval.pressure[top], 100e5, rtol=1e-14)


def test_gravity_with_pressure_dependence_scales_the_buoyancy_too():
    # k(p) = k0 exp(c (p - p0)) with the factor ~ e everywhere must overturn like k0 e
    # (measured max |dS| 9.6e-4 against it, 0.25 against k0, after 50 days)
    def overturn_with(effects, permeability, **sections):
        data = scene(effects, "2 m", end="100 day", report="50 day",
                     initial={"water_saturation": 0.1, "zones": [
                         {"lower": [0, 10], "upper": [10, 20], "water_saturation": 0.9}]},
                     **sections)
        model = box_model([10, 20], {"type": "constant", "value": permeability})
        return run(case_of(model, data))["water_saturation"].values[1]

    plain = overturn_with(["gravity"], "1000 mD")
    scaled = overturn_with(["gravity"], f"{1000 * np.e} mD")
    dependent = overturn_with(["gravity", "pressure-dependence"], "1000 mD", pressure_dependence={
        "permeability_coefficient": "1e-7 1/Pa", "reference_pressure": "1 Pa",
        "method": "picard"})           # closed: the mean pressure stays the initial 100 bar,
                                       # so c (p - p0) ~ 1
    assert np.abs(dependent - scaled).max() < 0.005
    assert np.abs(dependent - plain).max() > 0.1
