"""Running a study's members on dask.distributed: one task per member, retries, progress.

:func:`run_members` submits every unfinished member to a ``distributed.Client`` — a
``LocalCluster`` it starts itself (one worker process per core, one thread each: resim's
solvers are single-threaded per run, so processes are what parallelise) or the client
given (``client=``, or ``scheduler="tcp://host:8786"`` for an existing cluster) — and
collects them as they finish under a progress bar. Each task is :func:`run_member`: it
runs one member's resolved case to its NetCDF file and records its status
(:mod:`resim.study.status`); a failure is caught and recorded with its message and
traceback, a worker that dies (killed, out of memory) is recorded by the client; a failed
member is submitted again up to ``retries`` times; the study always ends with every
member done or failed, never dies on one. An interrupted member file is continued
(``restart``) by the next attempt, so a resume does not redo finished records.

Members are refused before anything runs when they would need more memory than a worker
has (the run's own estimate, :func:`resim.scene.model.check_memory`).
"""

import os
import socket
import sys
import time
import traceback
from dataclasses import replace
from pathlib import Path

from .status import DONE, FAILED, RUNNING, is_finished, now, read_status, write_status

ENGINE_CONFIG = {"distributed.worker.daemon": False,
                 "distributed.scheduler.worker-ttl": None,
                 "distributed.worker.profile.enabled": False,
                 "distributed.worker.multiprocessing-method":
                     "fork" if sys.platform.startswith("linux") else "spawn"}
"""dask settings of the study's own cluster. The workers' statistical profiler is off: it
samples every thread's stack every 10 ms, taking the GIL from the member's run. On Linux the
workers are forked from the study's process, so they start with resim imported and its
kernels loaded (a worker's first member: 1.1 s instead of 2.7-3.8 s); elsewhere they are
spawned (fork is unsafe on macOS and absent on Windows)."""

CONNECT_TIMEOUT = "10s"
"""How long a scheduler address is tried before the study is refused."""


def run_member(directory, scene_path, output_path, own_cluster=True):
    """Run one member (a dask task; runs in a worker process): returns its status dict.

    The member's resolved TOML at ``scene_path`` is read and run to ``output_path``; an
    interrupted run file of this case is continued, any other file of ours replaced.
    Exceptions are caught and returned as a "failed" status with the traceback.
    """
    if own_cluster:
        from .. import numba_cache

        numba_cache.configure()
    started = time.perf_counter()
    previous = read_status(directory)
    attempts = int(previous.get("attempts", 0)) + 1
    write_status(directory, status=RUNNING, attempts=attempts, started=now(), finished=None,
                 host=socket.gethostname(), pid=os.getpid(), error=None, traceback=None)
    try:
        summary, restarted = _run_case(scene_path, output_path)
    except Exception as error:  # a member's failure is recorded, never raised to the study
        return write_status(directory, status=FAILED, finished=now(),
                            wall_seconds=time.perf_counter() - started,
                            error=f"{type(error).__name__}: {error}",
                            traceback=traceback.format_exc())
    return write_status(directory, status=DONE, finished=now(),
                        wall_seconds=time.perf_counter() - started, summary=summary.text(),
                        run_seconds=summary.total_seconds, restarted=restarted)


def _run_case(scene_path, output_path):
    """(RunSummary, whether a file was continued) of one member's run."""
    from ..io.netcdf import describe
    from ..scene.reader import load_case
    from ..simulator.run import RestartError, run_to_file

    case = load_case(scene_path)
    if Path(output_path).is_file():
        try:
            unfinished = describe(output_path).status != "complete"
        except Exception:   # damaged or not a run file: replaced (it is the member's path)
            unfinished = False
        if unfinished:
            try:
                return run_to_file(case, output_path, restart=True), True
            except RestartError:
                pass
    return run_to_file(case, output_path, overwrite=True), False


def run_members(members, root, *, client=None, scheduler=None, retries=1, progress=True,
                workers=None):
    """Run the unfinished ``members`` of the study at ``root``; returns {name: status}.

    client: a ``distributed.Client`` to use; scheduler: the address of one to connect to;
    neither: a LocalCluster of ``workers`` processes (default: the machine's cores) with one
    thread each, closed at the end. retries: further attempts of a failed member.
    """
    todo = [m for m in members if not is_finished(m.directory(root), m.output_path(root))]
    statuses = {m.name: read_status(m.directory(root)) for m in members}
    if not todo:
        return statuses
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f"study retries: expected a non-negative integer, got {retries!r}")
    with _client(client, scheduler, workers) as (dask_client, own):
        check_worker_memory(todo, dask_client)
        statuses.update(_collect(todo, root, dask_client, own, retries, progress))
    return statuses


def _collect(todo, root, client, own, retries, progress):
    from distributed import as_completed
    from tqdm import tqdm

    by_key, attempts, results = {}, {}, {}

    def submit(member):
        attempts[member.name] = attempts.get(member.name, 0) + 1
        future = client.submit(run_member, str(member.directory(root)),
                               str(member.scene_path(root)), str(member.output_path(root)),
                               own, key=f"{member.name}-{attempts[member.name]}-{time.time_ns()}",
                               pure=False, retries=0)
        by_key[future.key] = member
        return future

    queue = as_completed([submit(member) for member in todo])
    bar = tqdm(total=len(todo), unit="member", desc="study", disable=not progress,
               dynamic_ncols=True)
    failed = 0
    try:
        for future in queue:
            member = by_key.pop(future.key)
            status = _outcome(future, member, root)
            if status.get("status") == FAILED and attempts[member.name] <= retries:
                queue.add(submit(member))
                continue
            results[member.name] = status
            failed += status.get("status") == FAILED
            bar.update(1)
            bar.set_postfix(failed=failed)
    except BaseException:
        for future in list(queue.futures):
            future.cancel()
        raise
    finally:
        bar.close()
    return results


def _outcome(future, member, root):
    """The status a finished future reports; a task that raised (its worker died) is
    recorded as failed here, since the worker could not."""
    try:
        return future.result()
    except Exception as error:  # KilledWorker, a lost connection: the member did not finish
        return write_status(member.directory(root), status=FAILED, finished=now(),
                            error=f"the worker running it died or was lost "
                                  f"({type(error).__name__}: {error})",
                            traceback=traceback.format_exc())


class _client:
    """Context manager: (client, whether the study started the cluster)."""

    def __init__(self, client, scheduler, workers):
        self.client, self.scheduler, self.workers = client, scheduler, workers
        self.cluster = None

    def __enter__(self):
        import dask
        from distributed import Client, LocalCluster

        if self.client is not None:
            return self.client, False
        if self.scheduler is not None:
            try:
                self.client = Client(self.scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError) as error:
                raise ValueError(f"study scheduler {self.scheduler!r}: cannot connect within "
                                 f"{CONNECT_TIMEOUT} ({error}); give the address of a running "
                                 "dask scheduler (e.g. tcp://host:8786) or none for a local "
                                 "cluster") from None
            return self.client, False
        from .. import numba_cache

        numba_cache.configure()          # inherited by the workers this study starts
        workers = self.workers or os.cpu_count() or 1
        with dask.config.set(ENGINE_CONFIG):
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                        processes=True, dashboard_address=None)
        self.client = Client(self.cluster)
        return self.client, True

    def __exit__(self, *exc):
        if self.cluster is not None:
            self.client.close()
            self.cluster.close()
        elif self.scheduler is not None:
            self.client.close()
        return False


def check_worker_memory(members, client):
    """Raise ValueError naming the first member whose run would need more memory than the
    smallest worker has (the run's own estimate of its peak)."""
    from ..scene.model import check_memory

    limits = [info.get("memory_limit") for info in
              client.scheduler_info().get("workers", {}).values()]
    limits = [limit for limit in limits if limit]
    if not limits:
        return
    limit = min(limits)
    for member in members:
        particles = replace(member.case.particles, max_memory=float(limit))
        try:
            check_memory(member.case.model, particles, "particles")
        except ValueError as error:
            raise ValueError(f"study member {member.name} ({member.label}) does not fit in a "
                             f"worker ({limit / 2**30:.3g} GiB): {error}") from None


__all__ = ["run_member", "run_members", "check_worker_memory"]
