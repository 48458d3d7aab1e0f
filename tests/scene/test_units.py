"""Unit conversion at the edge (resim.scene.units) and checked TOML values (resim.scene.toml_values)."""

import math

import numpy as np
import pytest

from resim.scene.toml_values import (check_keys, check_range, read_choice, read_flag, read_integer,
                                     read_quantities, read_quantity)
from resim.scene.units import to_si, to_si_array, unit_factor

DAY = 86400.0


@pytest.mark.parametrize("text, dimension, expected", [
    ("100 mD", "permeability", 9.869233e-14),
    ("1 D", "permeability", 9.869233e-13),
    ("2 darcy", "area", 2 * 9.869233e-13),
    ("5 cP", "viscosity", 5e-3),
    ("200 bar", "pressure", 2e7),
    ("500 m3/day", "rate", 500.0 / DAY),
    ("500 m^3/day", "rate", 500.0 / DAY),
    ("30 day", "time", 30 * DAY),
    ("1e-6 day", "time", 1e-6 * DAY),
    ("0.2", "dimensionless", 0.2),
    ("20 %", "dimensionless", 0.2),
    ("40 deg", "angle", 40 * math.pi / 180),
    ("1000 kg/m3", "density", 1000.0),
    ("1e-5 1/bar", "inverse pressure", 1e-10),
    ("10 ft", "length", 3.048),
    ("1e3 m", "length", 1000.0),
])
def test_strings_with_units_convert_to_si(text, dimension, expected):
    assert to_si(text, dimension, "key") == pytest.approx(expected, rel=1e-6, abs=0.0)


def test_numbers_are_taken_as_si():
    assert to_si(2e7, "pressure", "p") == 2e7
    assert to_si(3, "length", "x") == 3.0
    assert isinstance(to_si(3, "length", "x"), float)
    assert to_si(1e-13, "permeability", "k") == 1e-13


def test_a_unit_pint_cannot_parse_names_the_key():
    with pytest.raises(ValueError, match=r"^wells\[1\]\.rate: '500 m3/dya' is not a valid quantity: "):
        to_si("500 m3/dya", "rate", "wells[1].rate")


def test_a_wrong_dimension_names_the_key_and_an_example():
    with pytest.raises(ValueError) as error:
        to_si("5 bar", "viscosity", "fluid.water.viscosity")
    assert str(error.value) == ("fluid.water.viscosity: '5 bar' has dimension of pressure, "
                                "expected viscosity (e.g. '1 cP')")


US_GALLON = 3.785411784e-3        # [m3], exact by definition
FOOT = 0.3048                      # [m], exact
PSI = 6894.757293168361            # [Pa]
BARREL = 42 * US_GALLON            # 0.158987294928 m3
DARCY = 1e-3 * 1e-4 / 101325.0     # [m2]: 1 cP * 1 cm2 / (1 s * 1 atm), 9.869232667e-13


@pytest.mark.parametrize("text, dimension, expected", [
    ("500 bbl/day", "rate", 500 * BARREL / DAY),
    ("1 barrel", "volume", BARREL),
    ("1 STB", "volume", BARREL),
    ("2 Mstb", "volume", 2e3 * BARREL),
    ("1 MMstb", "volume", 1e6 * BARREL),
    ("1 scf", "volume", FOOT ** 3),
    ("1 Mscf", "volume", 1e3 * FOOT ** 3),
    ("3 MMscf/day", "rate", 3e6 * FOOT ** 3 / DAY),
    ("100 psia", "pressure", 100 * PSI),
    ("100 psig", "pressure", 100 * PSI + 101325.0),
    ("0 psig", "pressure", 101325.0),
    ("100 md", "permeability", 100e-3 * DARCY),
    ("5 cp", "viscosity", 5e-3),
])
def test_oilfield_units_convert_to_1e_12(text, dimension, expected):
    # bbl is the oil barrel of 42 US gallons (pint's own is 31.5: '500 bbl/day' was 59.6
    # m3/day instead of 79.5); M is the Roman thousand; psig is above 101325 Pa; md and cp
    # are the engineers' spellings of mD and cP
    assert to_si(text, dimension, "key") == pytest.approx(expected, rel=1e-12, abs=0.0)


@pytest.mark.parametrize("text, dimension, message", [
    ("20 deg", "dimensionless", "'20 deg' is an angle, expected a dimensionless number"),
    ("9**9**9 m3/day", "rate", "is not a valid quantity .expected a rate as a number and a unit"),
    ("2*3 bar", "pressure", "is not a valid quantity"),
    ("bar", "pressure", "is not a valid quantity"),
])
def test_only_a_number_and_a_unit_are_read(text, dimension, message):
    # '9**9**9 m3/day' used to hang the process in pint's arithmetic
    with pytest.raises(ValueError, match=message):
        to_si(text, dimension, "k")


@pytest.mark.parametrize("value, message", [
    (True, "expected a number or a string with units"),
    ([1, 2], "expected a number or a string with units"),
    ("nan bar", "is not a finite pressure"),
    (float("inf"), "is not a finite pressure"),
    ("", "is not a valid quantity"),
])
def test_bad_values_are_refused(value, message):
    with pytest.raises(ValueError, match=f"^initial.pressure: .*{message}"):
        to_si(value, "pressure", "initial.pressure")


def test_implausible_bare_permeability_and_angle_are_refused():
    with pytest.raises(ValueError, match=r"rock\.permeability\.value: a bare number is taken as SI.*'100 mD'"):
        to_si(300, "permeability", "rock.permeability.value")
    with pytest.raises(ValueError, match=r"angle: a bare number is taken as SI.*'30 deg'"):
        to_si(30, "angle", "angle")
    assert to_si(0.5, "angle", "angle") == 0.5


def test_unknown_dimension_lists_the_valid_ones():
    with pytest.raises(ValueError, match="unknown dimension 'speed'; valid dimensions: length, area"):
        to_si(1.0, "speed", "v")


def test_lists_convert_element_by_element():
    np.testing.assert_allclose(to_si_array(["10 m", 20, "0.5 km"], "length", "position"),
                               [10.0, 20.0, 500.0])
    with pytest.raises(ValueError, match=r"^wells\[0\]\.position\[1\]: '20 s' has dimension of time"):
        to_si_array(["10 m", "20 s"], "length", "wells[0].position")
    with pytest.raises(ValueError, match=r"^position: expected a list of values"):
        to_si_array("10 m", "length", "position")


def test_unit_factor():
    assert unit_factor("mD", "permeability", "unit") == pytest.approx(9.869233e-16, rel=1e-6)
    with pytest.raises(ValueError, match="^unit: '1 bar' has dimension of pressure"):
        unit_factor("bar", "permeability", "unit")


def test_unknown_keys_suggest_the_nearest_valid_key():
    with pytest.raises(ValueError, match=r"^fluid\.water\.viscosty: unknown key \(did you mean 'viscosity'\?\); "
                                         r"valid keys in \[fluid\.water\]: density, viscosity$"):
        check_keys({"viscosty": 1}, "fluid.water", {"viscosity", "density"})


def test_missing_required_keys_are_named():
    with pytest.raises(ValueError, match=r"^relperm\.nw: missing required key$"):
        check_keys({"swc": 0.1}, "relperm", {"swc", "nw"}, required=("swc", "nw"))
    with pytest.raises(ValueError, match=r"^schedule\.end: missing required key$"):
        read_quantity({}, "end", "time", "schedule")


def test_readers_check_types():
    table = {"seed": 1.5, "flag": "yes", "layout": "cel", "position": [1, 2, 3]}
    with pytest.raises(ValueError, match=r"^particles\.seed: expected an integer, got 1\.5"):
        read_integer(table, "seed", "particles")
    with pytest.raises(ValueError, match=r"^w\.flag: expected true or false, got 'yes'"):
        read_flag(table, "flag", "w")
    with pytest.raises(ValueError, match=r"^particles\.layout: 'cel' is not valid \(did you mean 'cell'\?\)"):
        read_choice(table, "layout", ("cell", "vertex"), "particles")
    with pytest.raises(ValueError, match=r"^w\.position: expected 2 values, got 3"):
        read_quantities(table, "position", "length", "w", lengths=(2,))
    assert read_quantity(table, "absent", "time", "w", default=None) is None


def test_check_range_names_the_interval():
    assert check_range(0.5, "x", 0.0, 1.0) == 0.5
    with pytest.raises(ValueError, match=r"^numerics\.cfl: 0 is out of range; valid values lie in \(0, 1\]$"):
        check_range(0.0, "numerics.cfl", 0.0, 1.0, lower_open=True)
