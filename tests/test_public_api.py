"""The public API: what ``import resim`` offers, that importing it changes nothing in the host
process, and that resim's BLAS thread limit holds inside its solves only."""

import inspect
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import threadpoolctl

import resim

PUBLIC = ["Case", "RunSummary", "SimulationError", "RunInterrupted", "RestartError",
          "OutputError", "cloud_from_points", "distorted_lattice",
          "inclusion_lattice", "lattice", "load_case", "loads_case", "perturbed_lattice",
          "run", "solve_pressure", "study", "breakthrough", "__version__"]


def test_the_public_api_is_exactly_the_documented_names():
    assert sorted(resim.__all__) == sorted(PUBLIC)
    for name in PUBLIC:
        assert getattr(resim, name) is not None
    with pytest.raises(AttributeError, match="public API"):
        resim.PressureSystem   # noqa: B018  (lives in resim.pressure.system)


def test_run_and_solve_pressure_keep_their_signatures():
    assert str(inspect.signature(resim.run)) == (
        "(case_or_path, output=None, *, restart=False, overwrite=False, progress=False, "
        "return_summary=False)")
    assert str(inspect.signature(resim.solve_pressure)) == (
        "(points, mobility, *, dirichlet=None, neumann=None, source=None, scheme='default', "
        "smoothing=None, volumes=None, solver='auto', nonlinear='newton', rtol=1e-10, "
        "initial=None, return_info=False)")


HOST = """
import json, os, sys
import numpy, scipy.sparse.linalg, threadpoolctl
def snapshot():
    return {"environ": dict(os.environ),
            "threads": sorted((i["internal_api"], i["num_threads"])
                              for i in threadpoolctl.threadpool_info())}
before = snapshot()
import resim
after = snapshot()
print(json.dumps({"same": before == after, "before": before["threads"], "after": after["threads"],
                  "numba": "numba" in sys.modules, "added": sorted(set(after["environ"]) -
                                                                 set(before["environ"]))}))
"""


def test_importing_resim_changes_nothing_in_the_host_process():
    environment = {key: value for key, value in os.environ.items()
                   if key not in ("NUMBA_CACHE_DIR", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    result = subprocess.run([sys.executable, "-c", HOST], capture_output=True, text=True,
                            env=environment, check=True)
    report = json.loads(result.stdout)
    assert report["same"], report
    assert report["added"] == []
    assert not report["numba"]          # nothing compiled is even loaded


def blas_threads():
    return {info["num_threads"] for info in threadpoolctl.threadpool_info()
            if info["user_api"] == "blas"}


@pytest.mark.skipif(os.cpu_count() < 2, reason="one core: BLAS runs one thread anyway")
def test_the_blas_limit_holds_inside_a_solve_and_is_lifted_after(monkeypatch):
    import resim.pressure.solve as solve_module

    seen = []
    real = solve_module.solve_linear

    def spying(*args, **kwargs):
        seen.append(blas_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(solve_module, "solve_linear", spying)
    cloud = resim.lattice([0.0, 0.0], [1.0, 1.0], 0.1)
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        outside = blas_threads()
        resim.solve_pressure(cloud, np.eye(2), dirichlet=(cloud.boundary_mask,
                                                          np.zeros(int(cloud.boundary_mask.sum()))))
        after = blas_threads()
    assert outside == {2} and after == {2}
    assert seen == [{1}]


@pytest.mark.skipif(os.cpu_count() < 2, reason="one core: BLAS runs one thread anyway")
def test_the_blas_limit_holds_inside_a_run(monkeypatch):
    import resim.simulator.pressure_solve as pressure_solve

    seen = []
    real = pressure_solve._solve

    def spying(*args, **kwargs):
        seen.append(blas_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(pressure_solve, "_solve", spying)
    case = resim.load_case(os.path.join(os.path.dirname(__file__), "..", "cases",
                                        "quarter_five_spot.toml"))
    case.particles.spacing = 60.0
    case.schedule.end_pvi = case.schedule.report_every_pvi = 0.05
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        resim.run(case)
        assert blas_threads() == {2}
    assert seen and all(threads == {1} for threads in seen)


def test_a_bad_thread_setting_is_refused(monkeypatch):
    from resim.pressure.threads import blas_threads as configured
    monkeypatch.setenv("RESIM_BLAS_THREADS", "many")
    with pytest.raises(ValueError, match="RESIM_BLAS_THREADS='many'"):
        configured()


def test_the_numba_cache_is_keyed_by_the_sources_and_a_user_setting_wins(monkeypatch):
    from resim import numba_cache
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    numba_cache.configure()
    assert os.environ["NUMBA_CACHE_DIR"] == numba_cache.cache_directory()
    assert os.path.basename(numba_cache.cache_directory()) != ""
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/elsewhere")
    numba_cache.configure()
    assert os.environ["NUMBA_CACHE_DIR"] == "/elsewhere"
