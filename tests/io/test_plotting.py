import numpy as np
import pytest
import xarray as xr

from resim.io.netcdf import TimeSeriesWriter
from resim.io.plotting import _time_labels, plot_results

DAY = 86400.0
PRODUCTION_FILES = {"well_rates.png", "water_cut_time.png", "water_cut_pvi.png", "bhp.png",
                    "recovery_factor.png"}
MIN_PNG_BYTES = 5000  # an axes with ticks, labels and a colour bar is far larger


def synthetic_results(path, dimension=2, n_records=5):
    """A small results file: a water front moving along x between an injector and a producer."""
    axes = [np.linspace(0, 100, 8)] * dimension
    points = np.column_stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
    writer = TimeSeriesWriter(path, points, ["INJ", "PROD"], {"scene": "synthetic"},
                              {"volume": np.full(len(points), 1.0)})
    for k in range(n_records):
        front = 20.0 * (k + 1)
        cut = min(0.2 * k, 0.9)
        writer.append(30 * DAY * k, {
            "water_saturation": np.where(points[:, 0] < front, 0.8, 0.2),
            "pressure": 2e7 - 1e5 * points[:, 0],
            "well_water_rate": np.array([-1e-3, 1e-3 * cut]),
            "well_oil_rate": np.array([0.0, 1e-3 * (1 - cut)]),
            "well_bhp": np.array([2.5e7, 1.5e7]), "well_water_cut": np.array([np.nan, cut]),
            "well_control": np.array([0, 1]), "pvi": 0.1 * k, "field_water_cut": cut,
            "field_oil_rate": 1e-3 * (1 - cut), "field_water_rate": 1e-3 * cut,
            "recovery_factor": 0.05 * k,
        })
    return path


def assert_pngs(paths, expected_names):
    assert sorted(p.name for p in paths) == sorted(expected_names)
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert path.stat().st_size > MIN_PNG_BYTES, path.name


def test_plot_results_writes_maps_and_production_curves(tmp_path):
    results = synthetic_results(tmp_path / "run.nc")
    paths = plot_results(results, tmp_path / "figures")
    maps = {f"{field}_t{day}d.png" for field in ("saturation", "pressure")
            for day in ("0000", "0060", "0120")}
    assert_pngs(paths, maps | PRODUCTION_FILES)


def test_plot_results_at_chosen_times_from_a_dataset(tmp_path):
    with xr.open_dataset(synthetic_results(tmp_path / "run.nc"), engine="h5netcdf") as dataset:
        paths = plot_results(dataset, tmp_path / "figures", times=[29 * DAY, 95 * DAY])
    maps = [p.name for p in paths if p.name.startswith("saturation")]
    assert maps == ["saturation_t0030d.png", "saturation_t0090d.png"]


@pytest.mark.parametrize("dimension", [1, 3])
def test_plot_results_in_one_and_three_dimensions(tmp_path, dimension):
    results = synthetic_results(tmp_path / "run.nc", dimension=dimension, n_records=2)
    paths = plot_results(results, tmp_path / "figures")
    assert len(paths) == 2 * 2 + len(PRODUCTION_FILES)
    assert all(p.stat().st_size > MIN_PNG_BYTES for p in paths)


def test_time_labels_stay_unique():
    assert _time_labels(np.array([0.0, 123.2])) == ["0000", "0123"]
    assert _time_labels(np.array([1.0, 1.2])) == ["0001p0", "0001p2"]
    assert _time_labels(np.array([1.0, 1.01])) == ["0001p00", "0001p01"]


def test_no_records_is_an_error(tmp_path):
    TimeSeriesWriter(tmp_path / "run.nc", np.zeros((1, 2)), [])
    with pytest.raises(ValueError, match="no records"):
        plot_results(tmp_path / "run.nc", tmp_path / "figures")
