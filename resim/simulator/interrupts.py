"""Stopping a run at a safe point on SIGINT or SIGTERM.

:func:`stop_requests` installs handlers for the run's life (main thread only; elsewhere,
e.g. a worker thread of a study, it changes nothing): the first signal only records a
request, which the stepper checks between transport sub-steps and after pressure updates
(:meth:`StopRequests.check` raises :class:`RunInterrupted` there), so the run stops with
its state consistent and its output flushed. A second SIGINT interrupts at once
(``KeyboardInterrupt``), for a run stuck in a long solve. The old handlers come back when
the run ends.
"""

import signal
import threading
from contextlib import contextmanager

EXIT_CODES = {"SIGINT": 130, "SIGTERM": 143}
"""Exit codes of ``resim run`` stopped by a signal (128 + the signal number)."""


class RunInterrupted(Exception):
    """A run stopped by a signal at a safe point; ``signal_name``, ``exit_code``, and after
    the run has flushed its output ``time`` [s], ``records`` and ``path`` (set by the run)."""

    def __init__(self, signal_name):
        super().__init__(f"stopped by {signal_name}")
        self.signal_name = signal_name
        self.exit_code = EXIT_CODES[signal_name]
        self.time = None
        self.last_record_time = None
        self.pvi = None
        self.records = None
        self.path = None


class StopRequests:
    """The signal received so far (None: run on)."""

    def __init__(self):
        self.signal_name = None

    def check(self):
        """Raise :class:`RunInterrupted` if a stop was requested."""
        if self.signal_name is not None:
            raise RunInterrupted(self.signal_name)


NEVER = StopRequests()
"""Requests that never come (a stepper called without :func:`stop_requests`)."""


@contextmanager
def stop_requests():
    """A :class:`StopRequests` fed by SIGINT and SIGTERM for the ``with`` block."""
    requests = StopRequests()
    if threading.current_thread() is not threading.main_thread():
        yield requests
        return

    def handler(number, frame):
        name = signal.Signals(number).name
        if requests.signal_name == "SIGINT" and name == "SIGINT":
            raise KeyboardInterrupt
        requests.signal_name = requests.signal_name or name

    previous = {number: signal.signal(number, handler)
                for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield requests
    finally:
        for number, old in previous.items():
            signal.signal(number, old)
