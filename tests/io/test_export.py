"""resim export: the particles and wells of a run as VTU (.pvd) and XDMF time series that read
back (meshio, VTK's XML) with the NetCDF's values, and the files it refuses to touch."""

import json
import xml.etree.ElementTree as ElementTree

import h5py
import meshio
import numpy as np
import pytest
import xarray as xr
from meshio.xdmf import TimeSeriesReader

from resim.cli import main
from resim.io.export import export
from resim.io.netcdf import TimeSeriesWriter, open_results

DAY = 86400.0
SCENE = """
[relperm]
model = "corey"
swc = 0.2
sor = 0.25
[[wells]]
name = "INJ"
type = "injector"
position = ["0 m", "0 m"]
[[wells]]
name = "PROD"
type = "producer"
position = ["328.084 ft", "100 m"]
"""


def run_file(path, dimension=2, n_records=4, scene=SCENE, wells=("INJ", "PROD")):
    """A small run: a front moving along x, an injector at the origin and a producer."""
    axes = [np.linspace(0, 100, 6)] * dimension
    points = np.column_stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
    n = len(points)
    writer = TimeSeriesWriter(path, points, list(wells), {"scene": scene},
                              {"porosity": np.linspace(0.1, 0.3, n), "region": np.arange(n) % 3})
    rng = np.random.default_rng(1)
    for k in range(n_records):
        writer.append(10 * DAY * k + 0.1, {
            "water_saturation": 0.2 + 0.55 * rng.random(n),
            "pressure": 2e7 + 1e5 * rng.random(n),
            "well_water_rate": np.array([-1e-3, 1e-4 * k][:len(wells)]),
            "well_oil_rate": np.array([0.0, 1e-3 - 1e-4 * k][:len(wells)]),
            "well_bhp": np.array([2.5e7 + k, 1.5e7][:len(wells)]),
            "well_cumulative_water": np.array([-86.4 * k, 8.64 * k * k][:len(wells)]),
            "well_control": np.array([0, 1][:len(wells)]),
        })
    return path


@pytest.fixture(scope="module")
def run_2d(tmp_path_factory):
    """(path, in-memory dataset) of the 2D run, written once (opening a file costs seconds
    on a loaded machine)."""
    path = run_file(tmp_path_factory.mktemp("run") / "run.nc")
    return path, open_results(path)


def read_pvd(path):
    """[(timestep, file)] of a .pvd collection."""
    root = ElementTree.parse(path).getroot()
    return [(float(d.get("timestep")), path.parent / d.get("file")) for d in root.iter("DataSet")]


def read_wells_vtu(path):
    """(points (W, 3), {name: array}, names) of an exported wells .vtu (XML, ASCII)."""
    piece = ElementTree.parse(path).getroot().find("UnstructuredGrid/Piece")
    points = np.array(piece.find("Points/DataArray").text.split(), float).reshape(-1, 3)
    data = {a.get("Name"): np.array(a.text.split(), float) for a in piece.find("PointData")
            if a.tag == "DataArray"}
    codes = [int(c) for c in piece.find("PointData/Array[@Name='well_name']").text.split()]
    names, name = [], bytearray()
    for code in codes:
        if code:
            name.append(code)
        else:
            names.append(name.decode())
            name = bytearray()
    return points, data, names


def test_vtu_export_reads_back_with_the_netcdf_values(tmp_path, run_2d):
    results, dataset = run_2d
    written = export(results, tmp_path / "run.pvd")
    steps = read_pvd(written.opens)
    assert [t for t, _ in steps] == list(dataset["time"].values / DAY)     # exact, days
    for k, (_, path) in enumerate(steps):
        mesh = meshio.read(path)
        assert mesh.points.shape == (36, 3)
        assert np.array_equal(mesh.points, np.column_stack([dataset["x"], dataset["y"],
                                                            np.zeros(36)]))
        assert mesh.cells[0].type == "vertex" and mesh.cells[0].data.shape == (36, 1)
        data = mesh.point_data
        assert np.array_equal(data["pressure_Pa"], dataset["pressure"].values[k])
        assert np.array_equal(data["water_saturation"], dataset["water_saturation"].values[k])
        assert np.array_equal(data["oil_saturation"], 1.0 - dataset["water_saturation"].values[k])
        assert np.array_equal(data["porosity"], dataset["porosity"].values)
        assert np.array_equal(data["region"], dataset["region"].values)
    well_steps = read_pvd(written.wells)
    assert [t for t, _ in well_steps] == [t for t, _ in steps]
    points, data, names = read_wells_vtu(well_steps[2][1])
    assert names == ["INJ", "PROD"]
    assert points == pytest.approx(np.array([[0, 0, 0], [100.0000032, 100, 0]]), abs=1e-9)
    assert np.array_equal(data["bhp_Pa"], dataset["well_bhp"].values[2])
    assert np.array_equal(data["water_rate_m3_per_s"], dataset["well_water_rate"].values[2])
    assert np.array_equal(data["cumulative_water_m3"], [-172.8, 34.56])
    assert data["injector"].tolist() == [1, 0] and data["control"].tolist() == [0, 1]
    assert np.isnan(data["water_cut"]).all()        # not given: NaN, as in the NetCDF


def test_vtk_reads_the_wells_names_and_the_particles(tmp_path, run_2d):
    vtk = pytest.importorskip("vtk")
    export(run_2d[1], tmp_path / "run.pvd")
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(tmp_path / "run_vtu" / "wells_0001.vtu"))
    reader.Update()
    names = reader.GetOutput().GetPointData().GetAbstractArray("well_name")
    assert [names.GetValue(i) for i in range(2)] == ["INJ", "PROD"]


def test_xdmf_export_reads_back_with_meshio_time_series_reader(tmp_path):
    scene = SCENE.replace('"0 m"]', '"0 m", "0 m"]').replace('"100 m"]', '"100 m", 50]')
    dataset = open_results(run_file(tmp_path / "run.nc", dimension=3, n_records=3, scene=scene))
    written = export(dataset, tmp_path / "run.xdmf", format="xdmf")
    assert {p.name for p in written.files} == {"run.xdmf", "run_wells.xdmf", "run.h5"}
    with TimeSeriesReader(written.opens) as reader:
        points, cells = reader.read_points_cells()
        assert reader.num_steps == 3
        assert np.array_equal(points, np.column_stack([dataset[a] for a in "xyz"]))
        assert cells[0].type == "vertex" and len(cells[0].data) == 216
        for k in range(3):
            t, data, _ = reader.read_data(k)
            assert t == dataset["time"].values[k] / DAY
            assert np.array_equal(data["pressure_Pa"], dataset["pressure"].values[k])
            assert np.array_equal(data["oil_saturation"],
                                  1.0 - dataset["water_saturation"].values[k])
    with TimeSeriesReader(written.wells) as reader:
        points, _ = reader.read_points_cells()
        _, data, _ = reader.read_data(1)
    assert points == pytest.approx(np.array([[0, 0, 0], [100.0000032, 100, 50]]), abs=1e-9)
    assert data["well_number"].tolist() == [0, 1]
    assert np.array_equal(data["bhp_Pa"], dataset["well_bhp"].values[1])
    info = ElementTree.parse(written.wells).getroot().find("Domain/Information")
    assert json.loads(info.get("Value")) == ["INJ", "PROD"]


def test_one_dimensional_cloud_lies_on_the_x_axis(tmp_path):
    scene = SCENE.replace('["0 m", "0 m"]', '["0 m"]').replace('["328.084 ft", "100 m"]',
                                                              '[100.0]')
    written = export(run_file(tmp_path / "run.nc", dimension=1, scene=scene), tmp_path / "a.pvd")
    mesh = meshio.read(read_pvd(written.opens)[0][1])
    assert np.array_equal(mesh.points[:, 1:], np.zeros((6, 2)))
    assert read_wells_vtu(read_pvd(written.wells)[0][1])[0][:, 0].tolist() == [0.0, 100.0]


def test_unknown_variables_and_dimensions_are_ignored(tmp_path, run_2d):
    dataset = run_2d[1].copy()
    dataset["future_bhp"] = (("future_step", "well"), np.ones((7, 2)))
    dataset["something_new"] = (("time", "particle"), np.ones((4, 36)))
    written = export(dataset, tmp_path / "run.pvd")
    assert set(meshio.read(read_pvd(written.opens)[0][1]).point_data) == {
        "pressure_Pa", "water_saturation", "oil_saturation", "porosity", "region"}


def test_a_well_without_position_is_left_out_and_reported(tmp_path, run_2d):
    scene = SCENE.replace('position = ["328.084 ft", "100 m"]', "")
    dataset = run_2d[1].copy()
    dataset.attrs["scene"] = scene
    written = export(dataset, tmp_path / "run.pvd")
    assert written.unplaced_wells == ("PROD",)
    points, data, names = read_wells_vtu(read_pvd(written.wells)[0][1])
    assert names == ["INJ"] and data["well_number"].tolist() == [0]


def test_reexport_replaces_its_own_files_and_removes_stale_steps(tmp_path, run_2d):
    dataset = run_2d[1]
    export(dataset, tmp_path / "run.pvd")
    written = export(dataset.isel(time=[0, 1]), tmp_path / "run.pvd")
    assert sorted(p.name for p in (tmp_path / "run_vtu").iterdir()) == [
        "particles_0000.vtu", "particles_0001.vtu", "wells_0000.vtu", "wells_0001.vtu"]
    assert len(read_pvd(written.opens)) == 2
    export(dataset, tmp_path / "run.xdmf", format="xdmf")
    export(dataset, tmp_path / "run.xdmf", format="xdmf")


@pytest.mark.parametrize("foreign", ["run.pvd", "run_wells.pvd", "run_vtu/particles_0002.vtu",
                                     "run.h5"])
def test_a_file_in_the_way_that_export_did_not_write_is_never_touched(tmp_path, foreign,
                                                                      run_2d):
    results = run_2d[1]
    (tmp_path / "run_vtu").mkdir()
    path = tmp_path / foreign
    if path.suffix == ".h5":
        with h5py.File(path, "w") as f:
            f["data"] = [1.0]
        before = path.read_bytes()
        output = tmp_path / "run.xdmf"
    else:
        path.write_text("<data>precious</data>")
        before = path.read_bytes()
        output = tmp_path / "run.pvd"
    with pytest.raises(ValueError, match=f"{path}.*not written by resim export"):
        export(results, output, format=output.suffix.lstrip(".").replace("pvd", "vtu"))
    assert path.read_bytes() == before


def test_what_is_not_a_run_is_refused(tmp_path):
    text = tmp_path / "notes.nc"
    text.write_text("not a run")
    with pytest.raises(ValueError, match=f"{text} is not a resim run file.*not a NetCDF"):
        export(text, tmp_path / "a.pvd")
    other = tmp_path / "other.nc"
    xr.Dataset({"a": ("x", [1.0])}).to_netcdf(other, engine="h5netcdf")
    with pytest.raises(ValueError, match="is not a resim run file.*resim_output_version"):
        export(other, tmp_path / "a.pvd")
    with pytest.raises(ValueError, match="the dataset is not a resim run"):
        export(xr.Dataset({"a": ("x", [1.0])}), tmp_path / "a.pvd")
    TimeSeriesWriter(tmp_path / "empty.nc", np.zeros((1, 2)), [])
    with pytest.raises(ValueError, match="holds no records"):
        export(tmp_path / "empty.nc", tmp_path / "a.pvd")
    assert not (tmp_path / "a.pvd").exists()


def test_unknown_format_and_wrong_suffix_are_refused(tmp_path, run_2d):
    results = run_2d[0]
    with pytest.raises(ValueError, match="format 'vtk' is unknown; valid formats: vtu, xdmf"):
        export(results, tmp_path / "a.pvd", format="vtk")
    with pytest.raises(ValueError, match=r"a xdmf export is opened through a \.xdmf file"):
        export(results, tmp_path / "a.pvd", format="xdmf")
    with pytest.raises(ValueError, match=r"name it e.g. .*run\.pvd"):
        export(results, results)
    with pytest.raises(ValueError, match=r"name it e.g. .*a\.pvd"):
        export(results, tmp_path / "a.vtu")


def test_cli_exports_and_refuses_with_exit_codes(tmp_path, capsys):
    results = run_file(tmp_path / "run.nc")
    assert main(["export", str(results)]) == 0
    assert f"open {tmp_path / 'run.pvd'} and {tmp_path / 'run_wells.pvd'}" in \
        capsys.readouterr().out
    assert main(["export", str(results), "-o", str(tmp_path / "sub" / "v.xdmf")]) == 0
    assert (tmp_path / "sub" / "v.h5").is_file()
    capsys.readouterr()
    assert main(["export", str(tmp_path / "missing.nc")]) == 1
    assert f"no run file {tmp_path / 'missing.nc'}" in capsys.readouterr().err
    (tmp_path / "mine.pvd").write_text("mine")
    assert main(["export", str(results), "-o", str(tmp_path / "mine.pvd")]) == 1
    assert "not written by resim export" in capsys.readouterr().err
    assert (tmp_path / "mine.pvd").read_text() == "mine"
    assert main(["export", str(results), "--format", "xdmf", "-o",
                 str(tmp_path / "x.pvd")]) == 1
    assert "opened through a .xdmf file" in capsys.readouterr().err
