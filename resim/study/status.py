"""Member status files and the study's status table.

Each member directory holds ``status.json``, replaced atomically (written beside, then
renamed) at every change, so a killed study leaves every file whole:

==============  ==============================================================================
key             meaning
==============  ==============================================================================
``status``      "pending", "running", "done" or "failed"
``attempts``    runs started so far (a retry or a resume adds one)
``error``       the last failure's message (None when done); ``traceback`` its traceback
``started``     ISO time the last attempt started; ``finished`` when it ended
``wall_seconds`` the last attempt's wall time [s]
``host``, ``pid`` where the last attempt ran
``summary``     the run's summary text (:meth:`resim.RunSummary.text`)
``restarted``   true when the attempt continued an interrupted run file (``--restart``)
==============  ==============================================================================

A member is *finished* when its status is "done" and its run file says ``complete``;
anything else (pending, failed, a "running" left by a killed study) is run again by a
resume.
"""

import json
import os
from datetime import datetime, timezone
from pathlib import Path

PENDING, RUNNING, DONE, FAILED = "pending", "running", "done", "failed"
STATUS_FILE = "status.json"


def now():
    """The current time as an ISO string (UTC, seconds)."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def read_status(directory):
    """The member's status dict ({"status": "pending"} when it has none yet)."""
    path = Path(directory) / STATUS_FILE
    if not path.is_file():
        return {"status": PENDING, "attempts": 0}
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {"status": PENDING, "attempts": 0, "error": f"{path} is not readable JSON"}


def write_status(directory, **changes):
    """Update the member's status file with ``changes`` (atomic); returns the new dict."""
    status = read_status(directory)
    status.update(changes)
    path = Path(directory) / STATUS_FILE
    temporary = path.with_name(f".{STATUS_FILE}.{os.getpid()}")
    temporary.write_text(json.dumps(status, indent=1, sort_keys=True), encoding="utf-8")
    os.replace(temporary, path)
    return status


def is_finished(directory, output):
    """True when the member is done and its run file is a complete run."""
    if read_status(directory).get("status") != DONE or not Path(output).is_file():
        return False
    import h5py

    try:                # the run file's own word (h5py: h5netcdf's open costs 30 ms here)
        with h5py.File(output, "r") as f:
            status = f.attrs.get("run_status")
    except Exception:   # a damaged or foreign file: not finished, the member runs again
        return False
    return (status.decode() if isinstance(status, bytes) else status) == "complete"


def status_table(members, root):
    """pandas DataFrame of the members' status, one row per member (index: name)."""
    import pandas as pd

    rows = []
    for member in members:
        status = read_status(member.directory(root))
        rows.append({"member": member.name, "status": status.get("status"),
                     "attempts": status.get("attempts", 0),
                     "wall_seconds": status.get("wall_seconds"),
                     "error": status.get("error"), "label": member.label})
    return pd.DataFrame(rows).set_index("member")


__all__ = ["PENDING", "RUNNING", "DONE", "FAILED", "read_status", "write_status",
           "is_finished", "status_table", "now"]
