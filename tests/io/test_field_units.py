"""Output in oilfield units (``resim run --units field``): every converted variable is the SI
one times its factor, the factors are the scene reader's own units, and the units
attributes say so."""

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from resim.cli import main
from resim.constants import BARREL, FOOT, MILLIDARCY, PSI
from resim.io.field_units import FIELD_UNITS, to_field_units
from resim.scene.units import to_si

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("quantity, dimension, constant", [
    ("1 bbl", "volume", BARREL), ("1 STB", "volume", BARREL), ("1 ft", "length", FOOT),
    ("1 psia", "pressure", PSI), ("1 mD", "permeability", MILLIDARCY)])
def test_the_factors_are_the_scene_readers_units(quantity, dimension, constant):
    assert to_si(quantity, dimension, "test") == pytest.approx(constant, rel=1e-15, abs=0)
    assert constant == {"volume": 0.158987294928, "length": 0.3048,
                        "pressure": 6894.757293168361,
                        "permeability": 9.869232667160128e-16}[dimension]


def test_resim_run_writes_a_field_units_copy(tmp_path, capsys):
    scene = (ROOT / "cases" / "quarter_five_spot.toml").read_text().replace(
        'model = "../models', f'model = "{ROOT}/models').replace(
        'spacing = "10 m"', 'spacing = "60 m"').replace("end_pvi = 1.0", "end_pvi = 0.2")
    (tmp_path / "q.toml").write_text(scene)
    output = tmp_path / "q.nc"
    assert main(["run", str(tmp_path / "q.toml"), "-o", str(output), "--units", "field",
                 "--quiet"]) == 0
    assert f"field units in {tmp_path / 'q_field.nc'}" in capsys.readouterr().out
    with xr.open_dataset(output, engine="h5netcdf") as si, \
            xr.open_dataset(tmp_path / "q_field.nc", engine="h5netcdf") as field:
        assert field.attrs["units_system"].startswith("field")
        checked = 0
        for name, variable in si.variables.items():
            unit = variable.attrs.get("units")
            if unit in FIELD_UNITS:
                target, factor = FIELD_UNITS[unit]
                assert field[name].attrs["units"] == target, name
                np.testing.assert_allclose(field[name].values, si[name].values * factor,
                                           rtol=1e-15, atol=0, err_msg=name)
                checked += 1
            elif name in field.variables and variable.dtype.kind == "f":
                assert np.array_equal(field[name].values, si[name].values, equal_nan=True)
        assert checked >= 20
        # 200 m3/day injected is 1257.9 bbl/day; the producer's BHP 150 bar is 2175.6 psia
        assert -float(field["well_water_rate"][-1, 0]) == pytest.approx(200 / BARREL, rel=1e-9)
        assert float(field["well_bhp"][-1, 1]) == pytest.approx(150e5 / PSI, rel=1e-12)
    (tmp_path / "q_field.nc").write_text("someone else's file")
    assert main(["run", str(tmp_path / "q.toml"), "-o", str(output), "--units", "field",
                 "--quiet"]) == 1
    assert "is not a field-units copy of a resim run" in capsys.readouterr().err
    assert (tmp_path / "q_field.nc").read_text() == "someone else's file"


def test_dimensionless_and_codes_are_unchanged():
    dataset = xr.Dataset({"cut": ("t", [0.5], {"units": "1"}),
                          "control": ("t", np.array([1], np.int32), {"units": "1"}),
                          "p": ("t", [PSI], {"units": "Pa"})})
    field = to_field_units(dataset)
    assert field["cut"].values.tolist() == [0.5] and field["control"].dtype == np.int32
    assert field["p"].values.tolist() == [1.0] and field["p"].attrs["units"] == "psia"
