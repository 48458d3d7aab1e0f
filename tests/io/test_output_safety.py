"""Faults under the writer: a full filesystem, a deleted or replaced file, a reader holding
the file, damaged records, a second writer, paths that are not files. Each failed (or
passed silently) before the guard existed; each must end in a clear error, with the earlier
records intact, or in every record written."""

import os
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest
import xarray as xr

from resim.io import guard
from resim.io.guard import OutputBusyError, OutputError, OutputLock, check_output_path
from resim.io.netcdf import TimeSeriesWriter, describe, read_last_state, set_attributes

N = 2000


def writer_at(path):
    return TimeSeriesWriter(path, np.random.default_rng(0).random((N, 2)), ["I1", "P1"],
                            {"run_fingerprint": "{}"})


def record(k):
    return {"pressure": np.full(N, 1e7 + k), "water_saturation": np.full(N, 0.2 + 0.01 * k),
            "pvi": 0.1 * k}


def records_in(path):
    with xr.open_dataset(path, engine="h5netcdf") as dataset:
        return dataset["time"].values.copy(), dataset["water_saturation"].values.copy()


# ---------------------------------------------------------------------------- full disk

FILL = textwrap.dedent("""
    import resource, sys
    import numpy as np
    from resim.io.netcdf import TimeSeriesWriter
    from resim.io.guard import OutputError
    path, limit = sys.argv[1], int(sys.argv[2])
    N = 20000
    writer = TimeSeriesWriter(path, np.random.default_rng(0).random((N, 2)), ["W"], {})
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    try:
        for k in range(100):
            writer.append(float(k + 1), {"pressure": np.full(N, 1.0 + k),
                                         "water_saturation": np.full(N, 0.5)})
    except OutputError as error:
        print("OUTPUT ERROR", k, error)
        sys.exit(3)
""")


def test_a_full_filesystem_stops_with_a_clear_error_and_keeps_every_earlier_record(tmp_path):
    # RLIMIT_FSIZE makes the kernel refuse writes past 6 MiB, as a full disk does (EFBIG
    # instead of ENOSPC); before the guard, h5py's errors were only printed ("Exception
    # ignored") and the records after the failure were zero-filled or the file unreadable
    path = tmp_path / "full.nc"
    done = subprocess.run([sys.executable, "-c", FILL, str(path), str(6 << 20)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 3, done.stdout + done.stderr
    assert "file size limit" in done.stdout and "intact" in done.stdout
    assert "Exception ignored" not in done.stderr
    times, saturation = records_in(path)
    k = int(done.stdout.split()[2])
    assert k >= 5 and times.tolist() == [float(i + 1) for i in range(k)]
    assert np.all(saturation == 0.5)
    time_read, values, count = read_last_state(path)      # checksum verified
    assert count == k and values["pressure"][0] == float(k)


def test_a_write_failure_past_the_room_check_is_raised_not_printed(tmp_path, monkeypatch):
    # the check bypassed (as if another process filled the disk in between): the HDF5
    # error comes from destructors; it must still be raised as OutputError
    path = tmp_path / "fail.nc"
    script = FILL.replace("from resim.io.guard import OutputError",
                          "from resim.io.guard import OutputError\n"
                          "import resim.io.netcdf as netcdf\n"
                          "netcdf.check_room = lambda *a: None").replace(
        'print("OUTPUT ERROR", k, error)',
        'print("OUTPUT ERROR", k, error, error.damaged, flush=True); import os; os._exit(3)')
    done = subprocess.run([sys.executable, "-c", script, str(path), str(4 << 20)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 3, done.stdout + done.stderr
    assert "writing record" in done.stdout and "File too large" in done.stdout
    assert done.stdout.strip().endswith("True")         # flagged: a command exits at once


def test_room_is_checked_before_anything_is_written(tmp_path, monkeypatch):
    path = tmp_path / "room.nc"
    writer = writer_at(path)
    writer.append(1.0, record(1))

    class Full:
        f_bavail, f_frsize = 10, 4096

    monkeypatch.setattr(guard.os, "statvfs", lambda _: Full)
    before = path.read_bytes()
    with pytest.raises(OutputError, match=r"disk full: 0\.0 MiB free .* intact"):
        writer.append(2.0, record(2))
    assert path.read_bytes() == before


# ---------------------------------------------------------------------------- file identity

def test_a_deleted_output_stops_the_run_with_a_clear_error(tmp_path):
    path = tmp_path / "gone.nc"
    writer = writer_at(path)
    writer.append(1.0, record(1))
    path.unlink()
    with pytest.raises(OutputError, match="was deleted during the run"):
        writer.append(2.0, record(2))
    assert not path.exists()          # not silently re-created without its records


def test_a_replaced_output_is_not_written_into(tmp_path):
    path = tmp_path / "swap.nc"
    writer = writer_at(path)
    writer.append(1.0, record(1))
    path.unlink()
    path.write_text("someone else's file")
    with pytest.raises(OutputError, match="replaced or changed by another process"):
        writer.append(2.0, record(2))
    assert path.read_text() == "someone else's file"


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores file permissions")
def test_a_read_only_output_gives_the_cause(tmp_path):
    path = tmp_path / "ro.nc"
    writer = writer_at(path)
    writer.append(1.0, record(1))
    path.chmod(0o444)
    with pytest.raises(OutputError, match="ro.nc"):
        writer.append(2.0, record(2))


# ---------------------------------------------------------------------------- readers

HOLD = textwrap.dedent("""
    import sys, time
    import xarray as xr
    with xr.open_dataset(sys.argv[1], engine="h5netcdf") as dataset:
        dataset["time"].values
        print("open", flush=True)
        time.sleep(float(sys.argv[2]))
""")


def hold(path, seconds):
    reader = subprocess.Popen([sys.executable, "-c", HOLD, str(path), str(seconds)],
                              stdout=subprocess.PIPE, text=True)
    assert reader.stdout.readline().strip() == "open"
    return reader


def test_a_reader_holding_the_file_delays_records_and_never_kills_the_run(tmp_path):
    # before: the next append died with an HDF5 lock error
    path = tmp_path / "read.nc"
    writer = writer_at(path)
    writer.append(1.0, record(1))
    reader = hold(path, 3.0)
    start = time.monotonic()
    writer.append(2.0, record(2))           # back-off, then kept in memory
    writer.append(3.0, record(3))
    assert len(writer.pending) == 2 and time.monotonic() - start < 3.0
    writer.close(wait=30.0)                 # written once the reader lets go
    reader.wait(timeout=30)
    times, saturation = records_in(path)
    assert times.tolist() == [1.0, 2.0, 3.0]
    assert np.allclose(saturation[:, 0], [0.21, 0.22, 0.23], rtol=0, atol=1e-15)
    assert writer.pending == []


def test_a_reader_that_never_lets_go_still_gets_every_record_written(tmp_path):
    # at the end the records are written past HDF5's lock; the reader keeps its view
    path = tmp_path / "stuck.nc"
    writer = writer_at(path)
    writer.append(1.0, record(1))
    reader = hold(path, 6.0)
    writer.append(2.0, record(2))
    with pytest.raises(OutputError, match=r"1 record\(s\) from t = 2 s .* --restart"):
        writer.close(wait=0.5, force=False)
    writer.close(wait=0.5)
    assert writer.pending == []
    assert reader.poll() is None                      # still holding it
    assert records_in(path)[0].tolist() == [1.0, 2.0]
    reader.wait(timeout=30)


# ---------------------------------------------------------------------------- damage

def test_a_zero_filled_record_fails_its_checksum(tmp_path):
    # what a full disk left behind before: valid time, all-zero values
    path = tmp_path / "zeros.nc"
    writer = writer_at(path)
    for k in (1, 2):
        writer.append(float(k), record(k))
    with h5py.File(path, "a") as f:
        f["water_saturation"][1, :] = 0.0
        f["pressure"][1, :] = 0.0
    with pytest.raises(OutputError, match=r"record 1 \(t = 2 s\) .* damaged"):
        read_last_state(path)


def test_not_netcdf_truncated_and_missing_files_are_named(tmp_path):
    (tmp_path / "notes.txt").write_text("notes")
    with pytest.raises(OutputError, match="is not a NetCDF-4/HDF5 file"):
        describe(tmp_path / "notes.txt")
    path = tmp_path / "whole.nc"
    writer_at(path).append(1.0, record(1))
    (tmp_path / "cut.nc").write_bytes(path.read_bytes()[:50_000])
    with pytest.raises(OutputError, match="cut.nc"):
        describe(tmp_path / "cut.nc")
    with pytest.raises(FileNotFoundError, match="no output file"):
        describe(tmp_path / "none.nc")


def test_run_status_and_fingerprint_are_read_back(tmp_path):
    path = tmp_path / "status.nc"
    writer_at(path).append(5.0, record(1))
    info = describe(path)
    assert (info.status, info.fingerprint, info.n_records, info.last_time) == \
        ("running", {}, 1, 5.0)
    assert set_attributes(path, run_status="complete")
    assert describe(path).status == "complete"


# ---------------------------------------------------------------------------- locks, paths

def test_a_second_writer_is_refused_naming_the_first(tmp_path):
    path = tmp_path / "busy.nc"
    with OutputLock(path, "case A"):
        other = subprocess.run(
            [sys.executable, "-c", "import sys; from resim.io.guard import OutputLock; "
             "OutputLock(sys.argv[1], 'case B')", str(path)],
            capture_output=True, text=True, timeout=60)
        assert other.returncode != 0
        assert "being written by another resim run" in other.stderr
        assert f"pid {os.getpid()}" in other.stderr and "case A" in other.stderr
    assert not (tmp_path / "busy.nc.lock").exists()
    with OutputLock(path, "case B"):      # free again
        pass


def test_a_stale_lock_of_a_killed_run_is_taken_over_but_a_foreign_file_is_not(tmp_path):
    path = tmp_path / "stale.nc"
    subprocess.run([sys.executable, "-c", "import os, sys; from resim.io.guard import "
                    "OutputLock; OutputLock(sys.argv[1], 'killed'); os._exit(9)", str(path)],
                   timeout=60)
    assert (tmp_path / "stale.nc.lock").exists()
    with OutputLock(path, "next"):
        pass
    (tmp_path / "stale.nc.lock").write_text("my notes")
    with pytest.raises(OutputError, match="is not a resim lock file"):
        OutputLock(path, "next")
    assert (tmp_path / "stale.nc.lock").read_text() == "my notes"


@pytest.mark.parametrize("target, message", [("/dev/null", "not a regular file"),
                                             ("dir", "is a directory")])
def test_devices_and_directories_are_not_outputs(tmp_path, target, message):
    # before: -o /dev/null segfaulted
    path = tmp_path / target if target == "dir" else target
    if target == "dir":
        path.mkdir()
    with pytest.raises(OutputError, match=message):
        check_output_path(path)


def test_an_output_in_a_missing_directory_names_the_directory(tmp_path):
    with pytest.raises(OutputError, match=r"its directory .*missing does not exist"):
        check_output_path(tmp_path / "missing" / "run.nc")


def test_an_input_file_is_never_an_output(tmp_path):
    scene = tmp_path / "case.toml"
    scene.write_text("x = 1")
    with pytest.raises(OutputError, match="is an input of this run"):
        check_output_path(tmp_path / "." / "case.toml", [scene])


def test_a_busy_lock_error_is_its_own_type(tmp_path):
    path = tmp_path / "x.nc"
    with OutputLock(path, "a"):
        with pytest.raises(OutputBusyError):
            # flock conflicts between two open file descriptions in one process too
            OutputLock(path, "b")
