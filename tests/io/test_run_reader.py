"""The lazy reader of run files: the same Dataset as open_results (and xarray), read on
demand, the file closed with the Dataset."""

from pathlib import Path

import h5py
import numpy as np
import pytest
import xarray as xr

import resim
from resim.io.netcdf import open_results
from resim.io.run_reader import read_run

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    case = resim.load_case(ROOT / "cases" / "quarter_five_spot.toml")
    case.particles.spacing = 60.0
    case.schedule.end_pvi = 0.3
    path = tmp_path_factory.mktemp("reader") / "run.nc"
    resim.run(case, path)
    return path


def test_lazily_read_it_is_the_same_dataset(run_file):
    eager = open_results(run_file)
    with read_run(run_file) as lazy:
        assert lazy["water_saturation"].chunks is not None       # dask, not read yet
        xr.testing.assert_identical(lazy.load(), eager)
    with xr.open_dataset(run_file, engine="h5netcdf") as reference:
        xr.testing.assert_identical(read_run(run_file, lazy=False), reference.load())


def test_closing_the_dataset_closes_the_file(run_file):
    dataset = read_run(run_file)
    assert np.isfinite(float(dataset["pressure"][-1].mean()))
    dataset.close()
    with h5py.File(run_file, "a"):            # opens for writing: nothing holds it
        pass


def test_a_file_that_is_not_a_run_is_refused(tmp_path):
    (tmp_path / "x.nc").write_text("not hdf5")
    with pytest.raises(ValueError, match="not a resim run file"):
        read_run(tmp_path / "x.nc")
