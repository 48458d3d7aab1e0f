"""Study parameters (key paths, ranges) and designs: exact values, counts, stratification."""

import numpy as np
import pytest
from scipy import stats

from resim.study.design import assignments
from resim.scene.units import to_si
from resim.study.parameters import Levels, Range, get_value, set_value


def scene():
    return {"fluid": {"oil": {"viscosity": "5 cP"}},
            "wells": [{"name": "I1", "rate": "200 m3/day"}, {"name": "P1", "bhp": "150 bar"}]}


def test_key_paths_enter_tables_and_lists_by_name_or_index():
    data = scene()
    set_value(data, "fluid.oil.viscosity", "3 cP")
    set_value(data, "wells.P1.bhp", "120 bar")
    set_value(data, "wells[0].rate", "400 m3/day")
    set_value(data, "numerics.max_step", "10 day")          # a missing table is created
    assert data["fluid"]["oil"]["viscosity"] == "3 cP"
    assert data["wells"][1]["bhp"] == "120 bar" and data["wells"][0]["rate"] == "400 m3/day"
    assert get_value(data, "numerics.max_step") == "10 day"
    assert get_value(data, "wells.I1.rate") == "400 m3/day"
    assert get_value(data, "nothing.here") is None


@pytest.mark.parametrize("path, message", [
    ("wells.I9.rate", "no entry of 'wells' is named 'I9'; names: 'I1', 'P1'"),
    ("wells[5].rate", "'wells' has 2 entries, no \\[5\\]"),
    ("fluid[0].oil", "'fluid' is not a list"),
    ("fluid..oil", "'' is not a key"),
])
def test_bad_key_paths_are_named(path, message):
    with pytest.raises(ValueError, match=message):
        set_value(scene(), path, 1.0)


def test_range_values_at_probabilities():
    uniform = Range("p", "100 mD", "1 D")             # high in another unit of the same kind
    assert uniform.value_at(0.0) == "100.0 mD" and uniform.value_at(0.5) == "550.0 mD"
    log = Range("p", "1 cP", "100 cP", "loguniform")
    assert float(log.value_at(0.5).split()[0]) == pytest.approx(10.0, rel=1e-14)
    normal = Range("p", 0.1, 0.3, "normal")            # low, high = its 5 % and 95 % quantiles
    assert normal.value_at(0.05) == pytest.approx(0.1, rel=1e-12)
    assert normal.value_at(0.95) == pytest.approx(0.3, rel=1e-12)
    triangle = Range("p", 0.0, 1.0, "triangular", mode=0.25)
    assert triangle.value_at(0.25) == pytest.approx(0.25, rel=1e-12)   # F(mode) = 0.25
    seeds = Range("p", 0, 9, "integer")
    assert [seeds.value_at(u) for u in (0.0, 0.0999, 0.1, 0.9999)] == [0, 0, 1, 9]


def test_a_gauge_pressure_range_is_read_as_the_reader_reads_it():
    gauge = Range("p", "1000 psig", "2000 psig")
    low = float(gauge.value_at(0.0).split()[0])
    assert gauge.value_at(0.0).endswith(" psia")
    assert to_si(gauge.value_at(0.0), "pressure", "p") == pytest.approx(
        to_si("1000 psig", "pressure", "p"), rel=1e-15)
    assert low == pytest.approx(1000 + 14.6959488, rel=1e-9)


@pytest.mark.parametrize("arguments, message", [
    (("p", "10 cP", "1 cP"), "low '10 cP' must be below high '1 cP'"),
    (("p", "1 cP", "3 m"), "not in a unit of the same dimension as low"),
    (("p", "1 cP", 3.0), "needs the unit of low"),
    (("p", 0.0, 1.0, "loguniform"), "needs low > 0"),
    (("p", 0.0, 1.0, "gamma"), "distribution 'gamma' is not valid"),
    (("p", 0.0, 1.0, "triangular"), "needs its 'mode'"),
    (("p", "9**9**9 cP", "1 cP"), "'9\\*\\*9\\*\\*9 cP' is not a valid quantity"),
])
def test_bad_ranges_are_refused(arguments, message):
    with pytest.raises(ValueError, match=message):
        Range(*arguments)


def test_factorial_is_every_combination_first_parameter_slowest():
    chosen = assignments("factorial", [Levels("a", (1, 2)), Levels("b", ("x", "y", "z"))])
    assert chosen == [{"a": 1, "b": "x"}, {"a": 1, "b": "y"}, {"a": 1, "b": "z"},
                      {"a": 2, "b": "x"}, {"a": 2, "b": "y"}, {"a": 2, "b": "z"}]


def test_one_at_a_time_is_the_base_then_each_level_alone():
    chosen = assignments("one-at-a-time", [Levels("a", ("1 cP", "5 cP", "9 cP")),
                                           Levels("b", (1, 2))],
                         base_values={"a": "5 cP", "b": 0})
    assert chosen == [{}, {"a": "1 cP"}, {"a": "9 cP"}, {"b": 1}, {"b": 2}]


def test_latin_hypercube_puts_one_sample_in_every_stratum():
    members = 12
    chosen = assignments("lhs", [Range("a", 0.0, 1.0), Range("b", "1 cP", "2 cP")],
                         members=members, seed=3)
    a = np.array([row["a"] for row in chosen])
    b = np.array([float(row["b"].split()[0]) for row in chosen]) - 1.0
    for values in (a, b):
        assert sorted(np.floor(values * members).astype(int)) == list(range(members))
    assert chosen == assignments("lhs", [Range("a", 0.0, 1.0), Range("b", "1 cP", "2 cP")],
                                 members=members, seed=3)      # the seed reproduces it


def test_sobol_takes_a_power_of_two_and_fills_the_square():
    chosen = assignments("sobol", [Range("a", 0.0, 1.0), Range("b", 0.0, 1.0)], members=16,
                         seed=1)
    points = np.array([[row["a"], row["b"]] for row in chosen])
    # a (t, m, s)-net: every 4 x 4 box of the unit square holds exactly one point
    boxes = {(int(x * 4), int(y * 4)) for x, y in points}
    assert len(boxes) == 16
    assert stats.qmc.discrepancy(points) < 0.01
    with pytest.raises(ValueError, match="power of 2 .* got 12, use 8 or 16"):
        assignments("sobol", [Range("a", 0.0, 1.0)], members=12)


@pytest.mark.parametrize("design, parameters, members, message", [
    ("factorial", [], None, "no parameters"),
    ("factorial", [Range("a", 0.0, 1.0)], None, "takes a list of values"),
    ("lhs", [Levels("a", (1, 2))], 4, "takes a range"),
    ("lhs", [Range("a", 0.0, 1.0)], 0, "needs the number of members"),
    ("list", [], None, "zero members"),
    ("grid", [Levels("a", (1,))], None, "'grid' is not valid"),
])
def test_bad_designs_are_refused(design, parameters, members, message):
    with pytest.raises(ValueError, match=message):
        assignments(design, parameters, members=members)


def test_empty_levels_are_refused():
    with pytest.raises(ValueError, match="no values"):
        Levels("a", ())
