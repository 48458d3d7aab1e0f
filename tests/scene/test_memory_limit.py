"""A cloud that would not fit in memory is refused when the scene is read, with the
numbers; before, `spacing = "0.02 m"` on a 600 m model tried a 6.7 GiB allocation and died
with MemoryError."""

import time
from pathlib import Path

import pytest

from resim.scene import model as scene_model
from resim.scene.reader import load_case

CASES = Path(__file__).resolve().parents[2] / "cases"


def scene_with(tmp_path, particles):
    text = (CASES / "quarter_five_spot.toml").read_text()
    text = text.replace('"../models/', f'"{CASES.parent}/models/')
    text = text.replace('spacing = "10 m"', particles)
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


def test_a_huge_cloud_is_refused_at_once_with_its_count_and_a_spacing_that_fits(tmp_path):
    start = time.perf_counter()
    with pytest.raises(ValueError) as error:
        load_case(scene_with(tmp_path, 'spacing = "0.02 m"'))
    assert time.perf_counter() - start < 5.0
    text = str(error.value)
    assert "case.toml: particles.spacing: 0.02 m gives 9e+08 particles (30000 x 30000)" in text
    assert "Use a spacing of at least" in text and "particles.max_memory" in text


def test_the_estimate_is_the_measured_bytes_per_particle():
    case = load_case(CASES / "quarter_five_spot.toml")
    per_axis, count = scene_model.particle_count(case.model, case.particles)
    assert per_axis.tolist() == [60, 60] and count == 3600
    # 2D quarter five-spot measured 459 MB at 40,000 particles, 734 MB at 160,000
    for n, measured in ((40_000, 459e6 * 1.024), (160_000, 734e6 * 1.024)):
        estimate = scene_model.MEMORY_BASE + scene_model.MEMORY_PER_PARTICLE[2] * n
        assert measured <= estimate <= 1.25 * measured


def test_max_memory_overrides_the_default_limit_both_ways(tmp_path):
    with pytest.raises(ValueError, match=r"the run may use particles.max_memory = 0.5 GiB"):
        load_case(scene_with(tmp_path, 'spacing = "1 m"\nmax_memory = "0.5 GiB"'))
    case = load_case(scene_with(tmp_path, 'spacing = "10 m"\nmax_memory = "16 GiB"'))
    assert case.particles.max_memory == 16 * 2**30
    with pytest.raises(ValueError, match="particles.max_memory"):
        load_case(scene_with(tmp_path, 'spacing = "10 m"\nmax_memory = "-1 GiB"'))
