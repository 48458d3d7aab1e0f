import numpy as np
import pytest
import xarray as xr

from resim.io.netcdf import TimeSeriesWriter, open_results
from resim.io.plot_maps import plot_map
from resim.io.plotting import (_time_labels, plot_cumulative, plot_results, plot_water_cut,
                               plot_well_rates)

DAY = 86400.0
PRODUCTION_FILES = {"well_rates.png", "water_cut_time.png", "water_cut_pvi.png", "bhp.png",
                    "recovery_factor.png", "cumulative.png"}
MIN_PNG_BYTES = 5000  # an axes with ticks, labels and a colour bar is far larger
SWC, SOR = 0.15, 0.2
SCENE = f"""
[relperm]
model = "corey"
swc = {SWC}
sor = "{SOR}"
[[wells]]
name = "INJ"
type = "injector"
position = ["0 m", "0 m", "0 m"]
[[wells]]
name = "PROD"
type = "producer"
position = ["100 m", "100 m", "100 m"]
"""


def synthetic_results(path, dimension=2, n_records=5, scene=SCENE):
    """A small results file: a water front moving along x between an injector and a producer
    (its scene gives S_wc, S_or and the wells; positions cut to the cloud's dimension)."""
    if dimension < 3:
        scene = scene.replace(', "0 m"]', "]").replace(', "100 m"]', "]")
    if dimension == 1:
        scene = scene.replace('"0 m", "0 m"]', '"0 m"]').replace('"100 m", "100 m"]',
                                                                 '"100 m"]')
    axes = [np.linspace(0, 100, 8)] * dimension
    points = np.column_stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
    writer = TimeSeriesWriter(path, points, ["INJ", "PROD"], {"scene": scene},
                              {"volume": np.full(len(points), 1.0)})
    for k in range(n_records):
        front = 20.0 * (k + 1)
        cut = min(0.2 * k, 0.9)
        writer.append(30 * DAY * k, {
            "water_saturation": np.where(points[:, 0] < front, 1 - SOR, SWC),
            "pressure": 2e7 - 1e5 * points[:, 0],
            "well_water_rate": np.array([-1e-3, 1e-3 * cut]),
            "well_oil_rate": np.array([0.0, 1e-3 * (1 - cut)]),
            "well_bhp": np.array([2.5e7, 1.5e7]), "well_water_cut": np.array([0.0, cut]),
            "well_cumulative_water": np.array([-86.4 * k, 30.0 * k * k]),
            "well_cumulative_oil": np.array([0.0, 50.0 * k]),
            "well_control": np.array([0, 1]), "pvi": 0.1 * k, "field_water_cut": cut,
            "field_oil_rate": 1e-3 * (1 - cut), "field_water_rate": 1e-3 * cut,
            "cumulative_oil": 50.0 * k, "cumulative_water_injected": 86.4 * k,
            "recovery_factor": 0.05 * k,
        })
    return path


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """The 2D synthetic run in memory (opening a file costs seconds on a loaded machine)."""
    return open_results(synthetic_results(tmp_path_factory.mktemp("run") / "run.nc"))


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


def colour_bar_ticks(figure):
    """The tick labels of a map's colour bar (its second axes)."""
    bar = figure.axes[1]
    axis = bar.xaxis if bar.get_xticks().size > bar.get_yticks().size else bar.yaxis
    figure.canvas.draw()
    return [label.get_text() for label in axis.get_ticklabels()]


def contour_set(figure):
    return figure.axes[0].collections[0]


def test_saturation_colours_span_the_mobile_range_of_the_file(results):
    figure = plot_map(results, "water_saturation", 2)
    levels = contour_set(figure).levels
    assert (levels[0], levels[-1]) == pytest.approx((SWC, 1 - SOR), abs=2e-9)
    # the particles at exactly 1 - S_or (x < 60 m) are coloured, not left blank
    assert contour_set(figure).get_paths()[-1].get_extents().x0 == 0.0
    assert colour_bar_ticks(figure) == ["0.15", "0.30", "0.40", "0.50", "0.60", "0.70", "0.80"]


def test_saturation_scale_is_0_to_1_when_the_file_gives_no_end_points(results):
    unknown = results.copy()
    unknown.attrs["scene"] = "not toml ["
    levels = contour_set(plot_map(unknown, "water_saturation", 0)).levels
    assert (levels[0], levels[-1]) == pytest.approx((0.0, 1.0), abs=2e-9)
    stored = results.copy()
    stored.attrs.update(connate_water_saturation="0.05", residual_oil_saturation="0.3")
    levels = contour_set(plot_map(stored, "water_saturation", 0)).levels
    assert (levels[0], levels[-1]) == pytest.approx((0.05, 0.7), abs=2e-9)


def test_pressure_is_in_bar_on_round_levels(results):
    figure = plot_map(results, "pressure", 1)       # 100 .. 200 bar
    levels = contour_set(figure).levels
    assert levels[0] <= 100.0 and levels[-1] >= 200.0 and np.ptp(levels) <= 110.0
    step = levels[1] - levels[0]
    assert step in (5.0, 10.0) and np.allclose(levels / step, np.round(levels / step))
    assert colour_bar_ticks(figure) == [str(p) for p in range(100, 201, 10)]


@pytest.mark.parametrize("dimension", [2, 3])
def test_every_map_marks_and_names_the_wells(tmp_path, dimension):
    results = open_results(synthetic_results(tmp_path / "run.nc", dimension, n_records=2))
    for name in ("water_saturation", "pressure"):
        axes = plot_map(results, name, 1).axes[0]
        markers = [(line.get_marker(), tuple(line.get_xydata()[0])) for line in axes.lines]
        assert markers == [("v", (0.0, 0.0)), ("o", (100.0, 100.0))]
        assert [text.get_text() for text in axes.texts] == ["INJ", "PROD"]


def test_a_line_map_marks_the_wells(tmp_path):
    results = open_results(synthetic_results(tmp_path / "run.nc", 1, n_records=2))
    axes = plot_map(results, "water_saturation", 1).axes[0]
    assert [line.get_xdata()[0] for line in axes.lines[1:]] == [0.0, 100.0]
    assert [text.get_text() for text in axes.texts] == ["INJ (injector)", "PROD (producer)"]
    assert axes.get_ylim() == pytest.approx((SWC - 0.0195, 1 - SOR + 0.0195), abs=1e-12)


def test_a_wide_section_is_drawn_with_its_exaggeration(results):
    section = results.assign_coords(y=results["y"] * 0.1)     # 100 m x 10 m
    section.attrs["vertical_axis"] = "y"
    axes = plot_map(section, "pressure", 0).axes[0]
    assert axes.get_aspect() == 5.0
    assert axes.get_ylabel() == "height y [m]"
    assert axes.get_title().endswith("vertical exaggeration x5")


def test_water_cut_is_drawn_for_producers_only(results):
    for against in ("time", "pvi"):
        axes = plot_water_cut(results, against).axes[0]
        assert [line.get_label() for line in axes.lines] == ["PROD"]   # one producer: no field


def test_rates_draw_injection_positive_and_no_injector_oil(results):
    oil, water = plot_well_rates(results).axes
    assert [line.get_label() for line in oil.lines] == ["PROD"]
    injection = next(line for line in water.lines if line.get_label() == "INJ injection")
    assert injection.get_ydata() == pytest.approx(np.full(5, 86.4), rel=1e-12)


def test_cumulative_curves_end_at_the_files_volumes(results):
    figure = plot_cumulative(results)
    assert len(figure.axes) == 2
    assert [axes.get_xlabel() for axes in figure.axes] == ["time [d]",
                                                          "pore volumes injected [-]"]
    curves = {line.get_label(): line for line in figure.axes[1].lines}
    assert figure.axes[0].get_ylabel() == "cumulative volume [m3]"
    assert curves["oil produced"].get_ydata()[-1] == results["cumulative_oil"].values[-1]
    assert curves["water injected"].get_ydata()[-1] == pytest.approx(345.6, rel=1e-15)
    assert curves["water produced"].get_ydata()[-1] == 480.0      # the producer's, not INJ's
    assert curves["oil produced"].get_xdata()[-1] == pytest.approx(0.4, rel=1e-15)


def test_cumulative_volumes_change_unit_when_large(results):
    large = results.copy()
    large["cumulative_oil"] = results["cumulative_oil"] * 1e4      # 2e6 m3 at the end
    figure = plot_cumulative(large)
    assert figure.axes[0].get_ylabel() == "cumulative volume [million m3]"
    curves = {line.get_label(): line for line in figure.axes[0].lines}
    assert curves["oil produced"].get_ydata()[-1] == pytest.approx(2.0, rel=1e-12)
