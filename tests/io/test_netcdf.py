import numpy as np
import pytest
import xarray as xr

from resim.io.netcdf import (MISSING_INTEGER, RECORD_VARIABLES, STATIC_VARIABLES, TimeSeriesWriter,
                          open_results, read_last_state)
from resim.io.well_series import STEP_VARIABLES

N_PARTICLES, WELLS = 6, ["INJ", "PROD"]
DAY = 86400.0


def positions(dimension=2):
    return np.random.default_rng(1).random((N_PARTICLES, dimension))


def make_writer(path, dimension=2, **kwargs):
    return TimeSeriesWriter(path, positions(dimension), WELLS,
                            global_attrs={"scene": "[grid]\nnx = 3\n", "resim_version": "0.1.0",
                                          "scheme": "consistent", "effects": ["wells"],
                                          "terms": 2},
                            particle_attrs={"volume": np.full(N_PARTICLES, 0.5),
                                            "porosity": np.full(N_PARTICLES, 0.2)},
                            connections=CONNECTIONS, **kwargs)


CONNECTIONS = {"connection_well": np.array([0, 1, 1]), "connection_particle": np.array([0, 3, 4]),
               "connection_index": np.array([1e-12, 2e-12, 3e-12]),
               "connection_length": np.array([10.0, 10.0, 10.0])}
"""One connection of the first well, two of the second."""


def record(k):
    """A full record whose values depend on the record number ``k``."""
    return {
        "pressure": 1e7 + k + np.arange(N_PARTICLES),
        "water_saturation": np.full(N_PARTICLES, 0.1 * k),
        "well_water_rate": np.array([-1e-3, 5e-4 * k]), "well_oil_rate": np.array([0.0, 1e-3]),
        "well_bhp": np.array([2e7, 1e7]), "well_water_cut": np.array([np.nan, 0.3 * k]),
        "well_cumulative_water": np.array([-86.4 * k, 43.2 * k]),
        "well_cumulative_oil": np.array([0.0, 86.4 * k]), "well_control": np.array([0, 1]),
        "pvi": 0.01 * k, "water_volume_balance": 1e-9, "water_volume_balance_relative": 1e-12,
        "field_oil_rate": 1e-3, "field_water_rate": 5e-4 * k, "field_water_cut": 0.3 * k,
        "cumulative_oil": 86.4 * k, "recovery_factor": 0.02 * k,
        "cumulative_water_injected": 86.4 * k, "pressure_solves": 10 * k, "time_steps": 10 * k,
        "nonlinear_iterations": 0, "step_nonlinear_iterations": k, "water_released": 0.5 * k,
        "limiting_effect": k % 4, "conservation_error": 1e-15 * k,
        "interval_start_time": 0.5 * k * DAY, "interval_water_saturation": np.full(N_PARTICLES, 0.2),
        "interval_upwind_pressure": np.full(N_PARTICLES, 1e7),
        "interval_well_cumulative_water": np.array([-43.2 * k, 21.6 * k]),
        "interval_well_cumulative_oil": np.array([0.0, 43.2 * k]),
        "interval_well_control": np.array([0, 1]), "interval_water_injected": 43.2 * k,
        "interval_water_produced": 1.5 * k, "interval_water_released": 0.25 * k,
        "interval_cumulative_oil": 43.2 * k, "interval_time_steps": 5 * k,
        "interval_pressure_solves": 5 * k, "interval_nonlinear_iterations": 0,
        "connection_rate": np.array([-1e-3, 5e-4, 5e-4 * k]),
        "connection_water_rate": np.array([-1e-3, 0.0, 5e-4 * k]),
    }


def test_round_trip_values_units_and_dimensions(tmp_path):
    path = tmp_path / "run.nc"
    writer = make_writer(path)
    for k in range(3):
        writer.append(k * DAY, record(k))
        with xr.open_dataset(path, engine="h5netcdf") as dataset:  # readable after every append
            assert dataset.sizes["time"] == k + 1
            assert np.allclose(dataset["pressure"].values[k], record(k)["pressure"])
    dataset = open_results(path)
    assert dict(dataset.sizes) == {"time": 3, "particle": N_PARTICLES, "well": 2,
                                   "connection": 3, "well_step": 0}
    for name, values in CONNECTIONS.items():
        assert np.array_equal(dataset[name].values, values) and dataset[name].dims == \
            ("connection",)
    assert np.allclose(dataset["time"].values, [0, DAY, 2 * DAY])
    assert list(dataset["well"].values) == WELLS
    assert np.allclose(dataset["x"].values, positions()[:, 0])
    assert "z" not in dataset.variables
    for name, spec in RECORD_VARIABLES.items():
        assert dataset[name].dims == spec.dimensions
        expected = np.array([record(k)[name] for k in range(3)])
        assert np.allclose(dataset[name].values, expected, equal_nan=True), name
    assert dataset["well_control"].dtype.kind == "i"
    # a 2-D model's particles carry its thickness: bulk volumes are m3 there too
    assert dataset["volume"].attrs["units"] == "m3"
    assert dataset["pressure"].attrs["units"] == "Pa"
    assert dataset["time"].attrs["units"] == "s"
    for name, variable in dataset.variables.items():
        assert {"units", "long_name"} <= set(variable.attrs), name
    assert dataset.attrs["scene"] == "[grid]\nnx = 3\n"
    assert dataset.attrs["effects"] == "['wells']" and dataset.attrs["terms"] == "2"


def test_three_dimensional_positions_give_z(tmp_path):
    TimeSeriesWriter(tmp_path / "run.nc", positions(3), [])
    dataset = open_results(tmp_path / "run.nc")
    assert np.allclose(dataset["z"].values, positions(3)[:, 2])
    assert dataset.sizes["well"] == 0 and dataset.sizes["time"] == 0


def test_missing_entries_are_filled(tmp_path):
    writer = make_writer(tmp_path / "run.nc")
    writer.append(0.0, {"pressure": np.ones(N_PARTICLES), "pvi": 0.0})
    dataset = open_results(tmp_path / "run.nc")
    assert np.isnan(dataset["water_saturation"].values).all()
    assert (dataset["time_steps"].values == MISSING_INTEGER).all()


def test_reopen_continues_and_read_last_state(tmp_path):
    path = tmp_path / "run.nc"
    writer = make_writer(path)
    writer.append(0.0, record(0))
    writer.append(DAY, record(1))
    reopened = TimeSeriesWriter.reopen(path)
    assert (reopened.n_particles, reopened.n_wells, reopened.n_records) == (N_PARTICLES, 2, 2)
    reopened.append(2 * DAY, record(2))
    time, state, n_records = read_last_state(path)
    assert (time, n_records) == (2 * DAY, 3)
    assert set(state) == set(RECORD_VARIABLES)
    assert np.allclose(state["pressure"], record(2)["pressure"])
    assert state["time_steps"] == 20
    with pytest.raises(ValueError, match="report times must increase"):
        reopened.append(2 * DAY, record(3))


def test_empty_file_has_no_last_state(tmp_path):
    make_writer(tmp_path / "run.nc")
    assert read_last_state(tmp_path / "run.nc") == (None, {}, 0)


def test_unknown_and_misshapen_record_entries_raise(tmp_path):
    writer = make_writer(tmp_path / "run.nc")
    with pytest.raises(ValueError, match="unknown record variables \\['oil_saturation'\\]"):
        writer.append(0.0, {"oil_saturation": np.zeros(N_PARTICLES)})
    with pytest.raises(ValueError, match="pressure must have shape \\(6,\\)"):
        writer.append(0.0, {"pressure": np.zeros(N_PARTICLES + 1)})
    with pytest.raises(ValueError, match="well_control must hold integers"):
        writer.append(0.0, {"well_control": np.array([0.5, 1])})
    assert writer.n_records == 0  # nothing was written by the failed appends


def test_constructor_validation(tmp_path):
    path = tmp_path / "run.nc"
    with pytest.raises(ValueError, match="unknown particle attribute 'volumes'"):
        TimeSeriesWriter(path, positions(), WELLS, particle_attrs={"volumes": np.ones(6)})
    with pytest.raises(ValueError, match="porosity must have shape"):
        TimeSeriesWriter(path, positions(), WELLS, particle_attrs={"porosity": np.ones(5)})
    with pytest.raises(ValueError, match="unique"):
        TimeSeriesWriter(path, positions(), ["P", "P"])
    with pytest.raises(ValueError, match="particle_positions"):
        TimeSeriesWriter(path, np.zeros((3, 4)), WELLS)
    make_writer(path)
    with pytest.raises(FileExistsError, match="overwrite=True"):
        make_writer(path)
    make_writer(path, overwrite=True)


def test_static_variable_table_is_complete():
    for spec in list(RECORD_VARIABLES.values()) + list(STATIC_VARIABLES.values()):
        assert spec.units and spec.long_name


def test_an_interrupted_append_is_ignored_and_overwritten(tmp_path):
    import h5netcdf

    path = tmp_path / "run.nc"
    writer = make_writer(path)
    writer.append(0.0, record(0))
    writer.append(DAY, record(1))
    with h5netcdf.File(path, "a") as f:  # a crash after extending, before writing the time
        f.resize_dimension("time", 3)
    writer = TimeSeriesWriter.reopen(path)        # the next process (a restart)
    assert read_last_state(path)[2] == 2 and writer.n_records == 2
    writer.append(2 * DAY, record(2))
    dataset = open_results(path)
    assert dataset.sizes["time"] == 3 and dataset["time"].values[-1] == 2 * DAY


def time_extended_lengths(path, dimension="time"):
    """Length along ``dimension`` (``time`` or ``well_step``) of every dataset that extends
    along it, as HDF5 stores them."""
    import h5py

    steps = {*STEP_VARIABLES, "well_step"}
    with h5py.File(path, "r") as f:
        return {name: dataset.shape[0] for name, dataset in f.items()
                if isinstance(dataset, h5py.Dataset) and dataset.maxshape[:1] == (None,) and
                (name in steps) == (dimension == "well_step") and
                name not in ("well", "connection")}    # size-0 dimensions are resizable too


def test_every_record_variable_has_the_time_dimensions_length(tmp_path):
    """Appends write HDF5 directly: every time-extended dataset (record variables, checksum,
    the time scale) is resized together, so the unlimited dimension's size is the same for
    netCDF-4 readers (the longest variable), h5netcdf and xarray (the scale)."""
    import h5netcdf

    path = tmp_path / "run.nc"
    writer = make_writer(path)
    for k in range(4):
        writer.append(k * DAY, record(k))
    lengths = time_extended_lengths(path)
    assert set(lengths) == {*RECORD_VARIABLES, "record_checksum", "time"}
    assert set(lengths.values()) == {4}
    with h5netcdf.File(path, "r") as f:
        assert f.dimensions["time"].size == 4 and f.dimensions["time"].isunlimited()
    assert open_results(path).sizes["time"] == 4


def test_an_append_interrupted_after_extending_every_variable_is_cut_back(tmp_path):
    import h5py

    path = tmp_path / "run.nc"
    writer = make_writer(path)
    writer.append(0.0, record(0))
    writer.append(DAY, record(1))
    with h5py.File(path, "a") as f:      # killed after extending by three, before the times
        for name in time_extended_lengths(path):
            f[name].resize(5, axis=0)
    writer = TimeSeriesWriter.reopen(path)
    assert writer.n_records == 2
    writer.append(2 * DAY, record(2))
    assert set(time_extended_lengths(path).values()) == {3}
    time, state, n_records = read_last_state(path)          # checksum verified
    assert (time, n_records) == (2 * DAY, 3)
    assert np.allclose(state["pressure"], record(2)["pressure"])
    with pytest.raises(ValueError, match="report times must increase"):
        writer.append(DAY, record(3))
    assert writer.n_records == 3


def test_records_pending_behind_a_reader_are_written_in_one_open_in_order(tmp_path):
    path = tmp_path / "run.nc"
    writer = make_writer(path)
    writer.pending = [(k * DAY, writer_values(k), None) for k in range(3)]
    writer.last_time = 2 * DAY
    assert writer.flush(delays=())
    assert writer.written == 3 and writer.pending == []
    dataset = open_results(path)
    assert np.allclose(dataset["time"].values, [0, DAY, 2 * DAY])
    assert np.allclose(dataset["water_saturation"].values[:, 0], [0.0, 0.1, 0.2])


def writer_values(k):
    from resim.io.layout import check_record

    return check_record(record(k), N_PARTICLES, len(WELLS), len(CONNECTIONS["connection_well"]))


# ---------------------------------------------------------------------------- per-step rows

def step_rows(first, count):
    """Rows of steps ``first`` .. ``first + count - 1`` ending at 0.1 day each."""
    k = np.arange(first, first + count, dtype=float)
    per_well = np.stack([-1e-3 * np.ones_like(k), 1e-4 * k], axis=1)
    return {"step_time": 0.1 * (k + 1) * DAY, "step_pvi": 1e-3 * (k + 1),
            "well_step_water_rate": per_well, "well_step_oil_rate": np.abs(per_well[::-1]),
            "well_step_bhp": np.full((count, 2), 2e7), "well_step_water_cut": per_well * 0,
            "well_step_control": np.tile([0, 1], (count, 1))}


def test_step_rows_are_stored_on_their_own_dimension_with_units(tmp_path):
    path = tmp_path / "run.nc"
    writer = make_writer(path)
    writer.append(0.0, record(0), step_rows(0, 0))
    writer.append(DAY, record(1), step_rows(0, 10))
    writer.append(2 * DAY, record(2), step_rows(10, 7))
    dataset = open_results(path)
    assert dataset.sizes["well_step"] == 17 and dataset.sizes["time"] == 3
    assert set(time_extended_lengths(path, "well_step").values()) == {17}
    assert set(time_extended_lengths(path).values()) == {3}
    assert np.allclose(dataset["step_time"].values, 0.1 * DAY * np.arange(1, 18), rtol=1e-15)
    assert np.array_equal(dataset["well_step_oil_rate"].values,
                          np.concatenate([step_rows(0, 10)["well_step_oil_rate"],
                                          step_rows(10, 7)["well_step_oil_rate"]]))
    for name, spec in STEP_VARIABLES.items():
        assert dataset[name].dims == spec.dimensions, name
        assert dataset[name].attrs["units"] == spec.units and dataset[name].attrs["long_name"]
    assert dataset["well_step_control"].dtype.kind == "i"
    assert dataset["well_step_water_rate"].attrs["units"] == "m3/s"
    assert dataset["well_step_bhp"].attrs["units"] == "Pa"


def test_a_reopen_after_a_time_cuts_the_later_step_rows(tmp_path):
    # a restart from t = 1.25 day retraces the steps after it: they are written again
    path = tmp_path / "run.nc"
    writer = make_writer(path)
    writer.append(0.0, record(0), step_rows(0, 20))         # steps to 2 days
    writer = TimeSeriesWriter.reopen(path, steps_after=1.25 * DAY)
    assert writer.steps_written == 12
    writer.append(DAY, record(1), step_rows(12, 3))
    times = open_results(path)["step_time"].values
    assert np.allclose(times, 0.1 * DAY * np.arange(1, 16), rtol=1e-15)
    assert set(time_extended_lengths(path, "well_step").values()) == {15}


def test_step_rows_must_be_complete_and_increasing(tmp_path):
    writer = make_writer(tmp_path / "run.nc")
    rows = step_rows(0, 3)
    with pytest.raises(ValueError, match="well_step_bhp must have shape"):
        writer.append(0.0, record(0), {**rows, "well_step_bhp": np.zeros((3, 3))})
    with pytest.raises(ValueError, match=r"missing \['step_pvi'\]"):
        writer.append(0.0, record(0), {k: v for k, v in rows.items() if k != "step_pvi"})
    with pytest.raises(ValueError, match="step_time must be finite and increasing"):
        writer.append(0.0, record(0), {**rows, "step_time": rows["step_time"][::-1]})


def test_buffered_records_wait_for_the_write_interval_and_are_all_written_at_close(tmp_path):
    path = tmp_path / "run.nc"
    writer = make_writer(path, write_every=3600.0)
    writer.append(0.0, record(0), step_rows(0, 2))            # the first is written at once
    for k in range(1, 4):
        writer.append(k * DAY, record(k), step_rows(2 * k, 2))
    assert writer.written == 1 and len(writer.pending) == 3
    assert open_results(path).sizes["time"] == 1
    writer.close()
    dataset = open_results(path)
    assert writer.written == 4 and writer.pending == []
    assert np.allclose(dataset["time"].values, DAY * np.arange(4), rtol=0, atol=0)
    assert dataset.sizes["well_step"] == 8
    assert np.allclose(dataset["water_saturation"].values[:, 0], [0.0, 0.1, 0.2, 0.3],
                       rtol=0, atol=1e-15)
    assert read_last_state(path)[2] == 4                    # checksums verified


def assert_read_as_xarray_reads(path):
    ours = open_results(path)
    with xr.open_dataset(path, engine="h5netcdf") as theirs:
        theirs.load()
        xr.testing.assert_identical(ours, theirs)
        assert list(ours.coords) == list(theirs.coords)
        for name, variable in theirs.variables.items():
            assert ours[name].dtype == variable.dtype, name


def test_open_results_gives_what_xarray_gives(tmp_path):
    # read with h5py: through h5netcdf every variable's shape looked the unlimited
    # dimensions' sizes up over all their variables (1.5 s for a 60 x 60 run, 0.06 s now)
    path = tmp_path / "run.nc"
    writer = make_writer(path)
    writer.append(0.0, record(0), step_rows(0, 4))
    writer.append(DAY, {"pressure": np.ones(N_PARTICLES), "pvi": 0.0}, step_rows(4, 3))
    assert_read_as_xarray_reads(path)
    TimeSeriesWriter(tmp_path / "empty.nc", positions(3), [])
    assert_read_as_xarray_reads(tmp_path / "empty.nc")


def test_open_results_of_a_run_gives_what_xarray_gives(tmp_path):
    from pathlib import Path

    import resim

    case = resim.load_case(Path(__file__).resolve().parents[2] / "cases" /
                           "quarter_five_spot.toml")
    case.particles.spacing, case.schedule.end_pvi = 60.0, 0.1
    resim.run(case, tmp_path / "run.nc")
    assert_read_as_xarray_reads(tmp_path / "run.nc")


def test_a_run_without_wells_keeps_no_wells(tmp_path):
    # the `well` variable of size 0 is resizable too; it was extended with every record,
    # and readers saw as many (empty) wells as records
    path = tmp_path / "run.nc"
    writer = TimeSeriesWriter(path, positions(), [])
    for k in range(3):
        writer.append(k * DAY, {"pressure": np.ones(N_PARTICLES), "pvi": 0.01 * k},
                      {name: np.zeros((2, 0) if "well" in spec.dimensions else (2,))
                       + (0.1 * (2 * k + np.arange(1, 3)) * DAY if name == "step_time" else 0)
                       for name, spec in STEP_VARIABLES.items()})
    assert dict(open_results(path).sizes) == {"time": 3, "particle": N_PARTICLES, "well": 0,
                                              "connection": 0, "well_step": 6}
    assert_read_as_xarray_reads(path)


def test_a_file_of_an_older_output_version_is_read_through_xarray(tmp_path, monkeypatch):
    import resim.io.netcdf as netcdf

    path = tmp_path / "run.nc"
    make_writer(path).append(0.0, record(0))
    netcdf.set_attributes(path, resim_output_version="3")
    monkeypatch.setattr(netcdf, "read_dataset", lambda f: pytest.fail("read with h5py"))
    dataset = open_results(path)
    assert dataset.attrs["resim_output_version"] == "3" and dataset.sizes["time"] == 1
