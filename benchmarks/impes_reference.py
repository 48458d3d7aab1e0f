#!/usr/bin/env python
"""IMPES reference benchmark: the quarter five-spot at several resolutions, against open-DARTS.

Scenario: cases/quarter_five_spot.toml (600 m x 600 m x 10 m, 300 mD, porosity 0.2,
water 1 cP, oil 5 cP, Corey 2/2, swc = sor = 0.1, water injector 200 m3/day at
(0, 0), producer at 150 bar BHP at (600, 600), to 1.0 PVI), reported every
0.01 PVI so the breakthrough time is resolved. Every (resolution, transport)
configuration runs in its own subprocess, after a small warm-up run (numba
compile or cache load, solver imports) that is not counted.

Prints, as Markdown: wall time split pressure / transport / output / total,
transport steps, pressure solves, breakthrough PVI, water cut and recovery at
1 PVI and the worst water balance, the differences to the open-DARTS 2.0 peer
figures with PASS/FAIL against the targets, local-implicit against explicit
transport side by side, open-DARTS run on this machine when it is installed,
and (``--scaling``) the cost per particle-step from 1e4 to 1e6 particles.

Run ``python benchmarks/impes_reference.py --help`` for the options; see
benchmarks/README.md for what the columns mean.
"""

import argparse
import csv
import json
import math
import os
import resource
import subprocess
import sys
import time

from resim import numba_cache

numba_cache.configure()   # this script owns its process: key numba's cache by resim's sources

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_CASE = os.path.join(os.path.dirname(HERE), "cases", "quarter_five_spot.toml")

FULL_SPACINGS = (20.0, 10.0, 5.0)
QUICK_SPACINGS = (20.0, 10.0)
SCALING_SPACINGS = (6.0, 3.0, 1.5, 0.6)
TRANSPORTS = ("local-implicit", "explicit")
REPORT_EVERY_PVI = 0.01
END_PVI = 1.0
BREAKTHROUGH_CUT = 1e-3
WARMUP_SPACING = 60.0          # 10 x 10 particles
WARMUP_END_PVI = 0.05
RESULT_MARKER = "@@RESULT@@ "
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
                    "BLIS_NUM_THREADS", "NUMBA_NUM_THREADS")

# open-DARTS 2.0 peer figures for this scenario (fully implicit, TPFA, structured grid)
PEER = {"breakthrough_pvi": 0.32, "water_cut": 0.866, "recovery": 0.586}
PEER_SECONDS = {60 * 60: 5.5, 120 * 120: 29.4}
ACCURACY_TOLERANCE = 0.03
TIME_TARGET = (120 * 120, 30.0)   # (particles, max total s)

# scaling: PVI simulated per m^2 of spacing^2. The explicit step is set by the
# injector particle, dt ~ phi h^2 H / (q f'_max), so end_pvi ~ h^2 keeps the number of
# transport steps about the same at every size (~60 explicit, ~10 local-implicit).
SCALING_PVI_PER_M2 = 5e-5
SCALING_REPORTS = 3            # reports in the short run -> at least 4 pressure updates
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
    """PVI where the field water cut first exceeds ``threshold``, linear between reports.

    None when it never does.
    """
    for k, value in enumerate(cut):
        if value > threshold:
            if k == 0:
                return float(pvi[0])
            p0, p1, c0, c1 = float(pvi[k - 1]), float(pvi[k]), float(cut[k - 1]), float(value)
            return p0 + (p1 - p0) * (threshold - c0) / (c1 - c0)
    return None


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
    gravity = case.effects.get("gravity")   # densities matter to the peer only with gravity
    wells = [{"name": w.name, "type": w.type, "position": [float(v) for v in w.position],
              "rate": w.rate, "bhp": w.bhp, "bhp_limit": w.bhp_limit, "radius": w.radius,
              "skin": w.skin} for w in case.wells]
    return {
        "lower": [float(v) for v in geometry.lower], "upper": [float(v) for v in geometry.upper],
        "thickness": float(geometry.thickness),
        "permeability": float(permeability[0, 0, 0]), "porosity": float(porosity[0]),
        "water_viscosity": case.fluid.water.viscosity, "oil_viscosity": case.fluid.oil.viscosity,
        "water_density": gravity.water_density if gravity else 1000.0,
        "oil_density": gravity.oil_density if gravity else 800.0,
        "swc": relperm.swc, "sor": relperm.sor, "nw": relperm.nw, "no": relperm.no,
        "krw_max": relperm.krw_max, "kro_max": relperm.kro_max,
        "initial_water_saturation": case.initial.water_saturation,
        "initial_pressure": case.initial.pressure,
        "wells": wells, "end_pvi": case.schedule.end_pvi,
    }


# ----------------------------------------------------------------------------- resim worker

def configure(case, spacing, transport, end_pvi, report_every_pvi, solver=None):
    case.particles.spacing = spacing
    case.numerics.transport = transport
    case.schedule.end, case.schedule.report_every = None, None
    case.schedule.end_pvi = end_pvi
    case.schedule.report_every_pvi = report_every_pvi
    if solver is not None:
        case.numerics.linear_solver = solver
    return case


def warm_up(case_path, transport):
    """Tiny runs (direct and AMG pressure solves) so numba kernels and pyamg are loaded."""
    import resim

    for solver in ("auto", "gmres-amg"):
        case = configure(resim.load_case(case_path), WARMUP_SPACING, transport, WARMUP_END_PVI,
                         WARMUP_END_PVI / 2, solver)
        resim.run(case, return_summary=True)


def run_resim(case_path, spacing, transport, end_pvi, report_every_pvi, well_radius=None):
    import numpy as np

    import resim

    case = configure(resim.load_case(case_path), spacing, transport, end_pvi, report_every_pvi)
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
        "spacing_m": spacing, "transport": transport, "particles": n,
        "n_side": int(round(math.sqrt(n))),
        "pressure_s": summary.pressure_seconds, "transport_s": summary.transport_seconds,
        "output_s": summary.output_seconds, "setup_s": other, "total_s": summary.total_seconds,
        "call_s": wall, "cpu_s": cpu,
        "steps": summary.steps, "pressure_solves": summary.pressure_solves,
        "reports": summary.reports, "retried": summary.failures,
        "end_pvi": float(pvi[-1]),
        "breakthrough_pvi": breakthrough_pvi(pvi, cut),
        "water_cut": value_at(pvi, cut, END_PVI),
        "recovery": value_at(pvi, recovery, END_PVI),
        "max_balance": max(summary.max_balance_relative, float(balance.max())),
        "scheme": dataset.attrs.get("scheme", ""),
    }


def worker_resim(args):
    start = time.perf_counter()
    warm_up(args.case, args.transport_one)
    warm = time.perf_counter() - start
    if args.worker == "scaling":
        end = SCALING_PVI_PER_M2 * args.spacing ** 2 if args.end_pvi is None else args.end_pvi
        result = run_resim(args.case, args.spacing, args.transport_one, end, end / SCALING_REPORTS,
                           well_radius=SCALING_WELL_RADIUS)
    else:
        result = run_resim(args.case, args.spacing, args.transport_one, END_PVI,
                           args.report_every_pvi)
    result["warmup_s"] = warm
    result["peak_mb"] = peak_rss_mb()
    print(RESULT_MARKER + json.dumps(result), flush=True)


# ----------------------------------------------------------------------------- open-DARTS worker

DARTS_DT_FIRST = 0.01      # [day]
DARTS_DT_MAX = 10.0        # [day] (the open-DARTS default)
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
    result = run_darts(scenario, args.spacing, args.report_every_pvi, END_PVI)
    result["peak_mb"] = peak_rss_mb()
    try:
        from importlib.metadata import version

        result["version"] = version("open-darts")
    except Exception:  # noqa: BLE001 - the version is informative only
        result["version"] = "?"
    print(RESULT_MARKER + json.dumps(result), flush=True)


def run_darts(scenario, spacing, report_every_pvi, end_pvi):
    """The scenario in open-DARTS: structured grid, TPFA, fully implicit dead-oil physics.

    Same box, rock, fluids, Corey curves, wells (corner cells) and controls as the resim
    case; both phases slightly compressible (open-DARTS has no incompressible mode).
    Reports every ``report_every_pvi`` (run(days) per report); at each report the producer
    water cut is f_w(S_w) of the producer's cell (what a well produces from its block),
    the recovery is the oil mass that left the reservoir over the initial oil mass and
    the PVI is injection rate x time / pore volume.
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
    nx, ny = (int(round(v / spacing)) for v in lengths)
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

        def set_solver(self):
            self.ts_control.dt_first = DARTS_DT_FIRST
            self.ts_control.dt_max = DARTS_DT_MAX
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

    def saturation_and_oil(x, n):
        p, zw = x[0:2 * n:2], x[1:2 * n:2]
        rho_w = sc["water_density"] * (1 + DARTS_COMPRESSIBILITY * (p - 1.0))
        rho_o = sc["oil_density"] * (1 + DARTS_COMPRESSIBILITY * (p - 1.0))
        vw, vo = zw / rho_w, (1 - zw) / rho_o
        sw = vw / (vw + vo)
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
            reports = int(round(end_pvi / report_every_pvi))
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
    return {"n_side": nx, "cells": nx * ny, "init_s": init_seconds, "total_s": total,
            "cpu_s": cpu, "steps": int(stats.n_timesteps_total),
            "wasted_steps": int(stats.n_timesteps_wasted), "newton": int(stats.n_newton_total),
            "linear": int(stats.n_linear_total),
            "breakthrough_pvi": breakthrough_pvi(pvi, cut),
            "water_cut": value_at(pvi, cut, END_PVI), "recovery": value_at(pvi, recovery, END_PVI),
            "end_pvi": pvi[-1]}


# ----------------------------------------------------------------------------- driver

def spawn(args, kind, spacing, transport=None, extra=(), python=None):
    command = [python or sys.executable, os.path.abspath(__file__), "--worker", kind,
               "--spacing", repr(spacing), "--case", args.case,
               "--report-every-pvi", repr(args.report_every_pvi), *extra]
    if transport:
        command += ["--transport-one", transport]
    environment = dict(os.environ)
    if args.blas_threads > 0:
        environment.update({name: str(args.blas_threads) for name in THREAD_VARIABLES})
    environment["PYTHONPATH"] = HERE + os.pathsep + environment.get("PYTHONPATH", "")
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=args.timeout,
                              env=environment)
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


def grid_label(r):
    return f"{r['n_side']}x{r['n_side']}"


def pass_fail(ok):
    return "PASS" if ok else "FAIL"


def accuracy_checks(r):
    """(PASS/FAIL text, all passed) of one run against the peer figures."""
    parts, passed = [], True
    for key, label in (("breakthrough_pvi", "BT"), ("water_cut", "WC"), ("recovery", "RF")):
        value = r.get(key)
        ok = value is not None and abs(value - PEER[key]) <= ACCURACY_TOLERANCE
        passed &= ok
        parts.append(f"{label} {pass_fail(ok)}")
    return " ".join(parts), passed


def reference_table(results):
    headers = ["transport", "grid", "particles", "pressure s", "transport s", "output s",
               "setup s", "total s", "cpu s", "steps", "p solves", "BT PVI", "WC@1", "RF@1",
               "max|bal|", "dBT", "dWC", "dRF", "vs peer (±0.03)"]
    rows = []
    for r in results:
        if "failed" in r:
            rows.append([r["transport"], f"{r['spacing_m']:g} m", "-"] + ["-"] * 15
                        + [r["failed"][:60]])
            continue
        bt = r["breakthrough_pvi"]
        rows.append([r["transport"], grid_label(r), f"{r['particles']:,}",
                     fmt(r["pressure_s"], ".2f"), fmt(r["transport_s"], ".2f"),
                     fmt(r["output_s"], ".2f"), fmt(r["setup_s"], ".2f"), fmt(r["total_s"], ".2f"),
                     fmt(r["cpu_s"], ".2f"), str(r["steps"]), str(r["pressure_solves"]),
                     fmt(bt, ".3f"), fmt(r["water_cut"], ".3f"), fmt(r["recovery"], ".3f"),
                     fmt(r["max_balance"], ".1e"),
                     fmt(None if bt is None else bt - PEER["breakthrough_pvi"], ".3f", True),
                     fmt(r["water_cut"] - PEER["water_cut"], ".3f", True),
                     fmt(r["recovery"] - PEER["recovery"], ".3f", True),
                     accuracy_checks(r)[0]])
    return markdown(headers, rows)


def comparison_table(results):
    """local-implicit against explicit at the same resolution."""
    by_key = {(r["transport"], r["spacing_m"]): r for r in results if "failed" not in r}
    headers = ["grid", "particles", "LI total s", "EX total s", "speed-up EX/LI",
               "LI steps", "EX steps", "LI p solves", "EX p solves",
               "BT LI-EX", "WC LI-EX", "RF LI-EX"]
    rows = []
    for spacing in sorted({r["spacing_m"] for r in results}, reverse=True):
        li, ex = by_key.get(("local-implicit", spacing)), by_key.get(("explicit", spacing))
        if li is None or ex is None:
            continue
        dbt = None if li["breakthrough_pvi"] is None or ex["breakthrough_pvi"] is None else \
            li["breakthrough_pvi"] - ex["breakthrough_pvi"]
        rows.append([grid_label(li), f"{li['particles']:,}", fmt(li["total_s"], ".2f"),
                     fmt(ex["total_s"], ".2f"), fmt(ex["total_s"] / li["total_s"], ".2f"),
                     str(li["steps"]), str(ex["steps"]), str(li["pressure_solves"]),
                     str(ex["pressure_solves"]), fmt(dbt, ".4f", True),
                     fmt(li["water_cut"] - ex["water_cut"], ".4f", True),
                     fmt(li["recovery"] - ex["recovery"], ".4f", True)])
    return markdown(headers, rows) if rows else None


def target_lines(results):
    lines = []
    particles, limit = TIME_TARGET
    for r in results:
        if "failed" in r:
            continue
        peer = PEER_SECONDS.get(r["particles"])
        text, _ = accuracy_checks(r)
        line = f"  {r['transport']:>14} {grid_label(r):>8}: accuracy {text}"
        if peer is not None:
            line += f"; total {r['total_s']:.2f} s vs peer {peer:g} s (ratio {r['total_s'] / peer:.2f})"
        if r["particles"] == particles:
            line += f"; total <= {limit:g} s: {pass_fail(r['total_s'] <= limit)}"
        lines.append(line)
    return lines


def darts_table(darts_results, resim_results):
    li = {r["spacing_m"]: r for r in resim_results
          if "failed" not in r and r["transport"] == "local-implicit"}
    headers = ["grid", "cells", "DARTS total s", "DARTS cpu s", "resim LI total s",
               "DARTS steps", "newton its", "linear its",
               "BT PVI", "WC@1", "RF@1", "resim(LI)/DARTS time", "BT resim-DARTS",
               "WC resim-DARTS", "RF resim-DARTS"]
    rows = []
    for d in darts_results:
        if "failed" in d:
            rows.append([f"{d['spacing_m']:g} m"] + ["-"] * 13 + [d["failed"][:60]])
            continue
        r = li.get(d["spacing_m"])
        rows.append([f"{d['n_side']}x{d['n_side']}", f"{d['cells']:,}", fmt(d["total_s"], ".2f"),
                     fmt(d["cpu_s"], ".2f"), fmt(None if r is None else r["total_s"], ".2f"),
                     str(d["steps"]), str(d.get("newton", "-")), str(d.get("linear", "-")),
                     fmt(d["breakthrough_pvi"], ".3f"), fmt(d["water_cut"], ".3f"),
                     fmt(d["recovery"], ".3f"),
                     fmt(None if r is None else r["total_s"] / d["total_s"], ".2f"),
                     fmt(None if r is None or r["breakthrough_pvi"] is None
                         or d["breakthrough_pvi"] is None
                         else r["breakthrough_pvi"] - d["breakthrough_pvi"], ".3f", True),
                     fmt(None if r is None else r["water_cut"] - d["water_cut"], ".3f", True),
                     fmt(None if r is None else r["recovery"] - d["recovery"], ".3f", True)])
    return markdown(headers, rows)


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
        rows.append([r["transport"], grid_label(r), f"{r['particles']:,}", fmt(r["end_pvi"], ".2e"),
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


def parse_spacings(text):
    return [float(v) for v in text.replace(",", " ").split()]


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--spacings", type=parse_spacings, default=None,
                        help="particle spacings [m], comma separated (default 20,10,5: "
                        "30^2, 60^2, 120^2 particles)")
    parser.add_argument("--quick", action="store_true", help="spacings 20 and 10 m only")
    parser.add_argument("--transport", choices=("both", *TRANSPORTS), default="both",
                        help="transport step(s) to run (default both, side by side)")
    parser.add_argument("--output", default=None, help="also write every run to this CSV file")
    parser.add_argument("--scaling", action="store_true",
                        help="also run the cost-per-particle-step scaling section")
    parser.add_argument("--scaling-only", action="store_true",
                        help="run only the scaling section (implies --scaling)")
    parser.add_argument("--scaling-spacings", type=parse_spacings, default=None,
                        help="spacings [m] of the scaling section (default 6,3,1.5,0.6: "
                        "1e4 .. 1e6 particles)")
    parser.add_argument("--scaling-transport", choices=("both", *TRANSPORTS),
                        default="local-implicit", help="transport of the scaling runs "
                        "(default local-implicit)")
    parser.add_argument("--report-every-pvi", type=float, default=REPORT_EVERY_PVI,
                        help=f"report interval of the reference runs (default {REPORT_EVERY_PVI})")
    parser.add_argument("--darts-python", default=None,
                        help="Python interpreter with open-DARTS installed (default: this one)")
    parser.add_argument("--no-darts", action="store_true", help="do not look for open-DARTS")
    parser.add_argument("--case", default=DEFAULT_CASE, help="scene file (default the "
                        "quarter five-spot)")
    parser.add_argument("--blas-threads", type=int, default=1,
                        help="BLAS/OpenMP/numba threads in the subprocesses (default 1; 0 "
                        "leaves the environment as it is)")
    parser.add_argument("--timeout", type=float, default=None, help="per-subprocess time limit [s]")
    parser.add_argument("--worker", choices=("resim", "scaling", "darts"), help=argparse.SUPPRESS)
    parser.add_argument("--spacing", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--transport-one", help=argparse.SUPPRESS)
    parser.add_argument("--end-pvi", type=float, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--scenario", default=None, help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def transports_of(choice):
    return TRANSPORTS if choice == "both" else (choice,)


def main(argv=None):
    args = parse_args(argv)
    if args.worker == "darts":
        worker_darts(args)
        return 0
    if args.worker:
        worker_resim(args)
        return 0

    import resim

    args.scaling = args.scaling or args.scaling_only
    spacings = args.spacings or (QUICK_SPACINGS if args.quick else FULL_SPACINGS)
    case = resim.load_case(args.case)
    description = f" ({case.description})" if getattr(case, "description", "") else ""
    print(f"# resim {resim.__version__} IMPES reference: {os.path.relpath(args.case)}{description}")
    print(f"# machine: {os.cpu_count()} logical CPUs, load average {load_average()} at start; "
          f"BLAS/OpenMP/numba threads in the workers: "
          f"{args.blas_threads if args.blas_threads > 0 else 'inherited'}")
    start = time.perf_counter()
    warm_up(args.case, "local-implicit")
    print(f"# warm-up in the driver (numba compile or cache load): "
          f"{time.perf_counter() - start:.1f} s; every configuration then runs in a fresh "
          "subprocess that repeats a 10x10 warm-up first. Warm-up is NOT counted.")
    print(flush=True)
    rows = []

    results = []
    if not args.scaling_only:
        print(f"# reference runs to {END_PVI:g} PVI, reports every {args.report_every_pvi:g} PVI "
              "(the pressure is updated at every report)")
        for spacing in spacings:
            for transport in transports_of(args.transport):
                t0 = time.perf_counter()
                result = {"spacing_m": spacing, "transport": transport}
                result.update(spawn(args, "resim", spacing, transport))
                results.append(result)
                status = result.get("failed", f"total {result.get('total_s', float('nan')):.2f} s")
                print(f"#   {spacing:g} m {transport}: {time.perf_counter() - t0:.1f} s wall "
                      f"({status}); load average now {load_average()}", flush=True)
        print()
        print("## Quarter five-spot to 1 PVI\n")
        print(reference_table(results))
        print()
        print("BT = breakthrough (first field water cut > 1e-3, linear in PVI between reports); "
              "WC@1, RF@1 = field water cut and recovery factor at 1 PVI; max|bal| = worst "
              "|water balance| / pore volume over the reports; dBT, dWC, dRF = resim - peer.")
        print()
        comparison = comparison_table(results)
        if comparison:
            print("## Local-implicit (LI) against explicit (EX) transport\n")
            print(comparison)
            print()
        print("## Against the open-DARTS 2.0 peer figures\n")
        print(f"Peer: breakthrough {PEER['breakthrough_pvi']} PVI, water cut {PEER['water_cut']} "
              f"and recovery {PEER['recovery']} at 1 PVI; wall time 60x60: "
              f"{PEER_SECONDS[3600]} s, 120x120: {PEER_SECONDS[14400]} s.")
        print(f"Targets: 120x120 total <= {TIME_TARGET[1]:g} s; breakthrough, water cut and "
              f"recovery within {ACCURACY_TOLERANCE} of the peer.")
        print("\n".join(target_lines(results)))
        print()
        rows += results

        if not args.no_darts:
            scenario = json.dumps(scenario_of(case))
            darts_results = []
            probe = spawn(args, "darts", spacings[0], extra=("--scenario", scenario),
                          python=args.darts_python)
            if "missing" in probe:
                print(f"## open-DARTS\n\nopen-DARTS not found ({probe['missing']}) in "
                      f"{args.darts_python or sys.executable}; no side-by-side run. Install it "
                      "(`pip install open-darts`, best in a separate virtualenv) and pass "
                      "`--darts-python`.")
            else:
                darts_results.append({"spacing_m": spacings[0], **probe})
                for spacing in spacings[1:]:
                    darts_results.append({"spacing_m": spacing,
                                          **spawn(args, "darts", spacing,
                                                  extra=("--scenario", scenario),
                                                  python=args.darts_python)})
                for d in darts_results:
                    status = d.get("failed", f"total {d.get('total_s', float('nan')):.2f} s")
                    print(f"#   open-DARTS {d['spacing_m']:g} m: {status}")
                print("\n## open-DARTS on this machine, same scenario\n")
                print(f"open-DARTS {probe.get('version', '?')}: structured grid, TPFA, fully "
                      f"implicit dead-oil physics, OBL steps {DARTS_OBL_P_STEP:g} bar / "
                      f"{DARTS_OBL_Z_STEP:g}, dt_first {DARTS_DT_FIRST:g} day, dt_max "
                      f"{DARTS_DT_MAX:g} day, phase compressibility {DARTS_COMPRESSIBILITY:g} 1/bar, "
                      f"wells in the corner cells, run to each report ({args.report_every_pvi:g} "
                      "PVI) and sampled there like resim; total = model build + init + run.\n")
                print(darts_table(darts_results, results))
                rows += [{"transport": "open-darts", **d} for d in darts_results]
            print()

    if args.scaling:
        scaling = []
        print(f"# scaling runs: end_pvi = {SCALING_PVI_PER_M2:g} * spacing^2, "
              f"{SCALING_REPORTS} reports (pressure updated at each), well radius "
              f"{SCALING_WELL_RADIUS:g} m")
        for spacing in args.scaling_spacings or SCALING_SPACINGS:
            for transport in transports_of(args.scaling_transport):
                t0 = time.perf_counter()
                result = {"spacing_m": spacing, "transport": transport}
                result.update(spawn(args, "scaling", spacing, transport))
                scaling.append(result)
                status = result.get("failed", f"total {result.get('total_s', float('nan')):.2f} s")
                print(f"#   {spacing:g} m {transport}: {time.perf_counter() - t0:.1f} s wall "
                      f"({status}); load average now {load_average()}", flush=True)
        print()
        print("## Cost per particle-step, 1e4 to 1e6 particles (short runs)\n")
        print(scaling_table(scaling))
        print()
        rows += [{"section": "scaling", **r} for r in scaling]

    print(f"# load average at the end: {load_average()}")
    if args.output:
        write_csv(args.output, rows)
        print(f"# results written to {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
