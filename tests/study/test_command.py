"""``resim study``: the shipped study files read, a small study run from the command line,
bad study files refused with the key named."""

from pathlib import Path

import pytest

from resim.cli import main
from resim.study.reader import load_study_file
from resim.study.runner import prepare

ROOT = Path(__file__).resolve().parents[2]
STUDIES = sorted((ROOT / "cases" / "studies").glob("*.toml"))


@pytest.mark.parametrize("path", STUDIES, ids=[p.stem for p in STUDIES])
def test_every_shipped_study_builds_all_its_members(path, tmp_path):
    spec = load_study_file(path)
    arguments = {**spec.arguments(), "output": tmp_path / "s"}
    arguments.pop("retries")
    built = prepare(**arguments)
    expected = {"quarter_five_spot_sweep": 12, "lognormal_ensemble": 16}[path.stem]
    assert len(built.members) == expected
    assert all(m.scene_path(built.root).is_file() for m in built.members)


def write(path, text):
    path.write_text(text)
    return path


def test_a_small_study_runs_from_the_command_line(tmp_path, capsys):
    study_file = write(tmp_path / "tiny.toml", f'''
base = "{ROOT / 'cases' / 'quarter_five_spot.toml'}"
output = "out"
at_pvi = [0.5]
[parameters]
"fluid.oil.viscosity" = ["2 cP", "4 cP"]
"particles.spacing" = ["60 m"]
''')
    code = main(["study", str(study_file), "--workers", "1", "--quiet"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "resim study: tiny: 2 of 2 members done, 0 failed" in out
    root = tmp_path / "out"
    for name in ("status.csv", "indicators.csv", "plots/bands.png", "plots/tornado.png",
                 "members/tiny-000/tiny-000.toml", "members/tiny-001/tiny-001.nc"):
        assert (root / name).is_file(), name
    assert main(["study", str(study_file), "--quiet"]) == 1
    assert "pass resume=True (--resume)" in capsys.readouterr().err


@pytest.mark.parametrize("text, message", [
    ('design = "factorial"\n', "base: missing required key"),
    ('base = "nowhere.toml"\n', "base: scene file 'nowhere.toml' not found"),
    ('base = "{case}"\ndesign = "grid"\n', "design: 'grid' is not valid"),
    ('base = "{case}"\n[parameters]\n"fluid.oil.viscosity" = ["1 cP", "2 m"]\n',
     r"member s-001 \(fluid.oil.viscosity=2 m\).*expected viscosity"),
    ('base = "{case}"\nseeds = 3\n', "seeds: unknown key \\(did you mean 'seed'\\?\\)"),
    ('base = "{case}"\ndesign = "lhs"\nmembers = 4\n[parameters]\n"fluid.oil.viscosity" = '
     '["1 cP"]\n', "design 'lhs' takes a range"),
])
def test_bad_study_files_are_refused_naming_the_key(text, message, tmp_path, capsys,
                                                     monkeypatch):
    monkeypatch.chdir(tmp_path)
    case = ROOT / "cases" / "quarter_five_spot.toml"
    study_file = write(tmp_path / "s.toml", text.replace("{case}", str(case)))
    assert main(["study", str(study_file), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("resim study: ") and __import__("re").search(message, err), err
    assert not (tmp_path / "outputs").exists()
