"""Every benchmark driver still runs: each on a tiny size, in a subprocess, exit code 0 and the
table it exists for. They measure nothing here; they only may not break unnoticed."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import resim

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"

SMOKE = {
    "pressure_scaling.py": (["--sizes", "21,31"], "Growth exponent of total time"),
    "pressure_update_cost.py": (["--spacing", "60", "--end-pvi", "0.05"], "| assembly |"),
    "pressure_updates.py": (["--spacing", "60", "--end-pvi", "0.1", "--tolerances", "0.02,0.1"],
                            "| mobility_change |"),
    "impes_reference.py": (["--quick", "--no-darts", "--sides", "10"], "## Work-precision"),
    "effects_cost.py": (["--smoke"], "| pressure-dependence | with (newton) |"),
    "nonlinear_methods.py": (["--spacing", "60", "--end-pvi", "0.05"], "Newton / Picard"),
    "heterogeneous_peer.py": (["--smoke"], "## Producers (one row per resolution, producer and "
                                           "simulator)"),
    "fault_campaign.py": (["--quick", "--workdir", "{tmp}/work", "--output", "{tmp}/trials.csv"],
                          "0 neither fine nor a clear error"),
    "output_cost.py": (["--spacing", "60", "--end-pvi", "0.2", "--report-every-pvi", "0.05",
                        "--repeat", "1"], "| output share | ms per record |"),
    "memory_peak.py": (["--side", "20"], "| first pressure update |"),
    "study_sweep.py": (["--members", "2", "--spacing", "60", "--workers", "1", "--sample", "2"],
                       "members' mean solo time"),
    "grid_vs_tpfa.py": (["--decks", "models/grids/uniform_box.grdecl"], "| uniform_box |"),
}


def test_every_benchmark_has_a_smoke_run():
    assert {path.name for path in BENCHMARKS.glob("*.py")} == set(SMOKE)


@pytest.mark.parametrize("script", sorted(SMOKE))
def test_the_benchmark_runs_on_a_tiny_size(script, tmp_path):
    arguments, expected = SMOKE[script]
    arguments = [argument.replace("{tmp}", str(tmp_path)) for argument in arguments]
    environment = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    result = subprocess.run([sys.executable, str(BENCHMARKS / script), *arguments], cwd=ROOT,
                            capture_output=True, text=True, timeout=300, env=environment)
    assert result.returncode == 0, result.stderr[-3000:]
    assert expected in result.stdout, result.stdout[-3000:]


@pytest.fixture(scope="module")
def impes_reference():
    spec = importlib.util.spec_from_file_location("impes_reference",
                                                  BENCHMARKS / "impes_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_peer_scenario_of_the_reference_case_is_plain_json(impes_reference):
    """The open-DARTS worker gets the scenario as JSON; building it broke once unnoticed
    (densities read from the fluid, which has only viscosities since they moved to the
    gravity effect)."""
    case = resim.load_case(ROOT / "cases" / "quarter_five_spot.toml")
    scenario = json.loads(json.dumps(impes_reference.scenario_of(case)))
    assert scenario["permeability"] == pytest.approx(300 * 9.869233e-16)
    assert scenario["porosity"] == pytest.approx(0.2)
    assert scenario["water_viscosity"] == pytest.approx(1e-3)
    assert scenario["oil_viscosity"] == pytest.approx(5e-3)
    assert (scenario["water_density"], scenario["oil_density"]) == (1000.0, 800.0)
    assert scenario["initial_water_saturation"] == pytest.approx(0.1)
    assert scenario["end_pvi"] == pytest.approx(1.0)
    assert [well["type"] for well in scenario["wells"]] == ["injector", "producer"]
    assert scenario["wells"][0]["rate"] == pytest.approx(200 / 86400)


def test_the_peer_scenario_takes_its_densities_from_the_gravity_effect(impes_reference):
    from resim.effects.gravity import GravityParameters

    case = resim.load_case(ROOT / "cases" / "quarter_five_spot.toml")
    case.effects["gravity"] = GravityParameters(water_density=1050.0, oil_density=700.0)
    scenario = impes_reference.scenario_of(case)
    assert (scenario["water_density"], scenario["oil_density"]) == (1050.0, 700.0)


@pytest.mark.skipif(importlib.util.find_spec("darts") is not None,
                    reason="open-DARTS is installed here: the worker would run it")
def test_the_peer_worker_needs_no_resim(tmp_path):
    """The open-DARTS worker runs in open-DARTS' own virtualenv, where resim is not installed:
    it may not import resim (it did, at the module's top, and worked only from the repo root)."""
    code = ("import runpy, sys; sys.modules['resim'] = None; "
            f"sys.argv = ['impes_reference.py', '--worker', 'darts', '--spacing', '60', "
            "'--scenario', '{}']; "
            f"runpy.run_path({str(BENCHMARKS / 'impes_reference.py')!r}, run_name='__main__')")
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr[-3000:]
    assert '@@RESULT@@ {"missing": "ModuleNotFoundError' in result.stdout


def test_the_equal_error_time_is_read_log_log_from_the_work_precision_curve(impes_reference):
    # seconds, error: the third point is slower and less accurate than the second (off the curve)
    front = impes_reference.pareto_front([(1.0, 1e-2), (10.0, 1e-4), (20.0, 1e-3)])
    assert front == [(1.0, 1e-2), (10.0, 1e-4)]
    seconds, bound = impes_reference.seconds_at_error(front, 1e-3)
    assert (seconds, bound) == (pytest.approx(10 ** 0.5), "=")
    assert impes_reference.seconds_at_error(front, 0.1) == (1.0, "<=")
    assert impes_reference.seconds_at_error(front, 1e-5) == (None, "not reached")


def test_the_work_precision_and_target_tables_from_runs(impes_reference):
    def run(side, seconds, breakthrough, cut, recovery, **extra):
        return {"n_side": side, "total_s": seconds, "cpu_s": seconds,
                "breakthrough_pvi": breakthrough,
                "water_cut": cut, "recovery": recovery, **extra}

    peer = [run(30, 1.0, 0.30, 0.85, 0.57), run(60, 4.0, 0.31, 0.86, 0.58),
            run(120, 30.0, 0.318, 0.864, 0.585), run(240, 300.0, 0.32, 0.866, 0.586)]
    resim_runs = [run(30, 0.2, 0.301, 0.851, 0.571, order=1, transport="local-implicit"),
                  run(120, 12.0, 0.319, 0.865, 0.5855, order=1, transport="local-implicit"),
                  {"n_side": 120, "order": 2, "transport": "local-implicit",
                   "unavailable": "unavailable: this resim has no numerics.transport_order"}]
    reference = impes_reference.errors_against(peer, peer[-1])[-1]
    impes_reference.errors_against(resim_runs[:2], reference)
    rows = impes_reference.equal_error_rows(resim_runs[:2], peer[:3])
    assert len(rows) == 9
    # resim's 30x30 run is more accurate than the peer's in 1/5 of its time: a bound
    assert (rows[0]["ratio"], rows[0]["bound"]) == (pytest.approx(0.2), "<=")
    table = impes_reference.equal_error_table({"resim order 1 LI": rows})
    assert "PASS" in table
    lines = impes_reference.target_lines(resim_runs, peer, {"resim order 1 LI": rows})
    assert any("resim/DARTS 0.400" in line and "faster: FAIL" in line for line in lines)
    assert any("all within 0.005: PASS" in line for line in lines)
    assert any("order 2 LI 120x120: not measured" in line for line in lines)
    assert "reference" in impes_reference.work_precision_table(
        reference, {"resim order 1 LI": resim_runs[:2]}, peer)
    assert "unavailable" in impes_reference.ratio_table(resim_runs, peer)
