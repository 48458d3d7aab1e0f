"""The pressure equation refilled over a run's saturations equals the one filled whole.

The conservative scheme refills only the faces whose mobility tensor changed since its last
fill; over the reports of a quarter five-spot waterflood the assembled matrix and face-flux
values are bit-identical to those of a scheme that fills every face."""

from pathlib import Path

import numpy as np

import resim
from resim.simulator.pressure_equation import PressureTerms
from resim.simulator.setup import build_setup

CASE = Path(__file__).resolve().parents[2] / "cases" / "quarter_five_spot.toml"


def test_refilled_assembly_is_bit_identical_over_a_waterflood(tmp_path):
    case = resim.load_case(CASE)
    case.particles.spacing = 30.0
    case.schedule.end_pvi = 0.5
    case.schedule.report_every_pvi = 0.05
    saturations = resim.run(case, output=tmp_path / "q5.nc")["water_saturation"].values
    refilling, fresh = build_setup(case), build_setup(case)
    permeability = refilling.permeability
    for saturation in saturations:
        lam_w, lam_o = refilling.mobility.phases(saturation)
        ours = PressureTerms(refilling.system, permeability, refilling.effects, saturation,
                             lam_w, lam_o).assemble()
        # a new material array every time: this scheme fills every face
        full = PressureTerms(fresh.system, permeability.copy(), fresh.effects, saturation,
                             lam_w, lam_o).assemble()
        assert np.array_equal(ours.matrix.data, full.matrix.data)
        assert np.array_equal(ours.face_pieces[0][0], full.face_pieces[0][0])
    assert len(saturations) >= 10 and not np.array_equal(saturations[1], saturations[-1])
