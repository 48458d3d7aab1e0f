"""Faults around a run: signals, kill -9 and restart, two writers, overwriting, restart
mismatches, ill-posed runs and cross-flow accounting. Each test failed (or passed silently)
before: files were overwritten without a word, a second writer corrupted the first's file,
SIGINT printed a traceback from inside pyamg, --restart appended a duplicate record to a
finished run or loaded a zero-filled one, and a run with nothing fixing its pressure
recorded 0 Pa."""

import hashlib
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import xarray as xr

import resim
from resim.io.netcdf import describe
from resim.scene.reader import load_case
from resim.simulator.errors import IllPosedError

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "cases"
DAY = 86400.0


def scene(tmp_path, name="quarter_five_spot", **replace):
    """A copy of a shipped scene in tmp_path with its model path made absolute and the
    given 'old -> new' text replacements."""
    text = (CASES / f"{name}.toml").read_text()
    text = text.replace('"../models/', f'"{ROOT}/models/')
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def coarse(end_pvi=0.1, spacing=40.0):
    case = load_case(CASES / "quarter_five_spot.toml")
    case.particles.spacing = spacing
    case.schedule.end_pvi = end_pvi
    return case


def digest(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def start_run(scene_path, output):
    """``resim run SCENE -o OUTPUT --quiet`` started in a subprocess (pipes for its output)."""
    return subprocess.Popen([sys.executable, "-m", "resim.cli", "run", str(scene_path), "-o",
                             str(output), "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def cli(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "resim.cli", "run", *map(str, args)],
                          capture_output=True, text=True, timeout=300, **kwargs)


# ---------------------------------------------------------------------------- overwriting

def test_an_existing_file_that_is_not_a_run_is_never_overwritten(tmp_path):
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes")
    with pytest.raises(resim.OutputError, match="is not a resim run file; it is not overwritten"):
        resim.run(coarse(), notes)
    assert notes.read_text() == "my notes"


def test_the_scene_is_never_an_output_even_with_overwrite(tmp_path):
    path = scene(tmp_path)
    before = path.read_text()
    done = cli(path, "-o", path, "--overwrite", "--quiet")
    assert done.returncode == 1 and "is an input of this run" in done.stderr
    assert "Traceback" not in done.stderr
    assert path.read_text() == before


def test_a_crashed_run_is_not_wiped_by_a_rerun_without_restart(tmp_path):
    path = tmp_path / "run.nc"
    resim.run(coarse(0.1), path)
    with h5py.File(path, "a") as f:            # as a run killed before its end leaves it
        f.attrs["run_status"] = "running"
    before = digest(path)
    with pytest.raises(resim.OutputError, match="unfinished run of this case .* --restart"):
        resim.run(coarse(0.1), path)
    assert digest(path) == before
    resim.run(coarse(0.1), path, overwrite=True)       # only on request
    assert describe(path).status == "complete"


def test_a_finished_run_of_the_same_case_is_replaced_and_another_case_is_not(tmp_path):
    path = tmp_path / "run.nc"
    resim.run(coarse(0.1), path)
    assert resim.run(coarse(0.1), path).sizes["time"] == 3
    other = coarse(0.1)
    other.fluid.oil.viscosity *= 2
    with pytest.raises(resim.OutputError, match=r"a run of another case \(differs in: fluids\)"):
        resim.run(other, path)


def test_dev_null_and_a_directory_are_refused_by_the_command(tmp_path):
    path = scene(tmp_path)
    for target, message in (("/dev/null", "not a regular file"),
                            (tmp_path, "is a directory")):
        done = cli(path, "-o", target, "--quiet")
        assert done.returncode == 1 and message in done.stderr, done.stderr
        assert "Traceback" not in done.stderr


# ---------------------------------------------------------------------------- restart checks

def test_restart_of_a_finished_run_changes_nothing(tmp_path):
    # before: a duplicate record (22 instead of 21), exit 0
    path = tmp_path / "run.nc"
    resim.run(coarse(0.1), path)
    before = digest(path)
    dataset, summary = resim.run(coarse(0.1), path, restart=True, return_summary=True)
    assert summary.finished_already and dataset.sizes["time"] == 3
    assert digest(path) == before


def test_restart_refuses_another_case_and_another_cloud_with_the_reason(tmp_path):
    path = tmp_path / "run.nc"
    resim.run(coarse(0.1), path)
    before = digest(path)
    with pytest.raises(resim.RestartError, match="holds 225 particles .* the case has 400"):
        resim.run(coarse(0.2, spacing=30.0), path, restart=True)
    moved = coarse(0.2)
    moved.wells[1].position = np.array([580.0, 600.0])
    with pytest.raises(resim.RestartError, match="differs from this case in its wells"):
        resim.run(moved, path, restart=True)
    assert digest(path) == before


def test_restart_refuses_a_zero_filled_record(tmp_path):
    # before: S = 0 was loaded and the run went on from it
    path = tmp_path / "run.nc"
    resim.run(coarse(0.1), path)
    with h5py.File(path, "a") as f:
        f.attrs["run_status"] = "running"
        f["water_saturation"][-1, :] = 0.0
    with pytest.raises(resim.RestartError, match="record 2 .* is damaged: its values do not "
                                                 "match their checksum"):
        resim.run(coarse(0.2), path, restart=True)


@pytest.mark.parametrize("content, message", [(None, "no output file"),
                                              (b"not netcdf", "is not a NetCDF-4/HDF5 file"),
                                              ("truncate", "truncated")])
def test_restart_refuses_missing_foreign_and_truncated_files(tmp_path, content, message):
    path = tmp_path / "run.nc"
    if content == "truncate":
        resim.run(coarse(0.1), path)
        path.write_bytes(path.read_bytes()[:60_000])
    elif content is not None:
        path.write_bytes(content)
    with pytest.raises(resim.RestartError, match=message):
        resim.run(coarse(0.2), path, restart=True)


def test_a_finished_run_whose_status_was_not_written_is_recognised_by_its_last_record(tmp_path):
    # killed between the last record and the status: before, --restart said "report times
    # must increase"
    path = tmp_path / "run.nc"
    resim.run(coarse(0.1), path)
    with h5py.File(path, "a") as f:
        f.attrs["run_status"] = "running"
    dataset, summary = resim.run(coarse(0.1), path, restart=True, return_summary=True)
    assert summary.finished_already and dataset.sizes["time"] == 3
    assert describe(path).status == "complete"


def test_a_complete_file_with_an_interrupted_last_record_is_continued(tmp_path):
    # the last record's time NaN (an append cut short): before, --restart called the run
    # finished and kept the NaN record
    path = tmp_path / "run.nc"
    reference = resim.run(coarse(0.1), tmp_path / "reference.nc")
    resim.run(coarse(0.1), path)
    with h5py.File(path, "a") as f:
        f["time"][-1] = np.nan
    assert describe(path).n_records == 2
    dataset = resim.run(coarse(0.1), path, restart=True)
    assert np.array_equal(dataset["time"].values, reference["time"].values)
    assert np.abs(dataset["water_saturation"].values[-1] -
                  reference["water_saturation"].values[-1]).max() <= 1e-12


def test_a_restart_that_extends_the_schedule_continues(tmp_path):
    path = tmp_path / "run.nc"
    resim.run(coarse(0.1), path)
    extended = resim.run(coarse(0.2), path, restart=True)
    assert extended.sizes["time"] == 5 and describe(path).status == "complete"


# ---------------------------------------------------------------------------- processes

def wait_for_records(path, count, process, timeout=120.0):
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        assert process.poll() is None, process.communicate()
        try:
            if describe(path).n_records >= count:
                return
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.2)
    raise AssertionError(f"{path} did not reach {count} records")


def long_scene(tmp_path):
    return scene(tmp_path, **{"report_every_pvi = 0.05": "report_every_pvi = 0.01"})


@pytest.mark.parametrize("signal_number, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_at_a_safe_point_with_one_line_and_restart_finishes(
        tmp_path, signal_number, code):
    path, output = long_scene(tmp_path), tmp_path / "run.nc"
    process = start_run(path, output)
    wait_for_records(output, 3, process)
    process.send_signal(signal_number)
    out, err = process.communicate(timeout=120)
    assert process.returncode == code, err
    name = signal.Signals(signal_number).name
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert f"stopped by {name} at t = " in err and "--restart" in err
    info = describe(output)
    assert info.status.startswith(f"stopped by {name}") and info.n_records >= 3
    assert not Path(str(output) + ".lock").exists()
    done = cli(path, "-o", output, "--restart", "--quiet")
    assert done.returncode == 0, done.stderr
    dataset = xr.open_dataset(output, engine="h5netcdf")
    with dataset:
        assert float(dataset["pvi"].values[-1]) == pytest.approx(1.0, rel=1e-10)
        assert np.abs(dataset["water_volume_balance_relative"].values).max() <= 1e-12
        assert np.all(np.diff(dataset["time"].values) > 0)
    assert describe(output).status == "complete"


class StopAfter:
    """Stop requests that arrive at the n-th check (a signal at a known point)."""

    def __init__(self, checks):
        self.checks, self.signal_name = checks, None

    def check(self):
        self.checks -= 1
        if self.checks <= 0:
            from resim.simulator.interrupts import RunInterrupted
            raise RunInterrupted("SIGTERM")


@pytest.mark.parametrize("name, checks", [("quarter_five_spot", 23), ("well_test_drawdown", 30)])
def test_a_stop_keeps_the_records_marks_the_file_and_the_restart_is_exact(
        tmp_path, monkeypatch, name, checks):
    from contextlib import contextmanager

    import resim.simulator.run as run_module

    def shipped():
        case = load_case(CASES / f"{name}.toml")
        case.particles.spacing = 40.0 if name == "quarter_five_spot" else 200.0
        return case

    continuous = resim.run(shipped(), tmp_path / "continuous.nc")

    @contextmanager
    def requests():
        yield StopAfter(checks)

    path = tmp_path / "stopped.nc"
    with monkeypatch.context() as patch:
        patch.setattr(run_module, "stop_requests", requests)
        with pytest.raises(resim.RunInterrupted) as stopped:
            resim.run(shipped(), path)
    stop, info = stopped.value, describe(path)
    assert info.status.startswith("stopped by SIGTERM at t = ")
    assert stop.records == info.n_records >= 1
    assert stop.last_record_time == info.last_time < stop.time     # stopped between reports
    with xr.open_dataset(path, engine="h5netcdf") as kept:        # the reports, no more
        assert np.array_equal(kept["time"].values, continuous["time"].values[:info.n_records])
    if name == "quarter_five_spot":
        assert 0 < stop.pvi < 1
        restarted = resim.run(shipped(), path, restart=True)
        for variable in ("water_saturation", "pressure", "cumulative_oil", "well_bhp"):
            a, b = restarted[variable].values, continuous[variable].values
            assert a.shape == b.shape and np.abs(a - b).max() <= 1e-12 * np.abs(b).max()


def test_kill_9_loses_nothing_written_and_the_restart_matches_the_continuous_run(tmp_path):
    path, output = long_scene(tmp_path), tmp_path / "killed.nc"
    process = start_run(path, output)
    wait_for_records(output, 4, process)
    process.send_signal(signal.SIGKILL)
    process.communicate(timeout=60)
    kept = describe(output)
    assert kept.status == "running" and kept.n_records >= 4
    # the lock of the killed run went with it: the restart takes the file over
    done = cli(path, "-o", output, "--restart", "--quiet")
    assert done.returncode == 0, done.stderr
    continuous = tmp_path / "continuous.nc"
    assert cli(path, "-o", continuous, "--quiet").returncode == 0
    with xr.open_dataset(output, engine="h5netcdf") as a, \
            xr.open_dataset(continuous, engine="h5netcdf") as b:
        assert a.sizes["time"] == b.sizes["time"]
        for name in ("water_saturation", "cumulative_oil", "well_bhp"):
            scale = float(np.abs(b[name].values).max())
            assert np.abs(a[name].values - b[name].values).max() <= 1e-9 * scale, name


def test_a_second_writer_is_refused_and_the_first_run_is_intact(tmp_path):
    # before: run A exited 0 with B's metadata and lost its records 0-900 days. The first
    # run is made far longer than the second one's start-up (120 x 120 particles) so that it
    # still holds the lock when the second tries it, however loaded the machine; it is
    # stopped by SIGTERM at the end.
    path = scene(tmp_path, **{"report_every_pvi = 0.05": "report_every_pvi = 0.01",
                              'spacing = "10 m"': 'spacing = "5 m"'})
    output = tmp_path / "shared.nc"
    first = start_run(path, output)
    wait_for_records(output, 2, first)
    second = cli(path, "-o", output, "--overwrite", "--quiet")
    assert second.returncode == 1
    assert f"being written by another resim run (pid {first.pid}" in second.stderr
    first.send_signal(signal.SIGTERM)
    first.communicate(timeout=120)
    with xr.open_dataset(output, engine="h5netcdf") as dataset:
        assert dataset["time"].values[0] == 0.0
        assert np.all(np.diff(dataset["time"].values) > 0)


def test_an_open_reader_does_not_kill_the_run(tmp_path):
    path, output = long_scene(tmp_path), tmp_path / "read.nc"
    process = start_run(path, output)
    wait_for_records(output, 2, process)
    with xr.open_dataset(output, engine="h5netcdf") as dataset:
        seen = dataset.sizes["time"]
        time.sleep(4.0)
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    assert "kept in memory" in err
    info = describe(output)
    assert info.status == "complete" and info.n_records == 101 > seen


# ---------------------------------------------------------------------------- ill-posed

def test_a_run_with_no_pressure_datum_is_refused_before_it_starts(tmp_path):
    # both wells on rate: before, the pressure was recorded as 0 Pa
    case = coarse()
    producer = case.wells[1]
    producer.bhp, producer.rate = None, case.wells[0].rate
    with pytest.raises(IllPosedError, match=r"at t = 0 day no open well holds a bottom-hole "
                                            r"pressure \(I1: rate, P1: rate\)"):
        resim.run(case, tmp_path / "x.nc")
    assert not (tmp_path / "x.nc").exists()


def test_wells_that_shut_each_other_out_are_refused_at_that_event(tmp_path):
    # an injector whose BHP is below the producer's: both would flow the wrong way, both
    # shut, and nothing holds the pressure (before: 0 Pa recorded, exit 0)
    case = coarse()
    injector = case.wells[0]
    injector.rate, injector.bhp_limit, injector.bhp = None, None, 100e5
    with pytest.raises(IllPosedError, match=r"I1: shut, P1: shut"):
        resim.run(case, tmp_path / "x.nc")


def test_wells_at_the_reservoir_pressure_leave_it_at_rest(tmp_path):
    # both wells on BHP 150 bar: before, the recorded pressure and BHP were 0 Pa
    case = coarse()
    injector = case.wells[0]
    injector.rate, injector.bhp_limit, injector.bhp = None, None, 150e5
    case.schedule.end_pvi, case.schedule.report_every_pvi = None, None
    case.schedule.end, case.schedule.report_every = 360 * DAY, 90 * DAY
    dataset, summary = resim.run(case, tmp_path / "rest.nc", return_summary=True)
    assert np.abs(dataset["pressure"].values / 150e5 - 1).max() <= 1e-12
    assert np.abs(dataset["well_bhp"].values / 150e5 - 1).max() <= 1e-12
    assert np.abs(dataset["well_water_rate"].values).max() <= 1e-12    # m3/s
    assert summary.conservation_error <= 1e-8      # over the rest floor (was 1.0)


def test_a_cross_flowing_producer_appears_in_the_well_and_field_volumes(tmp_path):
    # BHP 300 bar above a 250 bar compressible reservoir: the producer puts oil back.
    # Before, its rates and cumulatives were 0 at every record.
    path = scene(tmp_path, "compressible_depletion",
                 **{'rate = "300 m3/day"': 'bhp = "300 bar"\nallow_crossflow = true',
                    'bhp_limit = "100 bar"': "", 'spacing = "10 m"': 'spacing = "30 m"'})
    dataset = resim.run(path)
    oil = dataset["well_cumulative_oil"].values[:, 0]
    assert oil[-1] < -1000.0                           # m3 put back (measured -6634)
    assert np.allclose(dataset["cumulative_oil"].values, oil, rtol=1e-12, atol=1e-9)
    # the field rate is the interval's after the report, the well rate the record time's
    assert np.all(dataset["field_oil_rate"].values[1:] < 0)
    assert np.all(dataset["well_oil_rate"].values[1:, 0] < 0)
    rise = dataset["pressure"].mean("particle").values[-1] - 250e5
    assert 40e5 < rise < 50e5
    assert np.abs(dataset["water_volume_balance_relative"].values).max() <= 1e-12
