"""What a run file says of its wells and saturation end points: its own variables first,
then its scene text, else nothing (never a guess)."""

import numpy as np
import pytest
import xarray as xr

from resim.io.run_info import INJECTOR, PRODUCER, saturation_range, vertical_axis, well_sites


def run(scene="", wells=("A", "B"), cumulative_water=((0.0, 0.0), (-5.0, 3.0)), **variables):
    dataset = xr.Dataset(
        {"well_cumulative_water": (("time", "well"), np.array(cumulative_water)),
         **{name: ("well", values) for name, values in variables.items()}},
        coords={"well": list(wells), "x": ("particle", [0.0, 1.0]),
                "y": ("particle", [0.0, 1.0])})
    dataset.attrs["scene"] = scene
    return dataset


def test_table_end_points_follow_the_table_rule():
    scene = """[relperm]
model = "table"
sw = [0.1, 0.2, 0.5, 0.7, 0.9]
krw = [0.0, 0.0, 0.2, 0.6, 0.6]
kro = [1.0, 0.8, 0.2, 0.0, 0.0]
"""
    assert saturation_range(run(scene)) == pytest.approx((0.2, 0.7), abs=1e-15)


@pytest.mark.parametrize("relperm, expected", [
    ('swc = 0.1\nsor = "0.15"', (0.1, 0.85)),
    ('swc = 0.6\nsor = 0.5', None),                 # no mobile range
    ('swc = "10 %"\nsor = 0.1', None),              # not a plain number: not guessed
    ('sor = 0.1', None),
])
def test_corey_end_points(relperm, expected):
    result = saturation_range(run(f'[relperm]\nmodel = "corey"\n{relperm}\n'))
    assert result == (pytest.approx(expected, abs=1e-15) if expected else None)


def test_stored_variables_come_before_the_scene():
    scene = """[[wells]]
name = "A"
type = "producer"
position = ["1 km", 2]
[[wells]]
name = "B"
type = "injector"
position = ["3 m", "4 m"]
"""
    from_scene = well_sites(run(scene))
    assert [(s.name, s.kind) for s in from_scene] == [("A", PRODUCER), ("B", INJECTOR)]
    assert from_scene[0].position.tolist() == [1000.0, 2.0]
    stored = well_sites(run(scene, well_type=["injector", "producer"], well_x=[5.0, 6.0],
                            well_y=[7.0, 8.0]))
    assert [(s.kind, s.position.tolist()) for s in stored] == [(INJECTOR, [5.0, 7.0]),
                                                              (PRODUCER, [6.0, 8.0])]


def test_without_a_scene_the_kind_comes_from_the_rates_and_there_is_no_position():
    sites = well_sites(run("", wells=("I", "P", "Q", "R"),
                           cumulative_water=((0.0, 0.0, 0.0, 0.0), (-5.0, 3.0, 0.0, np.nan)),
                           ))
    assert [(s.kind, s.position) for s in sites] == [(INJECTOR, None), (PRODUCER, None),
                                                     (None, None), (None, None)]
    dry = run("", wells=("P",), cumulative_water=((0.0,), (0.0,)))
    dry["well_cumulative_oil"] = (("time", "well"), np.array([[0.0], [2.0]]))
    assert well_sites(dry)[0].kind == PRODUCER      # oil before water breaks through
    assert well_sites(run('[[wells]]\nname = "A"\nposition = ["2 bar", 1]\n'))[0].position \
        is None


def test_vertical_axis_only_when_stored_and_a_coordinate():
    dataset = run()
    assert vertical_axis(dataset) is None
    dataset.attrs["vertical_axis"] = "y"
    assert vertical_axis(dataset) == "y"
    dataset.attrs["vertical_axis"] = "z"            # not a coordinate of this 2D file
    assert vertical_axis(dataset) is None
