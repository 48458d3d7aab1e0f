"""The verification's conservation numbers and its maximum-principle hard case (f): the flux
forms balance every particle to round-off, the rates of the other schemes are their rows'
and show the rate their operator creates, the monotone scheme stays inside the bounds where
the linear schemes do not, refusals are shown as such, and the work-precision study puts
the monotone scheme beside the conservative one."""

import numpy as np
import pytest

from resim import lattice, perturbed_lattice
from resim.meshless.faces import virtual_faces
from resim.verification import monotonicity
from resim.verification.conservation import outcome_conservation, row_rates
from resim.verification.convergence import TENSORS
from resim.verification.nonlinear_case import nonlinear_mobility
from resim.verification.paper_experiments import linear_errors, linear_operator_checks
from resim.verification.problems import (Problem, box_cloud, level_spacing, peak_problem,
                                         smooth_problem)
from resim.verification.report_conservation import (maximum_principle_summary,
                                                    maximum_principle_table)
from resim.verification.report_summary import _newton_summary
from resim.verification.report_tables import nonlinear_table, refusal_text
from resim.verification.solving import solve
from resim.verification.work_precision import ANISOTROPIC_TENSOR, run_lines

BOX_CLOUDS = {"lattice": 0.0, "jitter 0.25": 0.25}


@pytest.fixture(scope="module", params=sorted(BOX_CLOUDS))
def smooth_case(request):
    """Table 1's smooth problem, non-diagonal tensor, level 0 (441 particles, solved by LU)."""
    cloud = box_cloud(level_spacing(0), BOX_CLOUDS[request.param], smoothing_ratio=1.2)
    return request.param, smooth_problem(cloud, TENSORS["non-diagonal"])


@pytest.mark.parametrize("scheme", ["conservative", "monotone"])
def test_flux_forms_balance_every_particle_and_the_whole_box_to_round_off(smooth_case, scheme):
    label, problem = smooth_case
    outcome = solve(problem, scheme)
    balance = outcome_conservation(problem, outcome)
    fluxes = outcome.info.fluxes
    assert (fluxes + fluxes.T).count_nonzero() == 0                   # F_IJ = -F_JI exactly
    # measured: particle 4.2e-15 .. 5.7e-15, global 1e-16 .. 6e-16
    assert balance.particle <= 1e-12 and outcome.info.balance_error <= 1e-12
    assert balance.imbalance <= 1e-12
    # recomputed from the fluxes, the particle balance is the solver's own number
    assert balance.particle == pytest.approx(outcome.info.balance_error, rel=1e-6, abs=1e-16)
    assert balance.throughput > 10.0                                   # a real flow: 37.1


def test_the_consistent_schemes_rates_create_a_rate_the_flux_forms_do_not(smooth_case):
    label, problem = smooth_case
    consistent = outcome_conservation(problem, solve(problem, "consistent"))
    conservative = outcome_conservation(problem, solve(problem, "conservative"))
    assert np.isnan(consistent.particle)                    # no pair fluxes: no particle balance
    # measured: consistent 7.7e-4 (lattice), 1.5e-3 (jitter 0.25); conservative <= 3e-16
    assert consistent.imbalance > 3e-4
    assert consistent.imbalance > 1e9 * conservative.imbalance
    assert consistent.throughput == pytest.approx(conservative.throughput, rel=0.02)


def test_the_paper_schemes_boundary_rows_give_no_rates(smooth_case):
    # Their rows at box-boundary particles are point values of -div(M grad p), not balances,
    # so the rate leaving there is ~0 and the imbalance is O(1): measured 1.45 (split).
    label, problem = smooth_case
    assert outcome_conservation(problem, solve(problem, "split")).imbalance > 1.0


@pytest.mark.parametrize("jitter", [0.0, 0.25])
@pytest.mark.parametrize("scheme", ["consistent", "conservative"])
def test_the_rates_of_a_linear_field_are_its_boundary_fluxes(scheme, jitter):
    """p = 1 + x + 2y is exact for both schemes; the rate leaving at every prescribed-pressure
    particle must then be the exact flux -(M grad p) . A through its boundary piece."""
    if jitter:
        cloud = perturbed_lattice((0, 0), (1, 1), 1 / 16, jitter, seed=3)
    else:
        cloud = lattice((0, 0), (1, 1), 1 / 16)
    gradient, mobility = np.array([1.0, 2.0]), np.array([[2.0, 0.5], [0.5, 1.0]])
    tensor = np.ascontiguousarray(np.broadcast_to(mobility, (cloud.n_particles, 2, 2)))
    fixed = cloud.boundary_mask
    problem = Problem(cloud, tensor, 1.0 + cloud.points @ gradient, np.zeros(cloud.n_particles),
                      fixed)
    outcome = solve(problem, scheme, solver="direct")
    flux = -(mobility @ gradient)
    if scheme == "conservative":
        rates = outcome.info.dirichlet_rates
        expected = virtual_faces(cloud).boundary_area_vectors()[fixed] @ flux
    else:
        _, rates, _ = row_rates(cloud, scheme, tensor, problem.source, fixed, None,
                                outcome.pressure)
        expected = (cloud.boundary_areas[:, None] * cloud.boundary_normals)[fixed] @ flux
    assert np.abs(expected).max() > 0.1
    np.testing.assert_allclose(rates, expected, rtol=0, atol=1e-12)   # measured <= 8e-15
    assert outcome_conservation(problem, outcome).imbalance < 1e-12


# ---------------------------------------------------------------- hard case f

SCHEMES = ("scalar", "consistent", "conservative", "monotone")


@pytest.fixture(scope="module")
def maximum_rows():
    """Case f on 25^2 clouds at 30 and 67.5 degrees (about 12 s: 12 monotone solves of 400
    Picard steps)."""
    return monotonicity.maximum_principle(SCHEMES, 1.2, intervals=24, angles=(30.0, 67.5))


def test_the_monotone_scheme_stays_inside_the_bounds_on_every_case_f(maximum_rows):
    chosen = [r for r in maximum_rows if r.scheme == "monotone"]
    assert len(chosen) == 12 and not any(r.message for r in chosen)
    for row in chosen:
        assert row.minimum >= -1e-12, row          # measured >= 3e-19
        if row.case != "no-flow, well pair":
            assert row.maximum <= 1.0 + 1e-12, row
        else:
            assert row.upper == np.inf and row.peak_at_source, row
        assert row.inside
    assert maximum_principle_summary(maximum_rows, "monotone") == "yes (12/12)"


def test_the_linear_schemes_leave_the_bounds_on_case_f(maximum_rows):
    # measured (25^2): consistent min -0.030 .. -0.039 on the fixed square, -0.35 .. -10.7 on
    # the no-flow cases; conservative -0.025 .. -0.033 and -0.58 .. -15.1
    for scheme in ("consistent", "conservative"):
        chosen = [r for r in maximum_rows if r.scheme == scheme]
        assert len(chosen) == 12 and not any(r.inside for r in chosen)
        for row in chosen:
            limit = -0.02 if row.case.startswith("Dirichlet") else -0.3
            assert row.minimum < limit, row
        assert maximum_principle_summary(maximum_rows, scheme).startswith("no (0/12 inside")


def test_case_f_reports_the_monotone_iteration_and_its_balance_honestly(maximum_rows):
    for row in (r for r in maximum_rows if r.scheme == "monotone"):
        print(f"monotone {row.case}, {row.cloud}, {row.angle}: {row.iterations} steps, "
              f"converged {row.converged}, {row.limited_faces} limited, particle balance "
              f"{row.particle_balance:.1e}, rate imbalance {row.rate_imbalance:.1e}")
        # measured (25^2): 400 Picard steps (the limit), not converged, 576 .. 1114 limited
        # faces, particle balance 2.7e-7 .. 2.2e-3, rate imbalance up to 9.2e-3: reported as is
        assert row.iterations == 400 and row.converged is False
        assert row.limited_faces > 100
        assert row.particle_balance < 0.05 and row.rate_imbalance < 0.2
    for row in (r for r in maximum_rows if r.scheme == "conservative"):
        assert row.particle_balance <= 1e-12 and row.rate_imbalance <= 1e-11   # measured 2e-12


def test_a_refused_scheme_is_shown_as_refused(maximum_rows):
    scalar = [r for r in maximum_rows if r.scheme == "scalar"]
    assert scalar and all(r.message and r.inside is None for r in scalar)
    table = maximum_principle_table(maximum_rows, 1.2)
    column = table.columns.index("min scalar")
    assert {row[column] for row in table.rows} == {"refused"}
    assert "scalar: refused: isotropic mobility only" in table.notes
    assert "scalar" not in " ".join(row[-1] for row in table.rows)    # never 'inside'


def test_the_old_default_leaves_the_bounds_on_the_issues_case():
    """No-flow box, 45^2 lattice, p fixed to 1 and 0 at two interior particles (the issue:
    -0.22 .. 1.22 for the then default)."""
    cloud = lattice((0, 0), (1, 1), 1 / 44, smoothing_ratio=1.2)
    ranges = {}
    for angle in monotonicity.ANGLES:
        problem, _ = monotonicity.monotone_problem("no-flow, two fixed", cloud, angle)
        pressure = solve(problem, "consistent").pressure
        ranges[angle] = pressure.min(), pressure.max()
    # measured: 0 deg 0.097 .. 0.903 (aligned with the lattice: inside), 22.5 -0.625,
    # 30 -0.532, 45 -0.398, 67.5 -0.242 (and the mirror images above 1)
    assert 0.0 <= ranges[0.0][0] and ranges[0.0][1] <= 1.0
    for angle in (22.5, 30.0, 45.0, 67.5):
        low, high = ranges[angle]
        assert low < -0.2 and high > 1.2, angle


def test_refusal_texts_say_refused_or_failed():
    assert refusal_text("ValueError: scheme 'monotone' needs a prescribed pressure") == \
        "refused: scheme 'monotone' needs a prescribed pressure"
    assert refusal_text("RuntimeError: GMRES did not converge") == \
        "failed: RuntimeError: GMRES did not converge"
    assert refusal_text("scheme 'scalar' takes an isotropic mobility") == \
        "refused: isotropic mobility only"
    assert refusal_text("skipped: scheme 'tensor' is solved by LU") == \
        "skipped: scheme 'tensor' is solved by LU"
    assert refusal_text("") == ""


def test_the_monotone_refusal_of_a_pressure_dependent_mobility_is_a_refused_row():
    rows = nonlinear_mobility(("consistent", "conservative", "monotone"), 1.2,
                              ("(1e-2 + p^4) I",))
    monotone = [r for r in rows if r.scheme == "monotone"]
    assert len(monotone) == 2 and all(r.converged is None for r in monotone)
    assert _newton_summary(rows, "monotone") == "refused"
    assert _newton_summary(rows, "conservative") == "1/1"
    table = nonlinear_table(rows, 1.2)
    notes = [row[-1] for row in table.rows if row[1] == "monotone"]
    assert all(note.startswith("refused: scheme 'monotone' takes a mobility") for note in notes)
    balances = {(r.scheme, r.method): r for r in rows}
    # The flux form balances at the nonlinear solution, to the iteration's tolerance:
    # measured particle 7.5e-14 (Newton), 4.7e-10 (Picard), rate imbalance <= 2.5e-11.
    assert balances["conservative", "newton"].particle_balance <= 1e-12
    assert balances["conservative", "picard"].particle_balance <= 1e-8
    assert all(balances["conservative", m].rate_imbalance <= 1e-9 for m in ("newton", "picard"))
    # The consistent scheme's rows give 0.075 leaving at x = 0 (inside the boundary layer)
    # against 0.202 entering at x = 1 (exact 0.21): an imbalance of 0.91 of the throughput.
    assert all(balances["consistent", m].rate_imbalance > 0.5 for m in ("newton", "picard"))


# ---------------------------------------------------------------- operator and cost

def test_the_monotone_operator_of_fig1_is_its_limited_flux_form():
    checks = [c for c in linear_operator_checks(("monotone",), 1.2) if not c.message]
    assert len(checks) == 4
    for check in checks:          # linear exactness off the boundary, measured <= 4e-11
        assert linear_errors(check)["off boundary"] < 1e-9 * max(np.abs(check.exact).max(), 1)


def test_work_precision_puts_the_cost_of_monotonicity_beside_the_conservative_scheme():
    lines = run_lines("anisotropic peak", ("conservative", "monotone"), (1.5,), (0.25,), (0, 1),
                      "auto")
    by_scheme = {line.scheme: line for line in lines}
    assert {line.problem for line in lines} == {"anisotropic peak"}
    linear, limited = by_scheme["conservative"].points, by_scheme["monotone"].points
    assert all(p.iterations is None for p in linear)
    for a, b in zip(linear, limited):
        # measured: 42 and 69 Picard steps (2 .. 4 limited faces near the maximum), errors
        # 8.09e-3 / 7.95e-3 and 2.12e-3 / 2.15e-3
        assert b.converged and b.iterations >= 10
        assert b.error == pytest.approx(a.error, rel=0.05)
    assert limited[1].error < 0.5 * limited[0].error                 # it still converges
    assert np.allclose(peak_problem(box_cloud(level_spacing(0), smoothing_ratio=1.5),
                                    ANISOTROPIC_TENSOR).exact.max(), 1.0, atol=1e-12)
