#!/usr/bin/env python
"""IMPES reference benchmark: the quarter five-spot at several resolutions, against open-DARTS.

Scenario: cases/quarter_five_spot.toml (600 m x 600 m x 10 m, 300 mD, porosity 0.2,
water 1 cP, oil 5 cP, Corey 2/2, swc = sor = 0.1, water injector 200 m3/day at
(0, 0), producer at 150 bar BHP at (600, 600), to 1.0 PVI), reported every
0.01 PVI. Both breakthrough times are read at the solvers' own step resolution: resim's
from its per-step well series, open-DARTS's from the producer's cut after every converged
time step; the readings from the reports are kept (``breakthrough_pvi_reports``).
Every (resolution, transport step,
transport order) configuration runs in its own subprocess, after a small warm-up run
(numba compile or cache load, solver imports) that is not counted; so does every
open-DARTS run (in the interpreter given by --darts-python).

Prints, as Markdown: for each resim run the wall time split pressure / transport /
output / total, transport steps, pressure solves, breakthrough PVI, water cut and
recovery at 1 PVI and the worst water balance; local-implicit against explicit
transport when both run; open-DARTS on this machine; the time ratio resim / open-DARTS
per resolution and transport order; a work-precision table (errors against the finest
open-DARTS run versus wall time) with the equal-error time ratio interpolated log-log;
the targets of the issue with PASS/FAIL; and (--scaling) the cost per particle-step
from 1e4 to 1e6 particles.

Run ``python benchmarks/impes_reference.py --help`` for the options; see
benchmarks/README.md for what the columns mean. The open-DARTS worker needs only the
standard library, numpy and open-DARTS (not resim), so this module imports nothing
else at its top.
"""

import argparse
import csv
import itertools
import json
import math
import os
import resource
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_CASE = os.path.join(os.path.dirname(HERE), "cases", "quarter_five_spot.toml")

FULL_SIDES = (30, 60, 120)           # particles (and open-DARTS cells) per side
QUICK_SIDES = (10, 20)
REFERENCE_SIDE = 240                 # the finest open-DARTS run: the work-precision reference
QUICK_REPORT_EVERY_PVI = 0.05
SCALING_SPACINGS = (6.0, 3.0, 1.5, 0.6)
TRANSPORTS = ("local-implicit", "explicit")
TRANSPORT_LABELS = {"local-implicit": "LI", "explicit": "EX"}
ORDERS = (1, 2)
REPORT_EVERY_PVI = 0.01
END_PVI = 1.0
BREAKTHROUGH_CUT = 1e-3
WARMUP_SPACING = 60.0          # 10 x 10 particles
WARMUP_END_PVI = 0.05
RESULT_MARKER = "@@RESULT@@ "
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
                    "BLIS_NUM_THREADS", "NUMBA_NUM_THREADS")
QUANTITIES = (("breakthrough_pvi", "BT"), ("water_cut", "WC@1"), ("recovery", "RF@1"))

# open-DARTS 2.0 peer figures for this scenario at 120x120 (fully implicit, TPFA,
# structured grid), used only when open-DARTS is not run here
PEER = {"breakthrough_pvi": 0.32, "water_cut": 0.866, "recovery": 0.586}

# the targets of the issue, all at TARGET_SIDE x TARGET_SIDE unless said otherwise
TARGET_SIDE = 120
SPEED_TARGET = 3.0             # resim at least 3x faster than open-DARTS in the same run
ACCURACY_TOLERANCE = 0.005     # |resim - open-DARTS| of BT, WC@1 and RF@1
EQUAL_ERROR_TARGET = 0.2       # resim time / open-DARTS time at equal error (all sides)
STARVED_CPU_FRACTION = 0.9     # a run whose CPU time is below this x its wall time was starved
ERROR_FLOOR = 1e-5             # errors below this count as this (log-log interpolation)

# scaling: PVI simulated per m^2 of spacing^2. The explicit step is set by the
# injector particle, dt ~ phi h^2 H / (q f'_max), so end_pvi ~ h^2 keeps the number of
# transport steps about the same at every size (~60 explicit, ~10 local-implicit).
SCALING_PVI_PER_M2 = 5e-5
SCALING_REPORTS = 3            # reports in the short run (they force no pressure update)
SCALING_WELL_RADIUS = 0.01     # [m]: the case's 0.1 m exceeds the Peaceman equivalent radius
#                                (0.08 x spacing) below 1.25 m spacing; used at every scaling size


# ----------------------------------------------------------------------------- helpers

def peak_rss_mb():
    kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kib / 1024.0 if sys.platform != "darwin" else kib / 2**20


def load_average():
    try:
        return "/".join(f"{value:.2f}" for value in os.getloadavg())
    except OSError:
        return "n/a"


def breakthrough_pvi(pvi, cut, threshold=BREAKTHROUGH_CUT):
    """PVI where the water cut first exceeds ``threshold``, linear between samples (reports
    or time steps).

    None when it never does.
    """
    for k, value in enumerate(cut):
        if value > threshold:
            if k == 0:
                return float(pvi[0])
            p0, p1, c0, c1 = float(pvi[k - 1]), float(pvi[k]), float(cut[k - 1]), float(value)
            return p0 + (p1 - p0) * (threshold - c0) / (c1 - c0)
    return None


def cut_after_breakthrough(cut, threshold=BREAKTHROUGH_CUT):
    """The water cut at the first report above ``threshold`` (None when none is): when it is
    far above the threshold, the front arrived within one report interval and the
    interpolated breakthrough sits just after the report before it."""
    return next((float(value) for value in cut if value > threshold), None)


def step_interval_at(pvi, cut, threshold=BREAKTHROUGH_CUT):
    """The PVI length of the step (or report interval) in which the cut first exceeds
    ``threshold``: how finely that breakthrough is resolved. None when it never does."""
    k = next((k for k, value in enumerate(cut) if value > threshold), None)
    return None if k is None or k == 0 else float(pvi[k]) - float(pvi[k - 1])


def value_at(pvi, values, target):
    """``values`` at PVI ``target`` (linear between reports; the last report when beyond)."""
    import numpy as np

    pvi, values = np.asarray(pvi, float), np.asarray(values, float)
    if target >= pvi[-1]:
        return float(values[-1])
    return float(np.interp(target, pvi, values))


def scenario_of(case):
    """The scenario parameters (SI) of a resim case, as plain JSON for the open-DARTS worker.

    Porosity and permeability are read from the rock at the particles of a coarse cloud;
    the open-DARTS model takes them as uniform, so the case must be homogeneous and isotropic.
    Viscosities are the case's fluid (``case.fluid.water.viscosity``); densities are
    parameters of the gravity effect (``case.effects["gravity"]``), and without it the
    peer (which always has densities) gets 1000 and 800 kg/m^3, which then move nothing.
    """
    import copy

    import numpy as np

    coarse = copy.deepcopy(case)
    coarse.particles.spacing = float(min(case.model.geometry.lengths)) / 10.0
    _, rock = coarse.model.build(coarse.particles)
    porosity, permeability = rock.porosity, rock.permeability
    if np.ptp(porosity) > 1e-12 * porosity.max() or \
            np.ptp(permeability[:, 0, 0]) > 1e-12 * permeability[:, 0, 0].max() or \
            np.abs(permeability[:, 0, 1]).max() > 0 or \
            np.ptp(permeability[:, 1, 1] - permeability[:, 0, 0]) > 0:
        raise ValueError("the open-DARTS comparison model needs a homogeneous isotropic rock")
    geometry, relperm = case.model.geometry, case.relperm
    gravity = case.effects.get("gravity")
    wells = [{"name": str(w.name), "type": str(w.type),
              "position": [float(v) for v in w.position],
              "rate": None if w.rate is None else float(w.rate),
              "bhp": None if w.bhp is None else float(w.bhp),
              "bhp_limit": None if w.bhp_limit is None else float(w.bhp_limit),
              "radius": float(w.radius), "skin": float(w.skin)} for w in case.wells]
    return {
        "lower": [float(v) for v in geometry.lower], "upper": [float(v) for v in geometry.upper],
        "thickness": float(geometry.thickness),
        "permeability": float(permeability[0, 0, 0]), "porosity": float(porosity[0]),
        "water_viscosity": float(case.fluid.water.viscosity),
        "oil_viscosity": float(case.fluid.oil.viscosity),
        "water_density": float(gravity.water_density) if gravity else 1000.0,
        "oil_density": float(gravity.oil_density) if gravity else 800.0,
        "swc": float(relperm.swc), "sor": float(relperm.sor), "nw": float(relperm.nw),
        "no": float(relperm.no), "krw_max": float(relperm.krw_max),
        "kro_max": float(relperm.kro_max),
        "initial_water_saturation": float(case.initial.uniform_saturation(relperm)),
        "initial_pressure": float(case.initial.pressure),
        "wells": wells, "end_pvi": float(case.schedule.end_pvi),
    }


def has_transport_order(case):
    """True if this resim's Numerics has the ``transport_order`` key (1 or 2)."""
    return hasattr(case.numerics, "transport_order")


# ----------------------------------------------------------------------------- resim worker

def configure(case, spacing, transport, end_pvi, report_every_pvi, solver=None, order=None,
              mobility_change=None):
    """Set the run's spacing, transport step and order, schedule (and solver, and
    ``numerics.mobility_change`` when given) on ``case``.

    ``order`` None leaves the case's transport order; 1 on a resim without the key is the
    only transport there is; 2 there raises ValueError.
    """
    case.particles.spacing = spacing
    case.numerics.transport = transport
    if order is not None:
        if has_transport_order(case):
            case.numerics.transport_order = order
        elif order != 1:
            raise ValueError(f"transport order {order}: this resim has no "
                             "numerics.transport_order (first order only)")
    case.schedule.end, case.schedule.report_every = None, None
    case.schedule.end_pvi = end_pvi
    case.schedule.report_every_pvi = report_every_pvi
    if solver is not None:
        case.numerics.linear_solver = solver
    if mobility_change is not None:
        case.numerics.mobility_change = mobility_change
    return case


def warm_up(case_path, transport, order=None):
    """Tiny runs (direct and AMG pressure solves) so numba kernels and pyamg are loaded."""
    import resim

    for solver in ("auto", "gmres-amg"):
        case = configure(resim.load_case(case_path), WARMUP_SPACING, transport, WARMUP_END_PVI,
                         WARMUP_END_PVI / 2, solver, order)
        resim.run(case, return_summary=True)


def run_resim(case_path, spacing, transport, end_pvi, report_every_pvi, well_radius=None,
              order=None, mobility_change=None):
    import numpy as np

    import resim
    from resim.io.well_series import breakthrough

    case = configure(resim.load_case(case_path), spacing, transport, end_pvi, report_every_pvi,
                     order=order, mobility_change=mobility_change)
    if well_radius is not None:
        for well in case.wells:
            well.radius = well_radius
    cpu = time.process_time()
    start = time.perf_counter()
    dataset, summary = resim.run(case, return_summary=True)
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu
    pvi = dataset["pvi"].values
    cut = dataset["field_water_cut"].values
    recovery = dataset["recovery_factor"].values
    balance = np.abs(dataset["water_volume_balance_relative"].values)
    n = int(dataset.attrs["n_particles"])
    other = summary.total_seconds - summary.pressure_seconds - summary.transport_seconds \
        - summary.output_seconds
    return {
        "spacing_m": spacing, "transport": transport,
        "order": getattr(case.numerics, "transport_order", 1), "particles": n,
        "mobility_change": case.numerics.mobility_change,
        "n_side": round(math.sqrt(n)),
        "pressure_s": summary.pressure_seconds, "transport_s": summary.transport_seconds,
        "output_s": summary.output_seconds, "setup_s": other, "total_s": summary.total_seconds,
        "call_s": wall, "cpu_s": cpu,
        "steps": summary.steps, "pressure_solves": summary.pressure_solves,
        "reports": summary.reports, "retried": summary.failures,
        "end_pvi": float(pvi[-1]),
        # from the per-step well series: the producer's cut at every transport step
        "breakthrough_pvi": getattr(breakthrough(dataset, cut=BREAKTHROUGH_CUT), "pvi", None),
        "breakthrough_pvi_reports": breakthrough_pvi(pvi, cut),
        "cut_after_breakthrough": cut_after_breakthrough(cut),
        "water_cut": value_at(pvi, cut, END_PVI),
        "recovery": value_at(pvi, recovery, END_PVI),
        "max_balance": max(summary.max_balance_relative, float(balance.max())),
        "scheme": dataset.attrs.get("scheme", ""),
    }


def worker_resim(args):
    start = time.perf_counter()
    warm_up(args.case, args.transport_one, args.order)
    warm = time.perf_counter() - start
    if args.worker == "scaling":
        end = SCALING_PVI_PER_M2 * args.spacing ** 2 if args.end_pvi is None else args.end_pvi
        result = run_resim(args.case, args.spacing, args.transport_one, end, end / SCALING_REPORTS,
                           well_radius=SCALING_WELL_RADIUS, order=args.order)
    else:
        result = run_resim(args.case, args.spacing, args.transport_one, END_PVI,
                           args.report_every_pvi, order=args.order,
                           mobility_change=args.mobility_change)
    result["warmup_s"] = warm
    result["peak_mb"] = peak_rss_mb()
    print(RESULT_MARKER + json.dumps(result), flush=True)


# ----------------------------------------------------------------------------- open-DARTS worker

DARTS_DT_FIRST = 0.01      # [day]
DARTS_DT_MAX = 10.0        # [day] (the open-DARTS default; --darts-dt-max, --reference-dt-max)
DARTS_OBL_P_STEP = 5.0     # [bar] OBL grid; 1 bar and 1e-3 gave the same results 4x slower
DARTS_OBL_Z_STEP = 5e-3
DARTS_COMPRESSIBILITY = 1e-5   # [1/bar] both phases; rock 1e-6 1/bar (open-DARTS default)
DARTS_ZERO = 1e-10


def worker_darts(args):
    """Subprocess entry of the open-DARTS run; prints {"missing": ...} if it is not installed.

    ``darts.engines`` is imported before numpy: the open-DARTS wheel ships a newer
    libstdc++ than the system's, and numpy's C++ parts would otherwise load the older one
    first (``GLIBCXX_3.4.32 not found``).
    """
    try:
        import darts.engines  # noqa: F401
    except ImportError as error:
        print(RESULT_MARKER + json.dumps({"missing": f"{type(error).__name__}: {error}"}), flush=True)
        return
    scenario = json.loads(args.scenario)
    result = run_darts(scenario, args.spacing, args.report_every_pvi, END_PVI,
                       args.darts_dt_max)
    result["peak_mb"] = peak_rss_mb()
    try:
        from importlib.metadata import version

        result["version"] = version("open-darts")
    except Exception:  # noqa: BLE001 - the version is informative only
        result["version"] = "?"
    print(RESULT_MARKER + json.dumps(result), flush=True)


def run_darts(scenario, spacing, report_every_pvi, end_pvi, dt_max=DARTS_DT_MAX):
    """The scenario in open-DARTS: structured grid, TPFA, fully implicit dead-oil physics.

    Same box, rock, fluids, Corey curves, wells (corner cells) and controls as the resim
    case; both phases slightly compressible (open-DARTS has no incompressible mode).
    Reports every ``report_every_pvi`` (run(days) per report); at each report the producer
    water cut is f_w(S_w) of the producer's cell (what a well produces from its block),
    the recovery is the oil mass that left the reservoir over the initial oil mass and
    the PVI is injection rate x time / pore volume.

    The producer's cut is also sampled after every converged open-DARTS time step (the
    model's ``after_converged_timestep`` hook; one cell, so it costs nothing measurable),
    and ``breakthrough_pvi`` is read from those steps, linear between them, as resim's
    is from its per-step well series; ``breakthrough_pvi_reports`` is the reading from the
    reports.
    """
    import contextlib
    import shutil
    import tempfile

    import numpy as np
    from darts.engines import redirect_darts_output, well_control_iface
    from darts.input.input_data import InputData
    from darts.models.darts_model import DartsModel
    from darts.physics.dead_oil import DeadOil
    from darts.physics.properties.basic import ConstFunc, PhaseRelPerm
    from darts.physics.properties.density import DensityBasic
    from darts.reservoirs.struct_reservoir import StructReservoir

    md, bar, cp, day = 9.869233e-16, 1e5, 1e-3, 86400.0
    sc = scenario
    lengths = np.subtract(sc["upper"], sc["lower"])
    nx, ny = (round(v / spacing) for v in lengths)
    thickness = sc["thickness"]

    class QuarterFiveSpot(DartsModel):
        def __init__(self):
            super().__init__()
            self.timer.node["initialization"].start()
            k = sc["permeability"] / md
            self.reservoir = StructReservoir(self.timer, nx=nx, ny=ny, nz=1, dx=spacing,
                                             dy=spacing, dz=thickness, permx=k, permy=k,
                                             permz=k, poro=sc["porosity"], depth=2000.0)
            idata = InputData(type_hydr="isothermal", type_mech="none", init_type="uniform")
            idata.fluid.components = ["w", "o"]   # component i lives in phase i
            idata.fluid.phases = ["water", "oil"]
            idata.fluid.Mw = [1.0, 1.0]
            idata.fluid.density = {
                "water": DensityBasic(dens0=sc["water_density"], compr=DARTS_COMPRESSIBILITY),
                "oil": DensityBasic(dens0=sc["oil_density"], compr=DARTS_COMPRESSIBILITY)}
            idata.fluid.viscosity = {"water": ConstFunc(sc["water_viscosity"] / cp),
                                     "oil": ConstFunc(sc["oil_viscosity"] / cp)}
            # PhaseRelPerm: water kr = 0 below 'sgr', kr = kre above 1 - 'swc'; oil kr = 0
            # below 'swc' (of oil), kre above 1 - 'sgr'; denominator 1 - swc - sgr
            idata.fluid.rel_perm = {
                "water": PhaseRelPerm("water", swc=sc["sor"], sgr=sc["swc"], kre=sc["krw_max"],
                                      n=sc["nw"]),
                "oil": PhaseRelPerm("oil", swc=sc["sor"], sgr=sc["swc"], kre=sc["kro_max"],
                                    n=sc["no"])}
            idata.obl.p_step, idata.obl.p_origin = DARTS_OBL_P_STEP, 1.0
            idata.obl.z_step, idata.obl.z_origin = DARTS_OBL_Z_STEP, DARTS_ZERO
            idata.obl.epsilon_z = DARTS_ZERO
            self.physics = DeadOil(idata, self.timer, thermal=False)
            self.timer.node["initialization"].stop()

        def set_wells(self, verbose=None):
            for w in sc["wells"]:
                i = 1 if w["position"][0] < sc["lower"][0] + lengths[0] / 2 else nx
                j = 1 if w["position"][1] < sc["lower"][1] + lengths[1] / 2 else ny
                self.reservoir.add_well(w["name"])
                self.reservoir.add_perforation(w["name"], (i, j, 1), well_diameter=2 * w["radius"],
                                               skin=w["skin"])

        def after_converged_timestep(self):
            super().after_converged_timestep()
            cell = np.array(self.physics.engine.X, copy=False)[2 * producer_cell:
                                                                2 * producer_cell + 2]
            step_days.append(float(self.physics.engine.t))
            step_cut.append(float(fractional_flow(cell_water_saturation(cell[0], cell[1]))))

        def set_solver(self):
            self.ts_control.dt_first = DARTS_DT_FIRST
            self.ts_control.dt_max = dt_max
            super().set_solver()

        def set_initial_conditions(self):
            sw = sc["initial_water_saturation"]
            water, oil = sw * sc["water_density"], (1 - sw) * sc["oil_density"]
            self.physics.set_initial_conditions_from_array(
                self.reservoir.mesh, {"pressure": sc["initial_pressure"] / bar,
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
                        is_inj=injector, target=w["rate"] * day,
                        phase_name="water" if injector else None, inj_composition=composition)
                    if w["bhp_limit"] is not None:
                        self.physics.set_well_controls(
                            wctrl=well.constraint, control_type=well_control_iface.BHP,
                            is_inj=injector, target=w["bhp_limit"] / bar,
                            inj_composition=composition)
                else:
                    self.physics.set_well_controls(
                        wctrl=well.control, control_type=well_control_iface.BHP,
                        is_inj=injector, target=w["bhp"] / bar, inj_composition=composition)

    injection = sum(w["rate"] for w in sc["wells"] if w["type"] == "injector")  # [m^3/s]
    pore_volume = sc["porosity"] * lengths[0] * lengths[1] * thickness
    interval_days = report_every_pvi * pore_volume / injection / day
    producer = next(w for w in sc["wells"] if w["type"] == "producer")
    p_i = 0 if producer["position"][0] < sc["lower"][0] + lengths[0] / 2 else nx - 1
    p_j = 0 if producer["position"][1] < sc["lower"][1] + lengths[1] / 2 else ny - 1
    producer_cell = p_j * nx + p_i
    rock_compressibility = 1e-6
    step_days, step_cut = [], []   # [day], producer cut after each converged time step

    def cell_water_saturation(p, zw):
        """S_w from pressure [bar] and water mass fraction (arrays or scalars)."""
        vw = zw / (sc["water_density"] * (1 + DARTS_COMPRESSIBILITY * (p - 1.0)))
        vo = (1 - zw) / (sc["oil_density"] * (1 + DARTS_COMPRESSIBILITY * (p - 1.0)))
        return vw / (vw + vo)

    def saturation_and_oil(x, n):
        p, zw = x[0:2 * n:2], x[1:2 * n:2]
        rho_o = sc["oil_density"] * (1 + DARTS_COMPRESSIBILITY * (p - 1.0))
        sw = cell_water_saturation(p, zw)
        oil_mass = (sc["porosity"] * (1 + rock_compressibility * (p - 1.0)) * (1 - sw) * rho_o).sum()
        return sw, oil_mass

    def fractional_flow(sw):
        s = np.clip((sw - sc["swc"]) / (1 - sc["swc"] - sc["sor"]), 0.0, 1.0)
        lw = sc["krw_max"] * s ** sc["nw"] / sc["water_viscosity"]
        lo = sc["kro_max"] * (1 - s) ** sc["no"] / sc["oil_viscosity"]
        return lw / (lw + lo)

    folder = tempfile.mkdtemp(prefix="darts_qfs_")
    try:
        redirect_darts_output(os.path.join(folder, "darts.log"))
        with contextlib.redirect_stdout(sys.stderr):
            start = time.perf_counter()
            cpu = time.process_time()
            model = QuarterFiveSpot()
            model.verbose = 0
            model.init()
            model.set_output(output_folder=folder, save_initial=False, verbose=0)
            init_seconds = time.perf_counter() - start
            n = model.reservoir.mesh.n_res_blocks
            x = np.array(model.physics.engine.X, copy=False)
            sw, oil0 = saturation_and_oil(x, n)
            pvi, cut, recovery = [0.0], [float(fractional_flow(sw[producer_cell]))], [0.0]
            step_days.append(0.0)
            step_cut.append(cut[0])
            reports = round(end_pvi / report_every_pvi)
            for _ in range(reports):
                model.run(interval_days, save_well_data=False, save_well_data_after_run=False,
                          save_reservoir_data=False, verbose=0)
                x = np.array(model.physics.engine.X, copy=False)
                sw, oil = saturation_and_oil(x, n)
                pvi.append(model.physics.engine.t * day * injection / pore_volume)
                cut.append(float(fractional_flow(sw[producer_cell])))
                recovery.append(float(1.0 - oil / oil0))
            total = time.perf_counter() - start
            cpu = time.process_time() - cpu
            stats = model.nonlinear_solver.stats
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    step_pvi = [t * day * injection / pore_volume for t in step_days]
    return {"n_side": nx, "cells": nx * ny, "dt_max_day": dt_max, "init_s": init_seconds,
            "total_s": total,
            "cpu_s": cpu, "steps": int(stats.n_timesteps_total),
            "wasted_steps": int(stats.n_timesteps_wasted), "newton": int(stats.n_newton_total),
            "linear": int(stats.n_linear_total),
            "breakthrough_pvi": breakthrough_pvi(step_pvi, step_cut),
            "breakthrough_pvi_reports": breakthrough_pvi(pvi, cut),
            "cut_after_breakthrough": cut_after_breakthrough(cut),
            "cut_after_breakthrough_steps": cut_after_breakthrough(step_cut),
            "step_pvi_at_breakthrough": step_interval_at(step_pvi, step_cut),
            "water_cut": value_at(pvi, cut, END_PVI), "recovery": value_at(pvi, recovery, END_PVI),
            "end_pvi": pvi[-1]}




# ----------------------------------------------------------------------------- driver

def spawn(args, kind, spacing, transport=None, extra=(), python=None, order=None):
    command = [python or sys.executable, os.path.abspath(__file__), "--worker", kind,
               "--spacing", repr(spacing), "--case", args.case,
               "--report-every-pvi", repr(args.report_every_pvi), *extra]
    if transport:
        command += ["--transport-one", transport]
    if order is not None:
        command += ["--order", str(order)]
    if kind == "resim" and args.mobility_change is not None:
        command += ["--mobility-change", repr(args.mobility_change)]
    environment = dict(os.environ)
    if args.blas_threads > 0:
        environment.update({name: str(args.blas_threads) for name in THREAD_VARIABLES})
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=args.timeout,
                              env=environment, check=False)
    except subprocess.TimeoutExpired:
        return {"failed": f"timed out after {args.timeout} s"}
    for line in done.stdout.splitlines():
        if line.startswith(RESULT_MARKER):
            return json.loads(line[len(RESULT_MARKER):])
    tail = (done.stderr or done.stdout).strip().splitlines()[-4:]
    return {"failed": f"exit code {done.returncode}: {' | '.join(tail)}"}


def fmt(value, spec, signed=False):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, ("+" if signed else "") + spec)


def markdown(headers, rows):
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(headers)]
    lines = ["| " + " | ".join(h.rjust(w) for h, w in zip(headers, widths)) + " |",
             "|" + "|".join("-" * (w + 1) + ":" for w in widths) + "|"]
    lines += ["| " + " | ".join(c.rjust(w) for c, w in zip(r, widths)) + " |" for r in rows]
    return "\n".join(lines)


def grid_label(side):
    return f"{side}x{side}"


def pass_fail(ok):
    return "PASS" if ok else "FAIL"


def configuration_label(r):
    """'order 1 LI': the transport order and step of a resim run."""
    return f"order {r['order']} {TRANSPORT_LABELS[r['transport']]}"


def ok_runs(runs):
    return [r for r in runs if "failed" not in r and "unavailable" not in r]


def same_steps(darts_results):
    """The open-DARTS runs at the common ``--darts-dt-max`` (a reference run with its own
    time steps left out): those the time ratios and the same-resolution differences use."""
    return [d for d in ok_runs(darts_results) if not d.get("reference")]


# ----------------------------------------------------------------------------- work-precision

def pareto_front(points):
    """The work-precision curve of ``points`` [(seconds, error)]: sorted by time, each point
    kept only if it is more accurate than every faster one (errors floored at ERROR_FLOOR)."""
    front = []
    for seconds, error in sorted((s, max(e, ERROR_FLOOR)) for s, e in points if e is not None):
        if not front or error < front[-1][1]:
            front.append((seconds, error))
    return front


def seconds_at_error(front, error):
    """(seconds, bound) a solver with work-precision ``front`` needs for ``error``.

    Log-log linear between the two points of the front that bracket ``error``; ("<=", the
    fastest run's time) when even the fastest run is that accurate; (None, "not reached")
    when no run is.
    """
    error = max(error, ERROR_FLOOR)
    if not front or error < front[-1][1]:
        return None, "not reached"
    if error >= front[0][1]:
        return front[0][0], "<=" if error > front[0][1] else "="
    for (s0, e0), (s1, e1) in itertools.pairwise(front):
        if e1 <= error <= e0:
            w = math.log(error / e0) / math.log(e1 / e0)
            return math.exp(math.log(s0) + w * math.log(s1 / s0)), "="
    return None, "not reached"   # unreachable: the front is strictly decreasing


def errors_against(runs, reference):
    """Each run's |BT - ref|, |WC@1 - ref|, |RF@1 - ref| (None where a value is missing)."""
    for r in runs:
        for key, _ in QUANTITIES:
            value, ref = r.get(key), reference.get(key)
            r[f"{key}_error"] = None if value is None or ref is None else abs(value - ref)
    return runs


def equal_error_rows(resim_runs, peer_runs):
    """At the error of every peer run (the reference excluded), the time resim needs for it
    (its own work-precision curve, log-log), the peer's, and the ratio resim / peer.

    Returns dicts: quantity, peer n_side, error, resim_s, bound, peer_s, ratio.
    """
    rows = []
    for key, label in QUANTITIES:
        resim_front = pareto_front((r["total_s"], r[f"{key}_error"]) for r in resim_runs)
        peer_front = pareto_front((d["total_s"], d[f"{key}_error"]) for d in peer_runs)
        for d in peer_runs:
            error = d[f"{key}_error"]
            if error is None:
                continue
            peer_s, _ = seconds_at_error(peer_front, error)
            resim_s, bound = seconds_at_error(resim_front, error)
            rows.append({"quantity": label, "peer_side": d["n_side"], "error": error,
                         "resim_s": resim_s, "bound": bound, "peer_s": peer_s,
                         "ratio": None if resim_s is None else resim_s / peer_s})
    return rows


# ----------------------------------------------------------------------------- tables

def reference_table(results):
    headers = ["order", "transport", "grid", "particles", "pressure s", "transport s",
               "output s", "setup s", "total s", "cpu s", "steps", "p solves", "BT PVI",
               "WC@1", "RF@1", "max|bal|"]
    rows = []
    for r in results:
        if "failed" in r or "unavailable" in r:
            rows.append([str(r["order"]), r["transport"], grid_label(r["n_side"])]
                        + ["-"] * 12 + [(r.get("failed") or r["unavailable"])[:70]])
            continue
        rows.append([str(r["order"]), r["transport"], grid_label(r["n_side"]),
                     f"{r['particles']:,}", fmt(r["pressure_s"], ".2f"),
                     fmt(r["transport_s"], ".2f"), fmt(r["output_s"], ".2f"),
                     fmt(r["setup_s"], ".2f"), fmt(r["total_s"], ".2f"), fmt(r["cpu_s"], ".2f"),
                     str(r["steps"]), str(r["pressure_solves"]), fmt(r["breakthrough_pvi"], ".4f"),
                     fmt(r["water_cut"], ".4f"), fmt(r["recovery"], ".4f"),
                     fmt(r["max_balance"], ".1e")])
    return markdown(headers, rows)


def comparison_table(results):
    """local-implicit against explicit at the same resolution and order."""
    by_key = {(r["transport"], r["order"], r["n_side"]): r for r in ok_runs(results)}
    headers = ["order", "grid", "LI total s", "EX total s", "speed-up EX/LI", "LI steps",
               "EX steps", "LI p solves", "EX p solves", "BT LI-EX", "WC LI-EX", "RF LI-EX"]
    rows = []
    for order, side in sorted({(r["order"], r["n_side"]) for r in results}):
        li = by_key.get(("local-implicit", order, side))
        ex = by_key.get(("explicit", order, side))
        if li is None or ex is None:
            continue
        dbt = None if li["breakthrough_pvi"] is None or ex["breakthrough_pvi"] is None else \
            li["breakthrough_pvi"] - ex["breakthrough_pvi"]
        rows.append([str(order), grid_label(side), fmt(li["total_s"], ".2f"),
                     fmt(ex["total_s"], ".2f"), fmt(ex["total_s"] / li["total_s"], ".2f"),
                     str(li["steps"]), str(ex["steps"]), str(li["pressure_solves"]),
                     str(ex["pressure_solves"]), fmt(dbt, ".4f", True),
                     fmt(li["water_cut"] - ex["water_cut"], ".4f", True),
                     fmt(li["recovery"] - ex["recovery"], ".4f", True)])
    return markdown(headers, rows) if rows else None


def darts_table(darts_results):
    headers = ["grid", "dt_max day", "cells", "total s", "init s", "cpu s", "steps", "wasted",
               "newton its", "linear its", "BT PVI", "BT step", "BT reports", "WC@1", "RF@1"]
    rows = []
    for d in darts_results:
        if "failed" in d:
            rows.append([grid_label(d["n_side"])] + ["-"] * 13 + [d["failed"][:70]])
            continue
        rows.append([grid_label(d["n_side"]), fmt(d.get("dt_max_day"), "g"), f"{d['cells']:,}",
                     fmt(d["total_s"], ".2f"),
                     fmt(d["init_s"], ".2f"), fmt(d["cpu_s"], ".2f"), str(d["steps"]),
                     str(d["wasted_steps"]), str(d["newton"]), str(d["linear"]),
                     fmt(d["breakthrough_pvi"], ".4f"),
                     fmt(d.get("step_pvi_at_breakthrough"), ".4f"),
                     fmt(d.get("breakthrough_pvi_reports"), ".4f"), fmt(d["water_cut"], ".4f"),
                     fmt(d["recovery"], ".4f")])
    return markdown(headers, rows)


def ratio_table(results, darts_results):
    """Per resolution: the open-DARTS time and, per resim configuration, its time, the ratio
    resim / open-DARTS and the differences resim - open-DARTS at the same resolution."""
    peers = {d["n_side"]: d for d in same_steps(darts_results)}
    configurations = list(dict.fromkeys((r["order"], r["transport"]) for r in results))
    by_key = {(r["order"], r["transport"], r["n_side"]): r for r in results}
    headers = ["grid", "open-DARTS s"]
    for order, transport in configurations:
        label = f"order {order} {TRANSPORT_LABELS[transport]}"
        headers += [f"{label} s", f"{label}/DARTS", f"{label}/DARTS cpu", f"{label} dBT",
                    f"{label} dWC", f"{label} dRF"]
    rows = []
    for side in sorted({r["n_side"] for r in results}):
        d = peers.get(side)
        row = [grid_label(side), "-" if d is None else fmt(d["total_s"], ".2f")]
        for order, transport in configurations:
            r = by_key.get((order, transport, side))
            if r is None or "failed" in r or "unavailable" in r:
                row += ["unavailable" if r is not None and "unavailable" in r else "failed"] \
                    + ["-"] * 5
                continue
            row += [fmt(r["total_s"], ".2f"),
                    "-" if d is None else fmt(r["total_s"] / d["total_s"], ".3f"),
                    "-" if d is None else fmt(r["cpu_s"] / d["cpu_s"], ".3f")]
            for key, _ in QUANTITIES:
                row.append("-" if d is None or r[key] is None or d[key] is None
                           else fmt(r[key] - d[key], ".4f", True))
        rows.append(row)
    return markdown(headers, rows)


def work_precision_table(reference, resim_runs, darts_runs):
    """Wall time and the errors against the ``reference`` run, every solver and resolution."""
    headers = ["solver", "grid", "wall s", "BT PVI", "WC@1", "RF@1", "|BT err|", "|WC@1 err|",
               "|RF@1 err|"]
    rows = []
    for label, runs in (("open-DARTS", darts_runs),) + tuple(resim_runs.items()):
        for r in runs:
            is_reference = r is reference
            rows.append([label, grid_label(r["n_side"]), fmt(r["total_s"], ".2f"),
                         fmt(r["breakthrough_pvi"], ".4f"), fmt(r["water_cut"], ".4f"),
                         fmt(r["recovery"], ".4f")]
                        + ["reference" if is_reference else fmt(r[f"{key}_error"], ".1e")
                           for key, _ in QUANTITIES])
    return markdown(headers, rows)


def equal_error_verdict(entry):
    """PASS when the ratio (or an upper bound of it) is within the target, else FAIL and why."""
    if entry["ratio"] is None:
        return "FAIL (no resim run that accurate)"
    if entry["ratio"] <= EQUAL_ERROR_TARGET:
        return "PASS"
    return "FAIL (upper bound only)" if entry["bound"] == "<=" else "FAIL"


def equal_error_table(rows_by_configuration):
    headers = ["resim", "quantity", "at the error of open-DARTS", "error", "resim s",
               "open-DARTS s", "resim/DARTS", f"<= {EQUAL_ERROR_TARGET:g}"]
    rows = []
    for label, entries in rows_by_configuration.items():
        for e in entries:
            prefix = "<= " if e["bound"] == "<=" else ""
            rows.append([label, e["quantity"], grid_label(e["peer_side"]), fmt(e["error"], ".1e"),
                         "-" if e["resim_s"] is None else prefix + fmt(e["resim_s"], ".2f"),
                         fmt(e["peer_s"], ".2f"),
                         "-" if e["ratio"] is None else prefix + fmt(e["ratio"], ".3f"),
                         equal_error_verdict(e)])
    return markdown(headers, rows)


def target_lines(results, darts_results, equal_error):
    """PASS/FAIL of the issue's three targets, per resim configuration."""
    peer = next((d for d in same_steps(darts_results) if d["n_side"] == TARGET_SIDE), None)
    lines = []
    for r in results:
        if r["n_side"] != TARGET_SIDE:
            continue
        label = f"{configuration_label(r)} {grid_label(TARGET_SIDE)}"
        if "failed" in r or "unavailable" in r:
            lines.append(f"  {label}: not measured ({(r.get('failed') or r['unavailable'])[:80]})")
            continue
        if peer is None:
            lines.append(f"  {label}: speed >= {SPEED_TARGET:g}x open-DARTS: not measured "
                         "(no open-DARTS run at this size)")
        else:
            ratio = r["total_s"] / peer["total_s"]
            starved = [name for name, run in (("resim", r), ("open-DARTS", peer))
                       if run["cpu_s"] < STARVED_CPU_FRACTION * run["total_s"]]
            note = f"; {' and '.join(starved)} got less than {STARVED_CPU_FRACTION:.0%} of a " \
                "core (other load): read the CPU ratio" if starved else ""
            lines.append(f"  {label}: {r['total_s']:.2f} s vs open-DARTS {peer['total_s']:.2f} s, "
                         f"resim/DARTS {ratio:.3f} (speed-up {1 / ratio:.2f}x; CPU time "
                         f"{r['cpu_s'] / peer['cpu_s']:.3f}{note}) -> "
                         f">= {SPEED_TARGET:g}x faster: {pass_fail(ratio <= 1 / SPEED_TARGET)}")
        against, source = (PEER, "the stored open-DARTS 2.0 figures") if peer is None else \
            (peer, f"open-DARTS {grid_label(TARGET_SIDE)} in this run")
        parts, passed = [], True
        for key, name in QUANTITIES:
            value = r[key]
            ok = value is not None and abs(value - against[key]) <= ACCURACY_TOLERANCE
            passed &= ok
            difference = None if value is None else value - against[key]
            parts.append(f"{name} {fmt(difference, '.4f', True)}")
        lines.append(f"  {label}: resim - {source}: {', '.join(parts)} -> all within "
                     f"{ACCURACY_TOLERANCE:g}: {pass_fail(passed)}")
    for label, entries in equal_error.items():
        if not entries:
            lines.append(f"  {label}: equal-error time ratio: not measured")
            continue
        verdicts = [equal_error_verdict(e) for e in entries]
        passed = sum(v == "PASS" for v in verdicts)
        ratios = [e["ratio"] for e in entries if e["ratio"] is not None]
        worst = f", largest resim/DARTS {max(ratios):.3f}" if ratios else ""
        lines.append(f"  {label}: at equal error (BT, WC@1, RF@1 at the error of every "
                     f"open-DARTS run): {passed} of {len(entries)} within "
                     f"{EQUAL_ERROR_TARGET:g}{worst} -> {pass_fail(passed == len(entries))}")
    return lines


def scaling_table(results):
    """Cost per particle and step of the short runs, and the growth exponents in N."""
    import numpy as np

    headers = ["transport", "grid", "particles", "end PVI", "p solves", "steps", "setup s",
               "pressure s", "transport s", "output s", "total s", "peak MB",
               "µs/(particle·p solve)", "µs/(particle·step)", "(p+t) s/step", "total s/step",
               "(p+t)/step/(N ln N) rel.", "total/step/(N ln N) rel."]
    good = [r for r in results if "failed" not in r]
    first = {}
    for r in good:
        steps = max(r["steps"], 1)
        r["stepping_per_step_s"] = (r["pressure_s"] + r["transport_s"]) / steps
        r["total_per_step_s"] = r["total_s"] / steps
        r["pressure_per_solve_s"] = r["pressure_s"] / max(r["pressure_solves"], 1)
        r["transport_per_step_s"] = r["transport_s"] / steps
        r["pressure_us"] = 1e6 * r["pressure_per_solve_s"] / r["particles"]
        r["transport_us"] = 1e6 * r["transport_per_step_s"] / r["particles"]
        nlogn = r["particles"] * math.log(r["particles"])
        base = first.setdefault(r["transport"], (r["stepping_per_step_s"] / nlogn,
                                                 r["total_per_step_s"] / nlogn))
        r["stepping_nlogn_rel"] = r["stepping_per_step_s"] / nlogn / base[0]
        r["total_nlogn_rel"] = r["total_per_step_s"] / nlogn / base[1]
    rows = []
    for r in results:
        if "failed" in r:
            rows.append([r["transport"], f"{r['spacing_m']:g} m"] + ["-"] * 15 + [r["failed"][:60]])
            continue
        rows.append([r["transport"], grid_label(r["n_side"]), f"{r['particles']:,}",
                     fmt(r["end_pvi"], ".2e"),
                     str(r["pressure_solves"]), str(r["steps"]), fmt(r["setup_s"], ".2f"),
                     fmt(r["pressure_s"], ".2f"), fmt(r["transport_s"], ".3f"),
                     fmt(r["output_s"], ".2f"), fmt(r["total_s"], ".2f"), fmt(r["peak_mb"], ".0f"),
                     fmt(r["pressure_us"], ".2f"), fmt(r["transport_us"], ".3f"),
                     fmt(r["stepping_per_step_s"], ".3f"), fmt(r["total_per_step_s"], ".3f"),
                     fmt(r["stepping_nlogn_rel"], ".2f"), fmt(r["total_nlogn_rel"], ".2f")])
    lines = [markdown(headers, rows), ""]
    for transport in dict.fromkeys(r["transport"] for r in good):
        subset = [r for r in good if r["transport"] == transport]
        if len(subset) < 2:
            continue
        n = np.array([r["particles"] for r in subset], float)
        fits = []
        for label, key in (("(pressure + transport) per step", "stepping_per_step_s"),
                           ("total per step", "total_per_step_s"),
                           ("one pressure solve", "pressure_per_solve_s"),
                           ("one transport step", "transport_per_step_s"),
                           ("setup", "setup_s")):
            values = np.array([r[key] for r in subset])
            if np.all(values > 0):
                fits.append((label, float(np.polyfit(np.log(n), np.log(values), 1)[0])))
        nlogn = float(np.polyfit(np.log(n), np.log(n * np.log(n)), 1)[0])
        lines.append(f"{transport}: fitted exponent a of cost ~ N^a over "
                     f"{int(n[0]):,}..{int(n[-1]):,} particles: "
                     + ", ".join(f"{label} {value:.3f}" for label, value in fits) + ".")
        lines.append(f"  reference: N log N over the same sizes fits a = {nlogn:.3f} "
                     f"(1 + 1/ln N = {1 + 1 / math.log(n[-1]):.3f}..{1 + 1 / math.log(n[0]):.3f}); "
                     "a <= that is 'no faster than N log N'.")
    return "\n".join(lines)


def write_csv(path, rows):
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)


def parse_list(kind):
    def parse(text):
        return [kind(v) for v in text.replace(",", " ").split()]
    return parse


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sides", type=parse_list(int), default=None,
                        help="particles (and open-DARTS cells) per side, comma separated "
                        "(default 30,60,120: spacing 20, 10, 5 m on the 600 m case)")
    parser.add_argument("--spacings", type=parse_list(float), default=None,
                        help="particle spacings [m] instead of --sides")
    parser.add_argument("--orders", type=parse_list(int), default=list(ORDERS),
                        help="resim transport orders (numerics.transport_order), default 1,2; "
                        "a resim without that key runs order 1 only")
    parser.add_argument("--quick", action="store_true",
                        help=f"smoke run: sides {','.join(map(str, QUICK_SIDES))}, reports every "
                        f"{QUICK_REPORT_EVERY_PVI:g} PVI, reference = the finest open-DARTS run")
    parser.add_argument("--transport", choices=("both", *TRANSPORTS), default="local-implicit",
                        help="transport step(s) to run (default local-implicit; both = "
                        "local-implicit and explicit side by side)")
    parser.add_argument("--reference-side", type=int, default=None,
                        help=f"cells per side of the open-DARTS run the work-precision errors "
                        f"are taken against (default {REFERENCE_SIDE}; --quick: the finest "
                        "side; 0: the finest open-DARTS run made)")
    parser.add_argument("--output", default=None, help="also write every run to this CSV file")
    parser.add_argument("--scaling", action="store_true",
                        help="also run the cost-per-particle-step scaling section")
    parser.add_argument("--scaling-only", action="store_true",
                        help="run only the scaling section (implies --scaling)")
    parser.add_argument("--scaling-spacings", type=parse_list(float), default=None,
                        help="spacings [m] of the scaling section (default 6,3,1.5,0.6: "
                        "1e4 .. 1e6 particles)")
    parser.add_argument("--scaling-transport", choices=("both", *TRANSPORTS),
                        default="local-implicit", help="transport of the scaling runs "
                        "(default local-implicit)")
    parser.add_argument("--report-every-pvi", type=float, default=None,
                        help=f"report interval of the reference runs (default {REPORT_EVERY_PVI}; "
                        f"--quick: {QUICK_REPORT_EVERY_PVI})")
    parser.add_argument("--mobility-change", type=float, default=None,
                        help="numerics.mobility_change of the resim reference runs (default: "
                        "the case's): the pressure is updated when the total mobility has "
                        "changed by this much")
    parser.add_argument("--darts-python", default=None,
                        help="Python interpreter with open-DARTS installed (default: this one)")
    parser.add_argument("--no-darts", action="store_true", help="do not look for open-DARTS")
    parser.add_argument("--darts-dt-max", type=float, default=DARTS_DT_MAX,
                        help=f"longest open-DARTS time step [day] (default {DARTS_DT_MAX:g}, "
                        "the open-DARTS default)")
    parser.add_argument("--reference-dt-max", type=float, default=None,
                        help="longest time step [day] of the open-DARTS reference run "
                        "(default --darts-dt-max); a different value runs the reference "
                        "separately, so its time-step error does not enter the errors")
    parser.add_argument("--case", default=DEFAULT_CASE, help="scene file (default the "
                        "quarter five-spot)")
    parser.add_argument("--blas-threads", type=int, default=1,
                        help="BLAS/OpenMP/numba threads in the subprocesses (default 1; 0 "
                        "leaves the environment as it is)")
    parser.add_argument("--timeout", type=float, default=None, help="per-subprocess time limit [s]")
    parser.add_argument("--worker", choices=("resim", "scaling", "darts"), help=argparse.SUPPRESS)
    parser.add_argument("--spacing", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--transport-one", help=argparse.SUPPRESS)
    parser.add_argument("--order", type=int, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--end-pvi", type=float, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--scenario", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.report_every_pvi is None:
        args.report_every_pvi = QUICK_REPORT_EVERY_PVI if args.quick else REPORT_EVERY_PVI
    bad = [order for order in args.orders if order not in ORDERS]
    if bad:
        parser.error(f"--orders: {bad} are not transport orders; give 1 and/or 2")
    return args


def transports_of(choice):
    return TRANSPORTS if choice == "both" else (choice,)


def progress(label, result, t0):
    status = result.get("failed") or result.get("unavailable") or \
        f"total {result.get('total_s', float('nan')):.2f} s"
    print(f"#   {label}: {time.perf_counter() - t0:.1f} s wall ({status}); load average now "
          f"{load_average()}", flush=True)


def run_darts_at(args, side, length, scenario, dt_max=None):
    """open-DARTS at ``side`` cells per side with time steps up to ``dt_max`` [day] (default
    ``--darts-dt-max``)."""
    dt_max = args.darts_dt_max if dt_max is None else dt_max
    t0 = time.perf_counter()
    result = {"n_side": side, "spacing_m": length / side,
              **spawn(args, "darts", length / side,
                      extra=("--scenario", scenario, "--darts-dt-max", repr(dt_max)),
                      python=args.darts_python)}
    if "missing" not in result:
        progress(f"open-DARTS {grid_label(side)} (dt_max {dt_max:g} day)", result, t0)
    return result


def reference_runs(args, case, sides, length, orders_available):
    """resim at every (side, order, transport) and open-DARTS at every side, side by side,
    then open-DARTS at the reference side. Returns (resim results, open-DARTS results,
    the reference run or None, why open-DARTS did not run or None)."""
    scenario = None if args.no_darts else json.dumps(scenario_of(case))
    missing = "--no-darts" if args.no_darts else None
    results, darts_results = [], []
    for side in sides:
        spacing = length / side
        for order in args.orders:
            for transport in transports_of(args.transport):
                base = {"n_side": side, "spacing_m": spacing, "transport": transport,
                        "order": order}
                if order != 1 and not orders_available:
                    results.append({**base, "unavailable": "unavailable: this resim has no "
                                    "numerics.transport_order"})
                    continue
                t0 = time.perf_counter()
                result = {**base, **spawn(args, "resim", spacing, transport, order=order)}
                results.append(result)
                progress(f"resim {configuration_label(result)} {grid_label(side)}", result, t0)
        if missing is None:
            result = run_darts_at(args, side, length, scenario)
            if "missing" in result:
                missing = result["missing"]
            else:
                darts_results.append(result)
    reference = None
    if missing is None:
        wanted = args.reference_side if args.reference_side is not None else \
            (max(sides) if args.quick else REFERENCE_SIDE)
        done = ok_runs(darts_results)
        if wanted == 0:
            wanted = max((d["n_side"] for d in done), default=0)
        reference = next((d for d in done if d["n_side"] == wanted), None)
        own_steps = args.reference_dt_max not in (None, args.darts_dt_max)
        if wanted and (own_steps or (reference is None and
                                     all(d["n_side"] != wanted for d in darts_results))):
            # the reference in its own run: a side not run yet, or finer time steps
            run = run_darts_at(args, wanted, length, scenario,
                               args.reference_dt_max if own_steps else None)
            run["reference"] = True
            darts_results.append(run)
            reference = None if "failed" in run else run
    return results, darts_results, reference, missing


def print_reference_sections(args, results, darts_results, reference, missing):
    print()
    print(f"## Quarter five-spot to {END_PVI:g} PVI (resim)\n")
    print(reference_table(results))
    print()
    print(f"BT = breakthrough: the PVI at which the field water cut first exceeds "
          f"{BREAKTHROUGH_CUT:g}; resim's from its per-step well series "
          "(resim.io.well_series.breakthrough: the producer's cut at every transport step, "
          "linear between steps), open-DARTS's likewise from the producer cell's f_w(S_w) "
          "after every converged open-DARTS time step (`BT step` in its table = the PVI "
          "length of the step of the crossing); WC@1, RF@1 = field water cut and recovery "
          "factor at 1 PVI (the last report); max|bal| = worst |water balance| / pore volume "
          "over the reports.")
    jumps = [r["cut_after_breakthrough"] for r in ok_runs(darts_results)
             if r.get("cut_after_breakthrough") is not None]
    if jumps:
        print(f"At open-DARTS's first report above {BREAKTHROUGH_CUT:g} the water cut is "
              f"already {min(jumps):.2f}-{max(jumps):.2f}: the front arrives within one report "
              "interval, so a BT read from the reports (linear between the first report above "
              "the threshold and the one before) sits just after the report before it, up to "
              f"{args.report_every_pvi:g} PVI early: open-DARTS's is its table's `BT reports`, "
              "resim's is in the CSV as breakthrough_pvi_reports.")
    print()
    comparison = comparison_table(results)
    if comparison:
        print("## Local-implicit (LI) against explicit (EX) transport\n")
        print(comparison)
        print()
    if missing is not None:
        print(f"## open-DARTS\n\nopen-DARTS not run ({missing}; interpreter "
              f"{args.darts_python or sys.executable}). Install it in a separate virtualenv "
              "(`pip install open-darts==2.0.0`) and pass `--darts-python`.\n")
    else:
        print("## open-DARTS on this machine, same scenario\n")
        version = next((d.get("version") for d in darts_results if "version" in d), "?")
        print(f"open-DARTS {version}: structured grid, TPFA, fully implicit dead-oil physics, "
              f"OBL steps {DARTS_OBL_P_STEP:g} bar / {DARTS_OBL_Z_STEP:g}, dt_first "
              f"{DARTS_DT_FIRST:g} day, dt_max {args.darts_dt_max:g} day (the reference "
              f"{args.reference_dt_max or args.darts_dt_max:g} day), phase compressibility "
              f"{DARTS_COMPRESSIBILITY:g} 1/bar, wells in the corner cells, run to each report "
              f"({args.report_every_pvi:g} PVI) and sampled there like resim, the producer's "
              "cut also after every converged time step (for BT); total = model "
              "build + init + run.\n")
        print(darts_table(darts_results))
        print()
    print("## Time resim / open-DARTS, per resolution and transport order\n")
    print(ratio_table(results, darts_results))
    print()
    print("`s` = total wall seconds of the run (resim: `resim.run`, set-up, stepping and output; "
          "open-DARTS: model build, init and run), from back-to-back subprocesses of this "
          "invocation; `/DARTS` = resim / open-DARTS (below 1: resim faster), `/DARTS cpu` "
          "the same for the CPU times (what to read when other load starved one run); dBT, "
          "dWC, dRF = resim - open-DARTS at the same resolution.\n")

    equal_error = {}
    reference_label = "no reference" if reference is None else \
        f"open-DARTS {grid_label(reference['n_side'])} (dt_max {reference['dt_max_day']:g} day)"
    print(f"## Work-precision against {reference_label}\n")
    if reference is None:
        print("Needs an open-DARTS reference run "
              + (f"({missing})." if missing else "(it failed)."))
        print()
    else:
        darts_ok = errors_against(ok_runs(darts_results), reference)
        by_configuration = {}
        for r in ok_runs(results):
            by_configuration.setdefault(f"resim {configuration_label(r)}", []).append(r)
        for runs in by_configuration.values():
            errors_against(runs, reference)
        print(work_precision_table(reference, by_configuration, sorted(
            darts_ok, key=lambda d: d["n_side"])))
        print()
        print(f"Errors = |value - open-DARTS {grid_label(reference['n_side'])}| of the same "
              "quantity (BT read as above, both at their own time-step resolution); wall s as "
              "in the ratio table.\n")
        peers = [d for d in darts_ok if d is not reference and (
            d["n_side"] < reference["n_side"] or d["dt_max_day"] > reference["dt_max_day"])]
        for label, runs in by_configuration.items():
            equal_error[label] = equal_error_rows(runs, peers)
        print("### Equal-error time ratio\n")
        print(equal_error_table(equal_error))
        print()
        print("At the error of each open-DARTS run (the reference excluded), `resim s` is the "
              "wall time resim needs for that error: its work-precision curve (the runs more "
              "accurate than every faster one) interpolated linearly in log(time) against "
              "log(error); `<=` when even resim's fastest run is more accurate (its time is "
              "then an upper bound); `-` when no resim run is that accurate (no extrapolation). "
              "`open-DARTS s` is read from open-DARTS' own curve the same way (a run less "
              "accurate than a faster one gets the faster one's time). "
              f"Errors below {ERROR_FLOOR:g} count as {ERROR_FLOOR:g}. The errors are "
              "differences to open-DARTS, so a limit resim converges to that differs from "
              "open-DARTS' (e.g. RF@1: incompressible volumes against slightly compressible "
              "masses) is never reached however fine the cloud.\n")
    print("## Targets\n")
    print(f"  (a) {grid_label(TARGET_SIDE)} to {END_PVI:g} PVI at least {SPEED_TARGET:g}x faster "
          f"than open-DARTS in the same run; (b) BT, WC@1 and RF@1 there within "
          f"{ACCURACY_TOLERANCE:g} of open-DARTS {grid_label(TARGET_SIDE)}; (c) at equal error "
          f"against the finest open-DARTS run, resim's wall time at most {EQUAL_ERROR_TARGET:g} "
          "of open-DARTS'.")
    lines = target_lines(results, darts_results, equal_error)
    print("\n".join(lines) if lines else f"  not measured ({grid_label(TARGET_SIDE)} not run)")
    print()


def scaling_runs(args):
    scaling = []
    print(f"# scaling runs: end_pvi = {SCALING_PVI_PER_M2:g} * spacing^2, "
          f"{SCALING_REPORTS} reports, well radius "
          f"{SCALING_WELL_RADIUS:g} m, the case's transport order")
    for spacing in args.scaling_spacings or SCALING_SPACINGS:
        for transport in transports_of(args.scaling_transport):
            t0 = time.perf_counter()
            result = {"spacing_m": spacing, "transport": transport}
            result.update(spawn(args, "scaling", spacing, transport))
            scaling.append(result)
            progress(f"{spacing:g} m {transport}", result, t0)
    print()
    print("## Cost per particle-step, 1e4 to 1e6 particles (short runs)\n")
    print(scaling_table(scaling))
    print()
    return scaling


def main(argv=None):
    args = parse_args(argv)
    if args.worker == "darts":
        worker_darts(args)
        return 0
    from resim import numba_cache

    numba_cache.configure()   # this script owns its process: key numba's cache by resim's sources
    if args.worker:
        worker_resim(args)
        return 0

    import resim

    args.scaling = args.scaling or args.scaling_only
    case = resim.load_case(args.case)
    length = float(case.model.geometry.lengths[0])
    if args.spacings:
        sides = [round(length / spacing) for spacing in args.spacings]
    else:
        sides = args.sides or list(QUICK_SIDES if args.quick else FULL_SIDES)
    orders_available = has_transport_order(case)
    description = f" ({case.description})" if getattr(case, "description", "") else ""
    print(f"# resim {resim.__version__} IMPES reference: {os.path.relpath(args.case)}{description}")
    print(f"# machine: {os.cpu_count()} logical CPUs, load average {load_average()} at start; "
          f"BLAS/OpenMP/numba threads in the workers: "
          f"{args.blas_threads if args.blas_threads > 0 else 'inherited'}")
    change, source = (case.numerics.mobility_change, "the case's numerics.mobility_change") \
        if args.mobility_change is None else (args.mobility_change, "--mobility-change")
    print(f"# pressure updates when the total mobility has changed by {change:g} ({source})")
    print(f"# transport orders: {', '.join(map(str, args.orders))} requested; "
          + ("numerics.transport_order available" if orders_available else
             "this resim has no numerics.transport_order: order 1 only, order 2 unavailable"))
    start = time.perf_counter()
    warm_up(args.case, "local-implicit")
    print(f"# warm-up in the driver (numba compile or cache load): "
          f"{time.perf_counter() - start:.1f} s; every configuration then runs in a fresh "
          "subprocess that repeats a 10x10 warm-up first. Warm-up is NOT counted.")
    print(flush=True)
    rows = []
    if not args.scaling_only:
        print(f"# reference runs to {END_PVI:g} PVI, reports every {args.report_every_pvi:g} PVI "
              "(reports force no pressure update); per side resim, then open-DARTS")
        results, darts_results, reference, missing = reference_runs(args, case, sides, length,
                                                                    orders_available)
        print_reference_sections(args, results, darts_results, reference, missing)
        rows += results + [{"transport": "open-darts", **d} for d in darts_results]
    if args.scaling:
        rows += [{"section": "scaling", **r} for r in scaling_runs(args)]
    print(f"# load average at the end: {load_average()}")
    if args.output:
        write_csv(args.output, rows)
        print(f"# results written to {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
