#!/usr/bin/env python
"""Heterogeneous five-spot against open-DARTS on the same cells, per producer.

Scenario: cases/five_spot_heterogeneous.toml (600 m x 600 m x 10 m, porosity 0.2,
log-normal permeability, water injector I1 at the centre at 400 m3/day with a 500 bar
BHP limit, producers P1..P4 at the corners at 150 bar BHP, to 1 PVI), run in resim and
in open-DARTS (structured grid, TPFA, fully implicit dead-oil physics) on the SAME
cells: at each spacing the permeability resim samples at its cell-centred particles is
written on the N x N grid and given to both simulators (to resim as a "nearest"
FileField over the box, to open-DARTS as its cell values), so the two solve the same
discrete reservoir and only their discretisations differ. Wells sit in the same cells
(resim's nearest particle).

Per producer and simulator it reports the breakthrough (water cut 1 %, linear between
reports, in days and PVI), the water cut at 0.5 and 1 PVI and the cumulative oil at 1 PVI;
per run the injector BHP at the first report and at 0.5 and 1 PVI, wall times and the
machine load; then the relative difference resim vs open-DARTS of every producer's
cumulative oil at 1 PVI against the targets (within 5 % at the shipped 12 m, within 1 %
from 6 m down, shrinking with refinement).

Every run (resim or open-DARTS, one resolution) is a fresh subprocess, one at a time;
resim's repeats a small warm-up first (numba), which is not counted. The open-DARTS
worker is this file run by an interpreter that has open-DARTS (``--darts-python``); it
needs only the standard library, numpy and darts, never resim, and exchanges an .npz
field file and a JSON result with the driver.

Usage::

    python benchmarks/heterogeneous_peer.py --quick         # 50^2 and 100^2 (~2 minutes)
    python benchmarks/heterogeneous_peer.py                 # 50^2, 100^2, 200^2 (~6 minutes)
    python benchmarks/heterogeneous_peer.py --spacings 12 --out results.json
    python benchmarks/heterogeneous_peer.py --darts-python /path/to/darts-venv/bin/python
    python benchmarks/heterogeneous_peer.py --smoke         # 10^2, resim only, 0.1 PVI (seconds)

open-DARTS belongs in its own virtualenv (``pip install open-darts==2.0.0``), never in
resim's; without it (or with ``--no-darts``) only resim runs. Run
``python benchmarks/heterogeneous_peer.py --help`` for the options.
"""

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_CASE = os.path.join(os.path.dirname(HERE), "cases", "five_spot_heterogeneous.toml")
DEFAULT_DARTS_PYTHON = "/work/darts-venv/bin/python"

FULL_SPACINGS = (12.0, 6.0, 3.0)      # [m]: 50^2, 100^2, 200^2 cells
QUICK_SPACINGS = (12.0, 6.0)
SMOKE_SPACING = 60.0                  # [m]: 10^2 cells
SMOKE_END_PVI = 0.1
REPORT_EVERY_PVI = 0.01
END_PVI = 1.0
BREAKTHROUGH_CUT = 0.01               # water cut that defines the breakthrough
CUT_PVIS = (0.5, 1.0)                 # water cut and injector BHP sampled at these PVI
SHIPPED_SPACING = 12.0                # [m] the case file's spacing
TARGETS = ((6.0, 0.01), (12.0, 0.05))  # (largest spacing [m], |relative difference| limit)
WARMUP_SPACING = 60.0
WARMUP_END_PVI = 0.05
RESULT_MARKER = "@@RESULT@@ "
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
                    "BLIS_NUM_THREADS", "NUMBA_NUM_THREADS")

# open-DARTS model settings
DARTS_DT_FIRST = 0.01        # [day]
DARTS_DT_MAX = 5.0           # [day]
DARTS_OBL_P_STEP = 5.0       # [bar] OBL interpolation grid
DARTS_OBL_Z_STEP = 5e-3
DARTS_COMPRESSIBILITY = 1e-7  # [1/bar] both phases and the rock: nearly incompressible
DARTS_ZERO = 1e-10           # smallest overall composition
DARTS_DENSITIES = {"water": 1000.0, "oil": 800.0}   # [kg/m^3]; no gravity, they only scale
DARTS_PVI_TOLERANCE = 1e-6   # a report closer than this (relative) to its PVI target is on it
DARTS_MAX_TOP_UPS = 20       # extra short runs allowed to reach one report's PVI

MILLIDARCY = 9.869233e-16    # [m^2]
BAR, DAY = 1e5, 86400.0      # [Pa], [s]


# ============================================================================ shared helpers
# (standard library only: this part runs in the open-DARTS interpreter too)

def load_average():
    """The 1, 5 and 15 minute load averages as a list (None where unavailable)."""
    try:
        return [round(value, 2) for value in os.getloadavg()]
    except OSError:
        return None


def load_text(load):
    return "n/a" if not load else "/".join(f"{value:.2f}" for value in load)


def fmt(value, spec, signed=False):
    """``value`` formatted by ``spec``, or "-" for None / NaN."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, ("+" if signed else "") + spec)


def markdown(headers, rows):
    """A right-aligned Markdown table of string cells."""
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(headers)]
    lines = ["| " + " | ".join(h.rjust(w) for h, w in zip(headers, widths)) + " |",
             "|" + "|".join("-" * (w + 1) + ":" for w in widths) + "|"]
    lines += ["| " + " | ".join(c.rjust(w) for c, w in zip(r, widths)) + " |" for r in rows]
    return "\n".join(lines)


def print_result(result):
    print(RESULT_MARKER + json.dumps(result), flush=True)


# ============================================================================ same cells (resim)

def configured_case(case_path, spacing, end_pvi, report_every_pvi):
    """The scene at particle spacing ``spacing`` [m], to ``end_pvi``, reporting every
    ``report_every_pvi`` PVI."""
    import resim

    case = resim.load_case(case_path)
    case.particles.spacing = spacing
    case.schedule.end, case.schedule.report_every = None, None
    case.schedule.end_pvi = end_pvi
    case.schedule.report_every_pvi = min(report_every_pvi, end_pvi)
    return case


def cell_grid(case):
    """(cloud, rock, (nx, ny), permeability (nx, ny) [m^2]) of the case's particles.

    The cloud must be a regular cell-centred lattice: particle I is the centre of cell
    (i, j) with I = i * ny + j, i along x (the generator's meshgrid, indexing "ij");
    checked here, as is the isotropy and uniform porosity the open-DARTS model assumes.
    """
    import numpy as np

    if case.particles.layout != "cell" or case.particles.jitter != 0:
        raise ValueError("the same-cells comparison needs a regular cell-centred lattice "
                         "(particles.layout = \"cell\", no jitter)")
    if case.model.dimension != 2:
        raise ValueError("the same-cells comparison needs a 2D model")
    cloud, rock = case.model.build(case.particles)
    spacing = case.particles.spacing
    lower = case.model.geometry.lower
    shape = tuple(int(v) for v in np.rint(case.model.geometry.lengths / spacing))
    index = np.rint((cloud.points - lower) / spacing - 0.5).astype(int)
    centres = lower + (index + 0.5) * spacing
    ordered = np.array_equal(index[:, 0] * shape[1] + index[:, 1], np.arange(cloud.n_particles))
    if cloud.n_particles != shape[0] * shape[1] or not ordered or \
            not np.allclose(cloud.points, centres, rtol=0, atol=1e-9 * spacing):
        raise ValueError("the particles are not the cell centres in the order i * ny + j")
    k = rock.permeability
    if np.abs(k[:, 0, 1]).max() > 0 or \
            np.abs(k[:, 1, 1] - k[:, 0, 0]).max() > 1e-12 * k[:, 0, 0].max():
        raise ValueError("the open-DARTS model needs an isotropic permeability")
    if np.ptp(rock.porosity) > 1e-12 * rock.porosity.max():
        raise ValueError("the open-DARTS model here takes a uniform porosity")
    return cloud, rock, shape, k[:, 0, 0].reshape(shape)


def well_cells(case, cloud, shape):
    """The wells in resim's cells: resim puts each in the particle nearest its position.

    A list of plain dicts (SI): name, type, particle, i, j (0-based cell, i along x),
    cell centre [m], rate [m^3/s] or None, bhp / bhp_limit [Pa] or None, radius [m], skin.
    """
    from resim.simulator.wells import nearest_particle

    wells = []
    for w in case.wells:
        particle = nearest_particle(cloud, w.position)
        i, j = divmod(particle, shape[1])
        wells.append({"name": w.name, "type": str(w.type), "particle": int(particle),
                      "i": int(i), "j": int(j), "position": [float(v) for v in w.position],
                      "cell_centre": [float(v) for v in cloud.points[particle]],
                      "rate": w.rate, "bhp": w.bhp, "bhp_limit": w.bhp_limit,
                      "radius": float(w.radius), "skin": float(w.skin)})
    return wells


def scenario(case, shape, wells, porosity):
    """Everything the open-DARTS worker needs, plain JSON, SI units (from the case object);
    porosity [1] the uniform value :func:`cell_grid` checked."""
    import numpy as np

    if case.effects:
        raise ValueError(f"the open-DARTS model has no effects; the case has {list(case.effects)}")
    if case.initial.zones:
        raise ValueError("the open-DARTS model takes a uniform initial saturation")
    if case.boundary:
        raise ValueError("the open-DARTS model has no boundary conditions besides the wells")
    geometry, relperm = case.model.geometry, case.relperm
    lengths = np.asarray(geometry.lengths, float)
    return {
        "nx": shape[0], "ny": shape[1],
        "lower": [float(v) for v in geometry.lower], "upper": [float(v) for v in geometry.upper],
        "dx": float(lengths[0] / shape[0]), "dy": float(lengths[1] / shape[1]),
        "thickness": float(geometry.thickness), "porosity": float(porosity),
        "pore_volume": float(porosity * lengths[0] * lengths[1] * geometry.thickness),
        "water_viscosity": case.fluid.water.viscosity, "oil_viscosity": case.fluid.oil.viscosity,
        "swc": relperm.swc, "sor": relperm.sor, "nw": relperm.nw, "no": relperm.no,
        "krw_max": relperm.krw_max, "kro_max": relperm.kro_max,
        "initial_pressure": case.initial.pressure,
        "initial_water_saturation": case.initial.uniform_saturation(relperm),
        "end_pvi": case.schedule.end_pvi, "report_every_pvi": case.schedule.report_every_pvi,
        "wells": wells,
    }


def write_field(case_path, spacing, report_every_pvi, end_pvi, path):
    """Sample resim's field at the cell-centred particles and write the run's .npz file.

    Arrays: ``permeability`` (nx, ny) [m^2], i along x; ``points`` (N, 2) [m] and
    ``particle_permeability_md`` (N,) in resim's particle order (the worker checks its own
    cell order against them); ``scenario``: the JSON of :func:`scenario`. Returns the
    scenario.
    """
    import numpy as np

    case = configured_case(case_path, spacing, end_pvi, report_every_pvi)
    cloud, rock, shape, grid = cell_grid(case)
    wells = well_cells(case, cloud, shape)
    spec = scenario(case, shape, wells, rock.porosity[0])
    np.savez(path, permeability=grid, points=cloud.points,
             particle_permeability_md=rock.permeability[:, 0, 0] / MILLIDARCY,
             scenario=json.dumps(spec))
    return spec


# ============================================================================ resim worker

def use_cell_values(case, field_path):
    """Give ``case`` the cell values of ``field_path`` as a nearest-value FileField [m^2].

    Checks that resim then sees exactly those values at its particles.
    """
    from pathlib import Path

    import numpy as np
    from resim.scene.property_fields import FileField

    data = np.load(field_path)
    grid = np.asarray(data["permeability"], float)
    case.model.permeability = FileField(grid, Path(field_path), "nearest")
    _, _, shape, seen = cell_grid(case)
    if seen.shape != grid.shape or not np.array_equal(seen, grid):
        raise ValueError(f"resim does not see the cell values of {field_path} at its particles")
    return case


def resim_series(dataset):
    """Per-report series of a resim run: time [day], PVI, and per well water cut [1],
    cumulative oil [m^3] (positive = produced), BHP [bar], oil and water rates [m^3/day]."""
    names = [str(name) for name in dataset["well"].values]

    def per_well(variable, factor=1.0):
        values = dataset[variable].values * factor
        return {name: values[:, k].tolist() for k, name in enumerate(names)}

    return {"wells": names,
            "time_days": (dataset["time"].values / DAY).tolist(),
            "pvi": dataset["pvi"].values.tolist(),
            "water_cut": per_well("well_water_cut"),
            "cumulative_oil": per_well("well_cumulative_oil"),
            "bhp_bar": per_well("well_bhp", 1.0 / BAR),
            "oil_rate": per_well("well_oil_rate", DAY),
            "water_rate": per_well("well_water_rate", DAY)}


def warm_up(case_path):
    """A tiny run so numba kernels are compiled or loaded from the cache (not counted)."""
    import resim

    resim.run(configured_case(case_path, WARMUP_SPACING, WARMUP_END_PVI, WARMUP_END_PVI / 2))


def run_resim(case_path, field_path, spacing, end_pvi, report_every_pvi):
    """One resim run on the cell values of ``field_path``; a JSON-able result dict."""
    import resim

    case = use_cell_values(configured_case(case_path, spacing, end_pvi, report_every_pvi),
                           field_path)
    load_before = load_average()
    cpu, start = time.process_time(), time.perf_counter()
    dataset, summary = resim.run(case, return_summary=True)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return {"simulator": "resim", "version": resim.__version__,
            "scheme": dataset.attrs.get("scheme", ""), "spacing_m": spacing,
            "n_side": int(round(math.sqrt(int(dataset.attrs["n_particles"])))),
            "cells": int(dataset.attrs["n_particles"]),
            "total_s": summary.total_seconds, "call_s": wall, "cpu_s": cpu,
            "pressure_s": summary.pressure_seconds, "transport_s": summary.transport_seconds,
            "output_s": summary.output_seconds, "steps": summary.steps,
            "pressure_solves": summary.pressure_solves, "reports": summary.reports,
            "retried": summary.failures, "max_balance": float(summary.max_balance_relative),
            "conservation_error": float(summary.conservation_error),
            "load_before": load_before, "load_after": load_average(),
            "series": resim_series(dataset)}


def resim_worker(args):
    from resim import numba_cache

    numba_cache.configure()
    start = time.perf_counter()
    warm_up(args.case)
    warm = time.perf_counter() - start
    result = run_resim(args.case, args.field, args.spacing, args.end_pvi, args.report_every_pvi)
    result["warmup_s"] = warm
    print_result(result)


# ============================================================================ open-DARTS worker

def darts_worker(args):
    """Subprocess entry of the open-DARTS run (``--darts-worker``).

    ``darts`` is imported before numpy: its wheel ships a newer libstdc++ than the
    system's, which numpy's C++ parts would otherwise load first.
    """
    start = time.perf_counter()
    try:
        import darts.engines  # noqa: F401  (before numpy)
    except ImportError as error:
        print_result({"missing": f"{type(error).__name__}: {error}"})
        return
    import_s = time.perf_counter() - start
    result = run_darts(args.field)
    result["import_s"] = import_s
    try:
        from importlib.metadata import version

        result["version"] = version("open-darts")
    except Exception:  # noqa: BLE001 - the version is informative only
        result["version"] = "?"
    with open(args.out, "w") as handle:
        json.dump(result, handle)
    print_result({"out": args.out})


def darts_model(sc, permeability_md):
    """The open-DARTS model of scenario ``sc`` with cell permeabilities (nx, ny) [mD].

    N x N x 1 StructReservoir (TPFA; flat cell index i + nx * j, x fastest), DeadOil
    physics with components w/o in phases water/oil (Mw 1), Corey PhaseRelPerm with the
    case's end points and exponents, constant viscosities, phases and rock nearly
    incompressible (DARTS_COMPRESSIBILITY), one perforation per well in its resim cell with
    the library's Peaceman index (diameter 2 r_w), the injector at a volumetric water rate
    with a BHP constraint, producers at BHP, uniform initial pressure and saturation.
    """
    import numpy as np
    from darts.engines import well_control_iface
    from darts.input.input_data import InputData
    from darts.models.darts_model import DartsModel
    from darts.physics.dead_oil import DeadOil
    from darts.physics.properties.basic import ConstFunc, PhaseRelPerm, RockCompactionEvaluator
    from darts.physics.properties.density import DensityBasic
    from darts.reservoirs.struct_reservoir import StructReservoir

    flat = np.asarray(permeability_md, float).flatten(order="F")   # x fastest
    cp = 1e-3   # [Pa s]

    class HeterogeneousFiveSpot(DartsModel):
        def __init__(self):
            super().__init__()
            self.timer.node["initialization"].start()
            self.reservoir = StructReservoir(self.timer, nx=sc["nx"], ny=sc["ny"], nz=1,
                                             dx=sc["dx"], dy=sc["dy"], dz=sc["thickness"],
                                             permx=flat, permy=flat, permz=flat,
                                             poro=sc["porosity"], depth=2000.0)
            idata = InputData(type_hydr="isothermal", type_mech="none", init_type="uniform")
            idata.fluid.components = ["w", "o"]   # component i lives in phase i
            idata.fluid.phases = ["water", "oil"]
            idata.fluid.Mw = [1.0, 1.0]
            idata.fluid.density = {phase: DensityBasic(dens0=rho, compr=DARTS_COMPRESSIBILITY)
                                   for phase, rho in DARTS_DENSITIES.items()}
            idata.fluid.viscosity = {"water": ConstFunc(sc["water_viscosity"] / cp),
                                     "oil": ConstFunc(sc["oil_viscosity"] / cp)}
            # PhaseRelPerm: water kr = 0 below 'sgr', kre above 1 - 'swc'; oil kr = 0 below
            # 'swc' (residual oil), kre above 1 - 'sgr'; normalised by 1 - swc - sgr
            idata.fluid.rel_perm = {
                "water": PhaseRelPerm("water", swc=sc["sor"], sgr=sc["swc"], kre=sc["krw_max"],
                                      n=sc["nw"]),
                "oil": PhaseRelPerm("oil", swc=sc["sor"], sgr=sc["swc"], kre=sc["kro_max"],
                                    n=sc["no"])}
            idata.obl.p_step, idata.obl.p_origin = DARTS_OBL_P_STEP, 1.0
            idata.obl.z_step, idata.obl.z_origin = DARTS_OBL_Z_STEP, DARTS_ZERO
            idata.obl.epsilon_z = DARTS_ZERO
            self.physics = DeadOil(idata, self.timer, thermal=False)
            for container in self.physics.property_containers.values():   # default 1e-6 1/bar
                container.rock_compr_ev = RockCompactionEvaluator(pref=1.0,
                                                                  compres=DARTS_COMPRESSIBILITY)
            self.timer.node["initialization"].stop()

        def set_wells(self, verbose=None):
            for w in sc["wells"]:
                self.reservoir.add_well(w["name"])
                self.reservoir.add_perforation(w["name"], (w["i"] + 1, w["j"] + 1, 1),
                                               well_diameter=2 * w["radius"], skin=w["skin"])

        def set_solver(self):
            self.ts_control.dt_first = DARTS_DT_FIRST
            self.ts_control.dt_max = DARTS_DT_MAX
            super().set_solver()

        def set_initial_conditions(self):
            sw = sc["initial_water_saturation"]
            water, oil = sw * DARTS_DENSITIES["water"], (1 - sw) * DARTS_DENSITIES["oil"]
            self.physics.set_initial_conditions_from_array(
                self.reservoir.mesh, {"pressure": sc["initial_pressure"] / BAR,
                                      "w": water / (water + oil)})

        def set_well_controls(self):
            wells = {w["name"]: w for w in sc["wells"]}
            for well in self.reservoir.wells:
                w = wells[well.name]
                injector = w["type"] == "injector"
                composition = [1.0 - DARTS_ZERO] if injector else None
                if w["rate"] is not None:
                    self.physics.set_well_controls(
                        wctrl=well.control, control_type=well_control_iface.VOLUMETRIC_RATE,
                        is_inj=injector, target=w["rate"] * DAY,
                        phase_name="water" if injector else None, inj_composition=composition)
                    if w["bhp_limit"] is not None:
                        self.physics.set_well_controls(
                            wctrl=well.constraint, control_type=well_control_iface.BHP,
                            is_inj=injector, target=w["bhp_limit"] / BAR,
                            inj_composition=composition)
                else:
                    self.physics.set_well_controls(
                        wctrl=well.control, control_type=well_control_iface.BHP,
                        is_inj=injector, target=w["bhp"] / BAR, inj_composition=composition)

    return HeterogeneousFiveSpot()


def check_darts_cells(model, sc, data):
    """Raise unless open-DARTS has resim's permeability at each cell centre and the wells in
    resim's well cells (independent of either simulator's ordering: cells are matched by
    their centres)."""
    import numpy as np

    discretizer = model.reservoir.discretizer
    lower = np.asarray(sc["lower"], float)
    centres = np.asarray(discretizer.centroids_all_cells, float)[:, :2] + lower
    darts_perm = np.asarray(discretizer.perm_x_cell, float)[:, :, 0].flatten(order="F")
    points = np.asarray(data["points"], float)
    resim_perm = np.asarray(data["particle_permeability_md"], float)
    order_d = np.lexsort((centres[:, 1], centres[:, 0]))
    order_r = np.lexsort((points[:, 1], points[:, 0]))
    tolerance = 1e-9 * max(sc["dx"], sc["dy"])
    if not np.allclose(centres[order_d], points[order_r], rtol=0, atol=tolerance):
        raise ValueError("open-DARTS cell centres are not resim's particles")
    if not np.allclose(darts_perm[order_d], resim_perm[order_r], rtol=1e-12, atol=0):
        raise ValueError("open-DARTS cell permeabilities differ from resim's at the same centres")
    wells = {w["name"]: w for w in sc["wells"]}
    for well in model.reservoir.wells:
        block = well.perforations[0][1]
        if not np.allclose(centres[block], wells[well.name]["cell_centre"], rtol=0, atol=tolerance):
            raise ValueError(f"open-DARTS perforates {well.name} at {centres[block].tolist()}, "
                             f"resim's well particle is at {wells[well.name]['cell_centre']}")


def darts_well_data(model, sc):
    """Per time step (time [day], {well: (water, oil) rates [m^3/day], + = produced}, {well:
    BHP [bar]}) from the model's stored well data."""
    import numpy as np

    data = model.output.store_well_time_data(
        phase_molar_rates=False, phase_mass_rates=False, phase_volumetric_rates=True,
        component_molar_rates=False, component_mass_rates=False, advective_heat_rates=False)
    rates, bhp = {}, {}
    for w in sc["wells"]:
        tag = f"well_{w['name']}"
        # open-DARTS: injection positive, production negative; resim's convention is the opposite
        rates[w["name"]] = (-np.asarray(data[f"{tag}_volumetric_rate_water_at_wh"], float),
                            -np.asarray(data[f"{tag}_volumetric_rate_oil_at_wh"], float))
        bhp[w["name"]] = np.asarray(data[f"{tag}_BHP"], float)
    return np.asarray(data["time"], float), rates, bhp


def injected_pvi(sc, times, rates):
    """PVI after each time step: backward Euler, so a step's rates hold over the whole step."""
    import numpy as np

    steps = np.diff(np.concatenate([[0.0], times]))
    injected = sum(-(rates[w["name"]][0] + rates[w["name"]][1]) for w in sc["wells"]
                   if w["type"] == "injector")
    return np.cumsum(injected * steps) / sc["pore_volume"], injected


def run_darts(field_path):
    """The scenario of ``field_path`` in open-DARTS, run report by report to ``end_pvi``.

    Reports aim at every ``report_every_pvi``: the next interval is the PVI still to
    inject over the current injection rate (the injector may sit at its BHP limit, so
    the rate is not the target); a report that falls short of its PVI gets short top-up
    runs. The per-report series are sampled from the per-step well rates (water cut =
    water / liquid rate at the report; cumulative = sum of rate x step).
    """
    import contextlib

    import numpy as np
    from darts.engines import redirect_darts_output

    data = np.load(field_path)
    sc = json.loads(str(data["scenario"]))
    cadence, end_pvi = sc["report_every_pvi"], sc["end_pvi"]
    folder = tempfile.mkdtemp(prefix="darts_hetero_peer_")
    load_before = load_average()
    try:
        redirect_darts_output(os.path.join(folder, "darts.log"))
        with contextlib.redirect_stdout(sys.stderr):
            cpu, start = time.process_time(), time.perf_counter()
            model = darts_model(sc, np.asarray(data["permeability"], float) / MILLIDARCY)
            model.verbose = 0
            model.init()
            model.set_output(output_folder=folder, save_initial=False, verbose=0)
            init_s = time.perf_counter() - start
            check_darts_cells(model, sc, data)
            rate = sum(w["rate"] for w in sc["wells"] if w["type"] == "injector") * DAY
            pvi, report_times, target = 0.0, [], cadence
            while pvi < end_pvi * (1 - DARTS_PVI_TOLERANCE):
                target = min(target, end_pvi)
                for _ in range(DARTS_MAX_TOP_UPS):
                    days = (target - pvi) * sc["pore_volume"] / rate
                    model.run(days, save_reservoir_data=False, verbose=0)
                    times, rates, _ = darts_well_data(model, sc)
                    pvis, injected = injected_pvi(sc, times, rates)
                    pvi, rate = float(pvis[-1]), max(float(injected[-1]), 1e-12)
                    if pvi >= target * (1 - DARTS_PVI_TOLERANCE):
                        break
                report_times.append(float(model.physics.engine.t))
                target += cadence
            total_s, cpu = time.perf_counter() - start, time.process_time() - cpu
            stats = model.nonlinear_solver.stats
            times, rates, bhp = darts_well_data(model, sc)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    series = darts_series(sc, times, rates, bhp, report_times)
    return {"simulator": "open-darts", "spacing_m": sc["dx"], "n_side": sc["nx"],
            "cells": sc["nx"] * sc["ny"], "total_s": total_s, "init_s": init_s, "cpu_s": cpu,
            "steps": int(stats.n_timesteps_total), "wasted_steps": int(stats.n_timesteps_wasted),
            "newton": int(stats.n_newton_total), "linear": int(stats.n_linear_total),
            "reports": len(report_times), "load_before": load_before, "load_after": load_average(),
            "series": series}


def darts_series(sc, times, rates, bhp, report_times):
    """Per-report series in resim's layout (see :func:`resim_series`), a t = 0 record first
    (no production, BHP unknown: NaN)."""
    import numpy as np

    pvis, _ = injected_pvi(sc, times, rates)
    steps = np.diff(np.concatenate([[0.0], times]))
    at = [int(np.argmin(np.abs(times - t))) for t in report_times]
    names = [w["name"] for w in sc["wells"]]
    series = {"wells": names, "time_days": [0.0] + [float(times[k]) for k in at],
              "pvi": [0.0] + [float(pvis[k]) for k in at]}
    for key in ("water_cut", "cumulative_oil", "bhp_bar", "oil_rate", "water_rate"):
        series[key] = {}
    for name in names:
        water, oil = rates[name]
        liquid = water + oil
        cut = np.where(liquid > 0, water / np.where(liquid > 0, liquid, 1.0), 0.0)
        cumulative = np.cumsum(oil * steps)
        series["water_cut"][name] = [0.0] + [float(cut[k]) for k in at]
        series["cumulative_oil"][name] = [0.0] + [float(cumulative[k]) for k in at]
        series["bhp_bar"][name] = [float("nan")] + [float(bhp[name][k]) for k in at]
        series["oil_rate"][name] = [0.0] + [float(oil[k]) for k in at]
        series["water_rate"][name] = [0.0] + [float(water[k]) for k in at]
    return series


# ============================================================================ metrics

def interpolate(xs, ys, x):
    """ys at x, linear in xs (increasing); None beyond the last point by more than 1e-9."""
    import numpy as np

    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    if x > xs[-1] * (1 + 1e-9) or x < xs[0]:
        return None
    return float(np.interp(x, xs, ys))


def breakthrough(series, well, threshold=BREAKTHROUGH_CUT):
    """(days, PVI) where the well's water cut first exceeds ``threshold``, linear between
    the two reports around it; (None, None) if it never does."""
    cut, days, pvi = series["water_cut"][well], series["time_days"], series["pvi"]
    for k in range(1, len(cut)):
        if cut[k] > threshold:
            fraction = (threshold - cut[k - 1]) / (cut[k] - cut[k - 1])
            return (days[k - 1] + fraction * (days[k] - days[k - 1]),
                    pvi[k - 1] + fraction * (pvi[k] - pvi[k - 1]))
    return None, None


def producer_metrics(series, well, end_pvi):
    """Breakthrough, water cut at CUT_PVIS and cumulative oil [m^3] at ``end_pvi``."""
    days, pvi = breakthrough(series, well)
    metrics = {"breakthrough_days": days, "breakthrough_pvi": pvi,
               "cumulative_oil_end": interpolate(series["pvi"], series["cumulative_oil"][well],
                                                 end_pvi)}
    for target in CUT_PVIS:
        metrics[f"water_cut_{target:g}"] = interpolate(series["pvi"], series["water_cut"][well],
                                                       target)
    return metrics


def injector_bhp(series, injector):
    """Injector BHP [bar] at the first report after t = 0 and at CUT_PVIS, and its
    injection rate [m^3/day] at the first report (``first_rate``)."""
    bhp = series["bhp_bar"][injector]
    values = {"first": bhp[1] if len(bhp) > 1 else None,
              "first_rate": -series["water_rate"][injector][1] if len(bhp) > 1 else None}
    for target in CUT_PVIS:
        values[f"{target:g}"] = interpolate(series["pvi"], bhp, target)
    return values


def add_metrics(result, wells, end_pvi):
    """Producer and injector metrics of a run result, in place."""
    series = result["series"]
    result["producers"] = {w["name"]: producer_metrics(series, w["name"], end_pvi)
                           for w in wells if w["type"] == "producer"}
    result["injector_bhp"] = {w["name"]: injector_bhp(series, w["name"])
                              for w in wells if w["type"] == "injector"}
    result["end_pvi"] = series["pvi"][-1]
    return result


def tolerance_at(spacing):
    """The |relative difference| target at a spacing [m], or None if none applies."""
    for largest, limit in TARGETS:
        if spacing <= largest * (1 + 1e-9):
            return limit
    return None


def relative_differences(resim_result, darts_result):
    """{producer: (resim - open-DARTS) / open-DARTS cumulative oil at the end PVI}."""
    out = {}
    for name, metrics in resim_result["producers"].items():
        ours = metrics["cumulative_oil_end"]
        peer = darts_result["producers"].get(name, {}).get("cumulative_oil_end")
        out[name] = None if ours is None or not peer else (ours - peer) / peer
    return out


# ============================================================================ driver

def spawn(command, timeout):
    """Run a worker; its result dict, or {"failed": reason}."""
    environment = dict(os.environ)
    environment.update({name: "1" for name in THREAD_VARIABLES})
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                              env=environment)
    except subprocess.TimeoutExpired:
        return {"failed": f"timed out after {timeout} s"}
    for line in done.stdout.splitlines():
        if line.startswith(RESULT_MARKER):
            return json.loads(line[len(RESULT_MARKER):])
    tail = (done.stderr or done.stdout).strip().splitlines()[-4:]
    return {"failed": f"exit code {done.returncode}: {' | '.join(tail)}"}


def spawn_resim(args, spacing, field_path):
    return spawn([sys.executable, os.path.abspath(__file__), "--resim-worker",
                        "--case", args.case, "--field", field_path, "--spacing", repr(spacing),
                        "--end-pvi", repr(args.end_pvi),
                        "--report-every-pvi", repr(args.report_every_pvi)], args.timeout)


def spawn_darts(args, field_path, folder):
    out = os.path.join(folder, "darts_result.json")
    answer = spawn([args.darts_python, os.path.abspath(__file__), "--darts-worker",
                          "--field", field_path, "--out", out], args.timeout)
    if "out" not in answer:
        return answer
    with open(answer["out"]) as handle:
        return json.load(handle)


def grid_label(result):
    return f"{result['n_side']}x{result['n_side']}"


def runs_table(runs):
    """One row per (resolution, simulator): wall times, load, counters, injector BHP."""
    headers = ["grid", "simulator", "cells", "total s", "cpu s", "load before", "load after",
               "steps", "p solves / newton", "linear its", "reports", "end PVI",
               "I rate first m3/d", "I BHP first bar", "I BHP @0.5 bar", "I BHP @1 bar"]
    rows = []
    for spacing, simulator, r in runs:
        if "failed" in r or "missing" in r:
            rows.append([f"{spacing:g} m", simulator] + ["-"] * 13
                        + [(r.get("failed") or r.get("missing"))[:70]])
            continue
        bhp = next(iter(r["injector_bhp"].values()), {})
        counts = str(r["pressure_solves"]) if simulator == "resim" else str(r["newton"])
        rows.append([grid_label(r), simulator, f"{r['cells']:,}", fmt(r["total_s"], ".1f"),
                     fmt(r["cpu_s"], ".1f"), load_text(r["load_before"]),
                     load_text(r["load_after"]), str(r["steps"]), counts,
                     str(r.get("linear", "-")), str(r["reports"]), fmt(r["end_pvi"], ".4f"),
                     fmt(bhp.get("first_rate"), ".1f"), fmt(bhp.get("first"), ".1f"),
                     fmt(bhp.get("0.5"), ".1f"),
                     fmt(bhp.get("1"), ".1f")])
    return markdown(headers, rows)


def producers_table(runs, end_pvi):
    """One row per (resolution, producer, simulator)."""
    headers = ["grid", "well", "simulator", "BT days", "BT PVI", "WC@0.5", "WC@1",
               f"Np@{end_pvi:g} PVI m3"]
    rows = []
    by_spacing = {}
    for spacing, simulator, r in runs:
        if "producers" in r:
            by_spacing.setdefault(spacing, []).append((simulator, r))
    for entries in by_spacing.values():
        names = list(entries[0][1]["producers"])
        for name in names:
            for simulator, r in entries:
                m = r["producers"][name]
                rows.append([grid_label(r), name, simulator, fmt(m["breakthrough_days"], ".0f"),
                             fmt(m["breakthrough_pvi"], ".3f"), fmt(m["water_cut_0.5"], ".3f"),
                             fmt(m["water_cut_1"], ".3f"), fmt(m["cumulative_oil_end"], ",.0f")])
    return markdown(headers, rows)


def comparison(runs):
    """{spacing: {producer: relative difference}} for every spacing with both results."""
    results = {}
    for spacing, simulator, r in runs:
        if "producers" in r:
            results.setdefault(spacing, {})[simulator] = r
    return {spacing: relative_differences(pair["resim"], pair["open-darts"])
            for spacing, pair in results.items() if {"resim", "open-darts"} <= set(pair)}


def comparison_table(differences, runs):
    """Rows per (resolution, producer): both cumulatives, the difference, target, verdict."""
    results = {(s, sim): r for s, sim, r in runs if "producers" in r}
    headers = ["grid", "well", "Np resim m3", "Np DARTS m3", "resim vs DARTS", "target",
               "verdict"]
    rows = []
    for spacing, per_well in differences.items():
        ours, peer = results[(spacing, "resim")], results[(spacing, "open-darts")]
        limit = tolerance_at(spacing)
        for name, difference in per_well.items():
            verdict = "-" if limit is None or difference is None else \
                ("PASS" if abs(difference) <= limit else "FAIL")
            rows.append([grid_label(ours), name,
                         fmt(ours["producers"][name]["cumulative_oil_end"], ",.0f"),
                         fmt(peer["producers"][name]["cumulative_oil_end"], ",.0f"),
                         fmt(None if difference is None else 100 * difference, ".2f", True) + " %",
                         "-" if limit is None else f"±{100 * limit:g} %", verdict])
    return markdown(headers, rows)


def shrinking_lines(differences):
    """Per producer: |difference| from the coarsest to the finest spacing, shrinking or not."""
    spacings = sorted(differences, reverse=True)
    if len(spacings) < 2:
        return ["(one resolution only: no refinement trend)"], None
    lines, verdicts = [], []
    for name in differences[spacings[0]]:
        values = [differences[s][name] for s in spacings]
        if any(v is None for v in values):
            lines.append(f"  {name}: incomplete")
            continue
        ok = all(abs(b) < abs(a) for a, b in zip(values, values[1:]))
        verdicts.append(ok)
        trend = " -> ".join(f"{100 * abs(v):.2f}" for v in values)
        lines.append(f"  {name}: |difference| {trend} % at "
                     f"{' -> '.join(f'{s:g}' for s in spacings)} m: "
                     f"{'shrinking' if ok else 'NOT shrinking'}")
    return lines, (all(verdicts) if verdicts else None)


def self_convergence_table(runs):
    """Each simulator's cumulative oil at the end PVI relative to its own finest resolution
    [%]: the grid error of each, the yardstick for the differences between them."""
    by_simulator = {}
    for spacing, simulator, r in runs:
        if "producers" in r:
            by_simulator.setdefault(simulator, {})[spacing] = r
    names = list(next(iter(next(iter(by_simulator.values())).values()))["producers"]) \
        if by_simulator else []
    headers = ["simulator", "grid", "finest", *[f"{name} vs finest %" for name in names]]
    rows = []
    for simulator, by_spacing in by_simulator.items():
        finest = by_spacing[min(by_spacing)]
        for spacing in sorted(by_spacing, reverse=True)[:-1]:
            r = by_spacing[spacing]
            cells = []
            for name in names:
                a = r["producers"][name]["cumulative_oil_end"]
                b = finest["producers"][name]["cumulative_oil_end"]
                cells.append(fmt(None if a is None or not b else 100 * (a - b) / b, ".2f", True))
            rows.append([simulator, grid_label(r), grid_label(finest), *cells])
    return markdown(headers, rows) if rows else None


def parse_spacings(text):
    return [float(v) for v in text.replace(",", " ").split()]


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--spacings", type=parse_spacings, default=None,
                        help="particle / cell spacings [m], comma separated (default 12,6,3: "
                        "50^2, 100^2, 200^2 cells)")
    parser.add_argument("--quick", action="store_true", help="spacings 12 and 6 m only")
    parser.add_argument("--smoke", action="store_true",
                        help=f"tiny check for the test suite: {SMOKE_SPACING:g} m, resim only, "
                        f"to {SMOKE_END_PVI:g} PVI, in this process")
    parser.add_argument("--report-every-pvi", type=float, default=REPORT_EVERY_PVI,
                        help="report interval in PVI of both simulators (default "
                        f"{REPORT_EVERY_PVI})")
    parser.add_argument("--darts-python", default=None,
                        help=f"interpreter with open-DARTS (default {DEFAULT_DARTS_PYTHON} if it "
                        "exists, else this one)")
    parser.add_argument("--no-darts", action="store_true", help="run resim only")
    parser.add_argument("--out", default=None, help="also write every number to this JSON file")
    parser.add_argument("--timeout", type=float, default=None, help="time limit per run [s]")
    parser.add_argument("--case", default=DEFAULT_CASE, help=argparse.SUPPRESS)
    parser.add_argument("--end-pvi", type=float, default=END_PVI, help=argparse.SUPPRESS)
    parser.add_argument("--resim-worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--darts-worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--field", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--spacing", type=float, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.darts_python is None:
        args.darts_python = DEFAULT_DARTS_PYTHON if os.path.exists(DEFAULT_DARTS_PYTHON) \
            else sys.executable
    return args


def run_smoke(args, folder):
    """The ``--smoke`` run: one coarse spacing, resim only, in this process."""
    field = os.path.join(folder, f"field_{SMOKE_SPACING:g}m.npz")
    spec = write_field(args.case, SMOKE_SPACING, args.report_every_pvi, SMOKE_END_PVI, field)
    result = run_resim(args.case, field, SMOKE_SPACING, SMOKE_END_PVI, args.report_every_pvi)
    return [(SMOKE_SPACING, "resim", add_metrics(result, spec["wells"], SMOKE_END_PVI))], \
        {SMOKE_SPACING: spec}


def run_all(args, spacings, folder):
    """Every (resolution, simulator) run, one at a time, with a progress line each."""
    runs, scenarios = [], {}
    use_darts = not args.no_darts
    for spacing in spacings:
        field = os.path.join(folder, f"field_{spacing:g}m.npz")
        spec = write_field(args.case, spacing, args.report_every_pvi, args.end_pvi, field)
        scenarios[spacing] = spec
        simulators = ["resim"] + (["open-darts"] if use_darts else [])
        for simulator in simulators:
            start = time.perf_counter()
            if simulator == "resim":
                result = spawn_resim(args, spacing, field)
            else:
                result = spawn_darts(args, field, folder)
                if "missing" in result:
                    print(f"#   open-DARTS not found in {args.darts_python} "
                          f"({result['missing']}): resim only from here", flush=True)
                    use_darts = False
                    continue
            if "failed" not in result:
                add_metrics(result, spec["wells"], args.end_pvi)
            runs.append((spacing, simulator, result))
            status = result.get("failed") or f"total {result['total_s']:.1f} s"
            print(f"#   {spec['nx']}x{spec['ny']} {simulator}: {time.perf_counter() - start:.1f} s "
                  f"wall ({status}); load average now {load_text(load_average())}", flush=True)
    return runs, scenarios


def print_header(args, spacings, case):
    import resim

    print(f"# resim {resim.__version__} against open-DARTS on the same cells: "
          f"{os.path.relpath(args.case)} ({case.description})")
    print(f"# spacings {', '.join(f'{s:g}' for s in spacings)} m, reports every "
          f"{args.report_every_pvi:g} PVI to {args.end_pvi:g} PVI; "
          f"{'resim only' if args.no_darts else 'open-DARTS: ' + args.darts_python}")
    print(f"# machine: {os.cpu_count()} logical CPUs, load average "
          f"{load_text(load_average())} at start; 1 BLAS/OpenMP/numba thread per run; "
          "one simulator at a time", flush=True)


def print_wells(scenarios):
    for spec in scenarios.values():
        cells = ", ".join(f"{w['name']} ({w['i']},{w['j']}) at "
                          f"({w['cell_centre'][0]:g}, {w['cell_centre'][1]:g}) m"
                          for w in spec["wells"])
        print(f"# {spec['nx']}x{spec['ny']} well cells (i, j 0-based, i along x): {cells}")


def report(runs, scenarios, args):
    """Print the tables; returns the comparison numbers for the JSON file."""
    print()
    print_wells(scenarios)
    print("\n## Runs (one row per resolution and simulator)\n")
    print(runs_table(runs))
    print("\ntotal s: resim's RunSummary.total_seconds (set-up, stepping, output; warm-up not "
          "counted), open-DARTS model build + init + run; p solves / newton: resim pressure "
          "solves, open-DARTS Newton iterations; I rate, I BHP: injection rate and injector "
          "bottom-hole pressure at the first report after t = 0, BHP also at 0.5 and 1 PVI.")
    print("\n## Producers (one row per resolution, producer and simulator)\n")
    print(producers_table(runs, args.end_pvi))
    print(f"\nBT: water cut first above {BREAKTHROUGH_CUT:g}, linear between reports; WC@x: "
          f"water cut at x PVI; Np: cumulative oil produced at {args.end_pvi:g} PVI.")
    differences = comparison(runs)
    verdict = {"differences": {f"{s:g}": d for s, d in differences.items()}}
    if differences:
        print("\n## Cumulative oil at 1 PVI, resim against open-DARTS at the same resolution\n")
        print(comparison_table(differences, runs))
        print(f"\nTargets: within {100 * TARGETS[1][1]:g} % at the shipped "
              f"{SHIPPED_SPACING:g} m, within {100 * TARGETS[0][1]:g} % from "
              f"{TARGETS[0][0]:g} m down, and shrinking with refinement:")
        lines, shrinking = shrinking_lines(differences)
        print("\n".join(lines))
        passes = [abs(d) <= tolerance_at(s) for s, per in differences.items()
                  for d in per.values() if d is not None and tolerance_at(s) is not None]
        verdict.update({"within_targets": all(passes) if passes else None,
                        "shrinking": shrinking})
        print(f"  overall: within targets {fmt_verdict(verdict['within_targets'])}; "
              f"shrinking {fmt_verdict(shrinking)}")
    convergence = self_convergence_table(runs)
    if convergence:
        print(f"\n## Each simulator against its own finest resolution (Np at {args.end_pvi:g} "
              "PVI)\n")
        print(convergence)
    print(f"\n# load average at the end: {load_text(load_average())}")
    return verdict


def fmt_verdict(value):
    return "n/a" if value is None else ("PASS" if value else "FAIL")


def main(argv=None):
    args = parse_args(argv)
    if args.darts_worker:
        darts_worker(args)
        return 0
    from resim import numba_cache

    numba_cache.configure()   # this script owns its process: key numba's cache by resim's sources
    if args.resim_worker:
        resim_worker(args)
        return 0

    import resim

    if args.smoke:
        args.no_darts, args.end_pvi = True, SMOKE_END_PVI
    spacings = [SMOKE_SPACING] if args.smoke else \
        (args.spacings or list(QUICK_SPACINGS if args.quick else FULL_SPACINGS))
    print_header(args, spacings, resim.load_case(args.case))
    folder = tempfile.mkdtemp(prefix="heterogeneous_peer_")
    try:
        if args.smoke:
            runs, scenarios = run_smoke(args, folder)
        else:
            start = time.perf_counter()
            warm_up(args.case)
            print(f"# warm-up in the driver (numba compile or cache load): "
                  f"{time.perf_counter() - start:.1f} s (not counted)", flush=True)
            runs, scenarios = run_all(args, spacings, folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    verdict = report(runs, scenarios, args)
    if args.out:
        with open(args.out, "w") as handle:
            json.dump({"case": os.path.abspath(args.case), "spacings_m": spacings,
                       "report_every_pvi": args.report_every_pvi, "end_pvi": args.end_pvi,
                       "cpu_count": os.cpu_count(), "scenarios": {f"{s:g}": v for s, v in
                                                                  scenarios.items()},
                       "runs": [{"spacing_m": s, "simulator": sim, **r} for s, sim, r in runs],
                       **verdict}, handle, indent=1, default=str)
        print(f"# every number written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
