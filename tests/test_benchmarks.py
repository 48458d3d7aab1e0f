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
    "impes_reference.py": (["--spacings", "60", "--transport", "local-implicit", "--no-darts",
                            "--report-every-pvi", "0.1"], "Quarter five-spot to 1 PVI"),
    "effects_cost.py": (["--smoke"], "| pressure-dependence | with (newton) |"),
    "nonlinear_methods.py": (["--spacing", "60", "--end-pvi", "0.05"], "Newton / Picard"),
    "heterogeneous_peer.py": (["--smoke"], "## Producers (one row per resolution, producer and "
                                           "simulator)"),
    "fault_campaign.py": (["--quick", "--workdir", "{tmp}/work", "--output", "{tmp}/trials.csv"],
                          "0 neither fine nor a clear error"),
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


def test_the_peer_scenario_of_the_reference_case_is_plain_json():
    """The open-DARTS worker gets the scenario as JSON; building it broke once unnoticed."""
    spec = importlib.util.spec_from_file_location("impes_reference",
                                                  BENCHMARKS / "impes_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    case = resim.load_case(ROOT / "cases" / "quarter_five_spot.toml")
    scenario = json.loads(json.dumps(module.scenario_of(case)))
    assert scenario["permeability"] == pytest.approx(300 * 9.869233e-16)
    assert scenario["water_viscosity"] == pytest.approx(1e-3)
    assert [well["type"] for well in scenario["wells"]] == ["injector", "producer"]
