"""The resolved case (resim.scene.writer): written and read back, equal to the bit."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from resim.scene.case import Numerics
from resim.scene.reader import load_case, loads_case
from resim.scene.writer import case_to_toml

CASES = sorted((Path(__file__).resolve().parents[2] / "cases").glob("*.toml"))


def assert_same(a, b, where="case"):
    """Every value of two cases equal, floats and arrays bit for bit (text, path, name
    aside); a transport order left to the scheme's default is written as the order that runs."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert np.array_equal(np.asarray(a), np.asarray(b)), where
    elif dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        derived = set()
        if isinstance(a, Numerics) and a.transport_order is None:
            assert b.transport_order == a.order and type(b.transport_order) is int, where
            derived = {"transport_order"}
        for item in dataclasses.fields(a):
            if item.name not in ("text", "path", "name", *derived):
                assert_same(getattr(a, item.name), getattr(b, item.name), f"{where}.{item.name}")
    elif isinstance(a, dict):
        assert list(a) == list(b), where
        for key in a:
            assert_same(a[key], b[key], f"{where}[{key}]")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for index, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{index}]")
    elif hasattr(a, "__dict__") and not isinstance(a, (str, int, float)):
        assert_same(vars(a), vars(b), where)
    else:
        assert type(a) is type(b) and a == b, (where, a, b)


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_every_shipped_case_reads_back_bit_for_bit(path, tmp_path):
    case = load_case(path)
    back = loads_case(case_to_toml(case), tmp_path / "resolved.toml")
    assert_same(case, back)


def test_resolved_text_is_si_with_units_named_and_self_contained():
    text = case_to_toml(load_case(CASES[[p.stem for p in CASES].index("quarter_five_spot")]))
    assert 'viscosity = "0.005 Pa*s"' in text
    assert 'value = "2.9607698001480393e-13 m**2"' in text     # 300 mD
    assert "[model.geometry]" in text and "../models" not in text


def test_a_case_changed_in_python_is_written_as_changed(tmp_path):
    case = load_case(CASES[[p.stem for p in CASES].index("quarter_five_spot")])
    case.fluid.oil.viscosity = 0.01
    case.particles.spacing = 20.0
    back = loads_case(case_to_toml(case), tmp_path / "changed.toml")
    assert back.fluid.oil.viscosity == 0.01 and back.particles.spacing == 20.0


def test_an_object_without_a_scene_form_is_refused_with_its_key():
    case = load_case(CASES[[p.stem for p in CASES].index("quarter_five_spot")])
    case.model.permeability = object()
    with pytest.raises(TypeError, match="rock.permeability: a object has no scene form"):
        case_to_toml(case)
