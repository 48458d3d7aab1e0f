"""Studies end to end on an in-process LocalCluster with two worker processes: members,
the member dataset, indicators, resolved cases that reproduce their runs, a killed member
and a resume, and bad input refused before any member runs."""

import json
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import resim
from resim.io.netcdf import describe
from resim.io.well_series import breakthrough
from resim.scene.reader import load_case
from resim.study import prepare, study
from resim.study.engine import run_members
from resim.study.plots import main_effects, percentiles, plot_study
from resim.study.status import read_status

ROOT = Path(__file__).resolve().parents[2]
QUARTER = ROOT / "cases" / "quarter_five_spot.toml"
DAY = 86400.0


@pytest.fixture(scope="module")
def client():
    dask = pytest.importorskip("dask")
    distributed = pytest.importorskip("distributed")
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                           dashboard_address=None, memory_limit="2GiB")
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def coarse_case(spacing=60.0):
    case = load_case(QUARTER)
    case.particles.spacing = spacing
    return case


PARAMETERS = {"fluid.oil.viscosity": ["1 cP", "5 cP"], "wells.I1.rate": ["100 m3/day",
                                                                        "200 m3/day"]}


@pytest.fixture(scope="module")
def swept(client, tmp_path_factory):
    root = tmp_path_factory.mktemp("study") / "sweep"
    return study(coarse_case(), PARAMETERS, output=root, name="sweep", client=client,
                 progress=False, at_pvi=(0.5,))


def test_every_member_runs_and_the_study_writes_its_tables(swept):
    assert [read_status(m.directory(swept.root))["status"] for m in swept.members] == \
        ["done"] * 4
    assert [m.name for m in swept.members] == [f"sweep-00{k}" for k in range(4)]
    for name in ("study.json", "members.csv", "status.csv", "indicators.csv"):
        assert (swept.root / name).is_file()
    manifest = json.loads((swept.root / "study.json").read_text())
    assert manifest["design"] == "factorial" and len(manifest["members"]) == 4
    assert swept.failures == {}


def test_the_member_dataset_has_the_parameters_as_si_coordinates(swept):
    dataset = swept.dataset()
    assert dataset.sizes["member"] == 4
    assert list(dataset["member"].values) == [m.name for m in swept.members]
    assert dataset["fluid.oil.viscosity"].values.tolist() == [0.001, 0.001, 0.005, 0.005]
    assert dataset["fluid.oil.viscosity"].attrs["units"] == "Pa*s"
    np.testing.assert_allclose(dataset["wells.I1.rate"].values,
                               np.array([100, 200, 100, 200]) / DAY, rtol=1e-15, atol=0)
    assert dataset["wells.I1.rate"].attrs["units"] == "m**3/s"
    for member in swept.members:        # lazily opened, the same numbers as each file
        with xr.open_dataset(member.output_path(swept.root), engine="h5netcdf") as own:
            count = own.sizes["time"]
            joined = dataset.sel(member=member.name).isel(report=slice(0, count))
            assert np.array_equal(joined["water_saturation"].values,
                                  own["water_saturation"].values)
            assert np.array_equal(joined["time"].values, own["time"].values)


def test_indicators_are_the_files_numbers(swept):
    table = swept.indicators()
    assert list(table.index) == [m.name for m in swept.members]
    assert table["fluid.oil.viscosity [Pa*s]"].tolist() == [0.001, 0.001, 0.005, 0.005]
    for member in swept.members:
        with xr.open_dataset(member.output_path(swept.root), engine="h5netcdf") as own:
            row = table.loc[member.name]
            assert row["recovery"] == float(own["recovery_factor"][-1])
            assert row["cumulative_oil_m3"] == float(own["cumulative_oil"][-1])
            assert row["peak_bhp_bar[I1]"] == float(own["well_bhp"][:, 0].max()) / 1e5
            pvi, cut = own["pvi"].values, own["field_water_cut"].values
            first = int(np.flatnonzero(cut > 0.01)[0])
            assert pvi[first - 1] <= row["breakthrough_pvi"] <= pvi[first]
            found = breakthrough(own, cut=0.01)            # the per-step series' reading
            assert row["breakthrough_pvi"] == found.pvi
            assert row["breakthrough_day"] == found.time / DAY
            assert row["recovery_at_0.5_pvi"] == pytest.approx(
                np.interp(0.5, pvi, own["recovery_factor"].values), rel=1e-14)
    # a more viscous oil breaks through earlier and recovers less at the same rate
    assert table.loc["sweep-002", "breakthrough_pvi"] < table.loc["sweep-000", "breakthrough_pvi"]
    assert table.loc["sweep-002", "recovery"] < table.loc["sweep-000", "recovery"]


def test_a_member_resolved_case_reproduces_its_run_exactly(swept, tmp_path):
    member = swept.members[3]
    text = member.scene_path(swept.root).read_text()
    assert 'viscosity = "0.005 Pa*s"' in text and "0.0023148148148148147 m**3/s" in text
    again = resim.run(load_case(member.scene_path(swept.root)), tmp_path / "again.nc")

    def body(scene):
        return "\n".join(line for line in scene.splitlines() if not line.startswith("#"))

    with xr.open_dataset(member.output_path(swept.root), engine="h5netcdf") as own:
        # the run file's scene is the resolved case the member ran, not the base file's text
        assert body(own.attrs["scene"]) == body(text) == member.text.rstrip("\n").strip() \
            or body(own.attrs["scene"]).strip() == body(text).strip()
        assert 'viscosity = "0.005 Pa*s"' in own.attrs["scene"]
        for name in ("pressure", "water_saturation", "well_water_rate", "well_bhp",
                     "recovery_factor"):
            assert np.array_equal(again[name].values, own[name].values), name


def test_a_finished_study_is_kept_and_a_resume_runs_nothing(swept, client):
    stamps = [os.stat(m.output_path(swept.root)).st_mtime_ns for m in swept.members]
    with pytest.raises(ValueError, match="was run there before; pass resume=True"):
        prepare(coarse_case(), PARAMETERS, output=swept.root, name="sweep")
    again = study(coarse_case(), PARAMETERS, output=swept.root, name="sweep", client=client,
                  resume=True, progress=False)
    assert again.finished == [m.name for m in swept.members]
    assert [os.stat(m.output_path(swept.root)).st_mtime_ns for m in swept.members] == stamps
    with pytest.raises(ValueError, match="the study has changed since it ran there"):
        prepare(coarse_case(), {**PARAMETERS, "fluid.oil.viscosity": ["2 cP", "5 cP"]},
                output=swept.root, name="sweep", resume=True)
    with pytest.raises(ValueError, match="holds the study 'sweep', not 'other'"):
        prepare(coarse_case(), PARAMETERS, output=swept.root, name="other")


def test_ensemble_plots_show_the_members_and_their_main_effects(swept, tmp_path):
    paths = plot_study(swept, tmp_path)
    assert [p.name for p in paths] == ["bands.png", "tornado.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
    table = swept.indicators()
    effects = {e[0]: e[1:3] for e in main_effects(
        table, ["fluid.oil.viscosity [Pa*s]", "wells.I1.rate [m**3/s]"], "recovery")}
    means = table.groupby("fluid.oil.viscosity [Pa*s]")["recovery"].mean()
    assert effects["fluid.oil.viscosity [Pa*s]"] == (means[0.001], means[0.005])
    values = np.array([[0.0, 1.0], [1.0, 2.0], [2.0, 3.0], [3.0, 4.0], [4.0, 5.0]])
    p10, p50, p90 = percentiles(values)
    assert p10.tolist() == [3.6, 4.6] and p50.tolist() == [2.0, 3.0] and \
        p90.tolist() == [0.4, 1.4]      # P10 the high value, exceeded by 10 %


def test_a_killed_member_is_listed_failed_and_a_resume_continues_it(client, tmp_path):
    root = tmp_path / "killed"
    parameters = [{"name": "long", "particles.spacing": "10 m"},
                  {"name": "short-a", "fluid.oil.viscosity": "2 cP"},
                  {"name": "short-b", "fluid.oil.viscosity": "3 cP"}]
    arguments = dict(design="list", output=root, name="killed", client=client,
                     progress=False, retries=0)
    results = {}
    runner = threading.Thread(target=lambda: results.update(
        study=study(coarse_case(), parameters, **arguments)))
    runner.start()
    long_dir = root / "members" / "long"
    output = long_dir / "long.nc"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        status = read_status(long_dir) if long_dir.is_dir() else {}
        if status.get("status") == "running" and output.is_file():
            try:
                if describe(output).n_records >= 3:
                    break
            except Exception:
                pass
        time.sleep(0.05)
    else:
        pytest.fail("the long member never wrote 3 records")
    os.kill(status["pid"], signal.SIGKILL)
    runner.join(timeout=120)
    killed = results["study"]
    assert set(killed.failures) == {"long"}
    assert "the worker running it died" in killed.failures["long"]
    assert sorted(killed.finished) == ["short-a", "short-b"]
    assert describe(output).status == "running"          # what it wrote is kept

    stamps = {name: os.stat(root / "members" / name / f"{name}.nc").st_mtime_ns
              for name in ("short-a", "short-b")}
    resumed = study(coarse_case(), parameters, **{**arguments, "retries": 1}, resume=True)
    assert resumed.failures == {} and sorted(resumed.finished) == ["long", "short-a", "short-b"]
    status = read_status(long_dir)
    assert status["attempts"] == 2 and status["restarted"] is True
    assert {name: os.stat(root / "members" / name / f"{name}.nc").st_mtime_ns
            for name in stamps} == stamps                 # the finished ones were not run
    continuous = resim.run(load_case(long_dir / "long.toml"))
    with xr.open_dataset(output, engine="h5netcdf") as own:
        assert float(own["recovery_factor"][-1]) == pytest.approx(
            float(continuous["recovery_factor"][-1]), rel=1e-8)
        assert own.sizes["time"] == continuous.sizes["time"]


@pytest.mark.parametrize("parameters, design, message", [
    ({"fluid.oil.viscosty": ["1 cP"]}, "factorial",
     r"member sweep-000 \(fluid.oil.viscosty=1 cP\): .*fluid.oil.viscosty: unknown key "
     r"\(did you mean 'viscosity'\?\)"),
    ({"fluid.oil.viscosity": ["1 cP", "3 m"]}, "factorial",
     r"member sweep-001 \(fluid.oil.viscosity=3 m\): .*has dimension of length, expected "
     r"viscosity"),
    ({"relperm.sor": [0.2, 0.95]}, "factorial", r"member sweep-001 \(relperm.sor=0.95\): "
                                                r"relperm: "),
    ({"wells.I7.rate": ["1 m3/day"]}, "factorial", r"no entry of 'wells' is named 'I7'"),
    ({"fluid.oil.viscosity": []}, "factorial", r"no values"),
    ([{"name": "a", "fluid.oil.viscosity": "1 cP"},
      {"name": "a", "fluid.oil.viscosity": "2 cP"}], "list", r"members 0 and 1 would both "
                                                            r"write 'a'"),
    ([{"fluid.oil.viscosity": "1 cP"}, {"fluid.oil.viscosity": "0.001 Pa*s"}], "list",
     r"members 0 and 1 are the same case"),
])
def test_bad_studies_are_refused_before_any_member_runs(parameters, design, message, tmp_path):
    root = tmp_path / "bad"
    with pytest.raises(ValueError, match=message):
        prepare(coarse_case(), parameters, design, output=root, name="sweep")
    assert not root.exists()


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr("resim.study.engine.CONNECT_TIMEOUT", "2s")
    built = prepare(coarse_case(), {"fluid.oil.viscosity": ["2 cP"]}, output=tmp_path / "s",
                    name="s")
    with pytest.raises(ValueError, match="scheduler 'tcp://127.0.0.1:9': cannot connect"):
        run_members(built.members, built.root, scheduler="tcp://127.0.0.1:9", progress=False)
    assert read_status(built.members[0].directory(built.root))["status"] == "pending"


def test_a_member_larger_than_a_worker_is_refused_before_it_starts(client, tmp_path):
    built = prepare(coarse_case(), {"particles.spacing": ["60 m", "0.5 m"]},
                    output=tmp_path / "big", name="big")
    with pytest.raises(ValueError, match=r"member big-001 \(particles.spacing=0.5 m\) does "
                                         r"not fit in a worker \(2 GiB\)"):
        run_members(built.members, built.root, client=client, progress=False)
    assert all(read_status(m.directory(built.root))["status"] == "pending"
               for m in built.members)


def test_a_directory_that_is_not_a_study_is_never_written_into(tmp_path):
    (tmp_path / "mine.txt").write_text("not a study")
    with pytest.raises(ValueError, match="not a study's .* not empty"):
        prepare(coarse_case(), {"fluid.oil.viscosity": ["2 cP"]}, output=tmp_path, name="s")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.txt"]
