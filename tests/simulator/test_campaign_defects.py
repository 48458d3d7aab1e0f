"""Defects the fault and bad-input campaign (benchmarks/fault_campaign.py) found, each
silently wrong, hanging or a raw traceback before; each must now be refused with the key or
give the physical answer."""

import os
from pathlib import Path

import numpy as np
import pytest

import resim
from resim.io.guard import check_output_path
from resim.scene.reader import load_case

CASES = Path(__file__).resolve().parents[2] / "cases"
DAY = 86400.0


def quarter(spacing=40.0, end_pvi=0.1):
    case = load_case(CASES / "quarter_five_spot.toml")
    case.particles.spacing, case.schedule.end_pvi = spacing, end_pvi
    return case


def test_a_hard_link_to_the_scene_is_not_an_output(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text("x = 1")
    os.link(scene, tmp_path / "link.nc")
    with pytest.raises(resim.OutputError, match="is an input of this run"):
        check_output_path(tmp_path / "link.nc", [scene])


def test_a_trailing_slash_names_a_directory_not_a_file(tmp_path):
    # before: -o newdir/ wrote a file called newdir
    with pytest.raises(resim.OutputError, match="names a directory"):
        check_output_path(f"{tmp_path}/newdir/")
    with pytest.raises(TypeError, match="output: expected a file path"):
        check_output_path(5)


@pytest.mark.parametrize("edit, error, message", [
    (lambda c: setattr(c, "model", None), TypeError, "case.model: expected a ReservoirModel"),
    (lambda c: c.effects.update(gravity=None), TypeError, r"case.effects\['gravity'\]"),
    (lambda c: setattr(c.initial, "pressure", float("nan")), ValueError,
     "initial.pressure: nan is not a finite number"),
    (lambda c: setattr(c.numerics, "cfl", float("nan")), ValueError, "numerics.cfl"),
    (lambda c: setattr(c.schedule, "end_pvi", float("inf")), ValueError, "schedule.end_pvi"),
    (lambda c: setattr(c.wells[0], "rate", "200"), TypeError, r"wells\[0\].rate: expected a "
                                                               "number"),
    (lambda c: setattr(c.wells[1], "bhp", float("nan")), ValueError, r"wells\[1\].bhp"),
    (lambda c: setattr(c.wells[0], "skin", 1e30), ValueError, r"wells\[0\].skin"),
    (lambda c: setattr(c.model.geometry, "thickness", 0.0), ValueError, "geometry.thickness"),
    (lambda c: setattr(c.model.geometry, "thickness", 1e31), ValueError, "geometry.thickness"),
    (lambda c: setattr(c.particles, "spacing", None), TypeError, "particles.spacing"),
])
def test_a_case_edited_into_nonsense_is_refused_with_the_key(edit, error, message):
    # before: AttributeError / TypeError from inside the set-up, a NaN loop, or a hang
    case = quarter()
    edit(case)
    with pytest.raises(error, match=message):
        resim.run(case)


def test_wrong_argument_types_are_named():
    with pytest.raises(TypeError, match="load_case: expected the path of a scene file"):
        load_case(5)
    with pytest.raises(TypeError, match="run: expected a resim.Case or a scene path"):
        resim.run(None)


def test_binary_and_complex_inputs_are_named(tmp_path):
    (tmp_path / "scene.toml").write_bytes(b"\x89HDF\r\n\x1a\n\xff\xfe")
    with pytest.raises(ValueError, match="not a text .TOML. scene file"):
        load_case(tmp_path / "scene.toml")
    from resim.scene.property_fields import _load_grid_values

    np.save(tmp_path / "k.npy", np.ones((4, 4)) * (1 + 1j))
    with pytest.raises(ValueError, match="is complex"):
        _load_grid_values(tmp_path / "k.npy", "rock.permeability.path", 2)
    (tmp_path / "empty.npy").write_bytes(b"")
    with pytest.raises(ValueError, match="is not a readable .npy array"):
        _load_grid_values(tmp_path / "empty.npy", "rock.permeability.path", 2)


def test_a_closed_reservoir_keeps_its_initial_mean_pressure():
    # before: the pressure of a closed (gravity-driven) reservoir had zero mean, and went
    # negative at the top (-0.81 bar in gravity_segregation at 2 m)
    case = load_case(CASES / "gravity_segregation.toml")
    case.particles.spacing = 2.0
    case.schedule.end = case.schedule.report_every
    dataset = resim.run(case)
    volume = dataset["volume"].values
    mean = dataset["pressure"].values @ volume / volume.sum()
    # measured: 100.677 bar at both records (the initial 100 bar at the top plus the head)
    assert np.allclose(mean, mean[0], rtol=1e-12)
    assert 100e5 < mean[0] < 102e5
    assert dataset["pressure"].values.min() > 99e5


def test_a_rate_producer_without_a_limit_stops_at_one_atmosphere():
    # before: a compressible producer without bhp_limit drew the reservoir to -102 bar
    case = load_case(CASES / "compressible_depletion.toml")
    case.particles.spacing = 60.0
    case.wells[0].bhp_limit = None
    case.wells[0].rate *= 4
    case.schedule.end, case.schedule.report_every = 600 * DAY, 100 * DAY
    dataset = resim.run(case)
    assert dataset["well_control"].values[-1, 0] == 1                     # BHP
    assert dataset["well_bhp"].values[-1, 0] == pytest.approx(101325.0)
    assert dataset["pressure"].values.min() > 0


def test_a_pressure_below_zero_stops_the_run_with_the_cause():
    from resim.simulator.errors import NonPhysicalError
    from resim.simulator.pressure_update import _check_positive
    from resim.simulator.setup import build_setup

    setup = build_setup(quarter())
    pressure = np.full(setup.cloud.n_particles, 150e5)
    pressure[7] = -2e5
    with pytest.raises(NonPhysicalError, match=r"at t = 3 day the pressure falls to -2 bar at "
                                               r"particle 7 \[20.0, 300.0\] m"):
        _check_positive(setup, pressure, 3 * DAY)
    _check_positive(setup, np.abs(pressure), 3 * DAY)


def test_a_negative_reference_pressure_is_refused():
    from resim.effects.pressure_dependence import PressureDependenceParameters

    with pytest.raises(ValueError, match="reference_pressure: -10000000.0 is not a positive"):
        PressureDependenceParameters(-1e7, 1e-8).validate()


def test_an_empty_npy_field_and_an_absurd_wellbore_are_refused(tmp_path):
    from resim.scene.property_fields import _load_grid_values

    np.save(tmp_path / "empty.npy", np.zeros((0, 0)))
    with pytest.raises(ValueError, match=r"expected a non-empty 2-dimensional numeric array"):
        _load_grid_values(tmp_path / "empty.npy", "rock.permeability.path", 2)
    case = quarter()
    case.wells[0].radius = 50.0                        # a units mistake (50 mm?)
    with pytest.raises(ValueError, match=r"wells\[0\].radius: 50 is out of range"):
        resim.run(case)
