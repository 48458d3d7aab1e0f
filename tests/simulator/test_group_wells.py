"""Wells whose wellbore is wider than their particle's equivalent radius (r_w = 0.1 m below
~0.5 m spacing), run end to end: each is connected to the group of particles around it
(resim.simulator.well_index.well_connection), connection c with index J w_c. Before, such
a scene was refused ("ln(r_e/r_w) + skin must be positive"), so no case with wells could be
refined below about 0.5 m."""

import numpy as np
import pytest

import resim
from resim.scene.reader import load_case

MODEL = """description = "40 m box"
[geometry]
lower = ["0 m", "0 m"]
upper = ["40 m", "40 m"]
thickness = "10 m"
[rock]
porosity = 0.2
[rock.permeability]
type = "constant"
value = "100 mD"
"""

FLUIDS = """
[relperm]
model = "corey"
swc = 0.1
sor = 0.1
nw = 2.0
no = 2.0
[fluid.water]
viscosity = "1 cP"
[fluid.oil]
viscosity = "2 cP"
"""

FACES = "".join(f'[[boundary]]\nface = "{face}"\ntype = "pressure"\npressure = "100 bar"\n'
                for face in ("xmin", "xmax", "ymin", "ymax"))


def radial_scene(tmp_path, spacing, well):
    (tmp_path / "box.toml").write_text(MODEL)
    text = (f'description = "one well in a square at constant pressure"\nmodel = "box.toml"\n'
            f'mode = "pressure"\neffects = []\n{FLUIDS}[[wells]]\nname = "W"\n'
            f'position = ["20 m", "20 m"]\nradius = "0.1 m"\n{well}\n{FACES}'
            f'[schedule]\nend = "1 day"\nreport_every = "1 day"\n'
            f'[particles]\nspacing = "{spacing} m"\nlayout = "vertex"\n'
            f'[initial]\nwater_saturation = 0.9\npressure = "100 bar"\n')
    path = tmp_path / f"radial_{spacing}.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("well, value", [('type = "injector"\nrate = "50 m3/day"', "bhp"),
                                         ('type = "producer"\nbhp = "95 bar"', "rate")])
def test_a_wide_wellbore_gives_the_coarse_clouds_answer_on_refined_clouds(tmp_path, well,
                                                                          value):
    # r_e = 0.1985 dx: 0.199 m at 1 m (one particle), 0.099 m at 0.5 m and 0.050 m at
    # 0.25 m (groups of 5 and 9 particles). Measured: rate injector, drawdowns 5.01506,
    # 5.01524, 5.01529 bar; BHP producer, rates 5.76966e-4, 5.76945e-4, 5.76940e-4 m3/s:
    # the same to 5e-5. (Connecting the group's particles each by its own drawdown instead
    # of the rank-one group term gave 0.16 and 0.27 % more.)
    found = {}
    for spacing in (1.0, 0.5, 0.25):
        case = load_case(radial_scene(tmp_path, spacing, well))
        dataset = resim.run(case)
        bhp = float(dataset["well_bhp"].values[-1, 0])
        rate = float(dataset["well_water_rate"].values[-1, 0])
        found[spacing] = bhp - 100e5 if value == "bhp" else rate
    reference = found[1.0]
    assert abs(reference) > 0
    for spacing in (0.5, 0.25):
        assert abs(found[spacing] / reference - 1) <= 2e-4, found


def test_a_waterflood_with_group_wells_stays_bounded_and_conservative(tmp_path):
    (tmp_path / "box.toml").write_text(MODEL)
    text = (f'description = "refined waterflood"\nmodel = "box.toml"\neffects = []\n{FLUIDS}'
            '[[wells]]\nname = "I1"\ntype = "injector"\nposition = ["5 m", "5 m"]\n'
            'rate = "20 m3/day"\nradius = "0.1 m"\n'
            '[[wells]]\nname = "P1"\ntype = "producer"\nposition = ["35 m", "35 m"]\n'
            'bhp = "100 bar"\nradius = "0.1 m"\n'
            '[schedule]\nend_pvi = 0.3\nreport_every_pvi = 0.1\n'
            '[particles]\nspacing = "0.5 m"\n[initial]\nwater_saturation = 0.1\n'
            'pressure = "100 bar"\n')
    path = tmp_path / "flood.toml"
    path.write_text(text)
    case = load_case(path)
    dataset, summary = resim.run(case, return_summary=True)
    saturation = dataset["water_saturation"].values
    assert saturation.min() >= 0.1 - 1e-10 and saturation.max() <= 0.9 + 1e-10
    assert np.abs(dataset["water_volume_balance_relative"].values).max() <= 1e-12
    assert summary.conservation_error <= 1e-10
    injected = -dataset["well_cumulative_water"].values[-1, 0]
    assert injected == pytest.approx(float(dataset["cumulative_water_injected"].values[-1]),
                                     rel=1e-12)
