#!/usr/bin/env python
"""Scaling benchmark of resim's pressure solve on the anisotropic reference problem.

Problem: unit square, constant K = [[1.5, 0.5], [0.5, 1.5]], exact solution
u = 16 x (1 - x) y (1 - y), source g = -div(K grad u) (analytic), u = 0 on the
boundary (Dirichlet at every boundary particle). Vertex lattices of n x n
particles, spacing 1 / (n - 1).

Every size runs in a fresh subprocess (one for resim, one for the TPFA
yardstick) so that the peak resident set size (ru_maxrss) is per size. Each
subprocess first solves a tiny problem to load/compile the numba kernels and to
import the linear-solver back ends; that warm-up is not counted in any timing.

from resim import numba_cache

numba_cache.configure()   # this script owns its process: key numba's cache by resim's sources

Run ``python benchmarks/pressure_scaling.py --help`` for the options; see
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

import numpy as np

FULL_SIZES = (101, 201, 321, 513, 725, 1001)
QUICK_SIZES = (101, 201, 321)
WARMUP_SIZE = 21
TENSOR = np.array([[1.5, 0.5], [0.5, 1.5]])
RESULT_MARKER = "@@RESULT@@ "
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
                    "BLIS_NUM_THREADS")

PEER = """\
Peer reference (grid-based MPFA-O, PorePy 1.12, scipy direct solve, this machine):
  512^2 cells:  8.9 s discretise + 3.9 s solve = 12.8 s, rel. L2 error 6.5e-6
  1024^2 cells: 44 s discretise + 41 s solve = 85 s, rel. L2 error 1.6e-6, ~5.8 GB
Targets for resim (default scheme):
  513^2 particles:    rel. L2 error <= 6.5e-6 and total <= 4 s
  ~1e6 particles:     total <= 30 s and peak memory <= 4 GB
  growth exponent of total time in N: <= 1.15"""

TARGETS = (  # (label, particle range, max error or None, max total s, max peak MB or None)
    ("513^2", (513**2, 513**2), 6.5e-6, 4.0, None),
    ("~1e6", (900_000, 1_100_000), None, 30.0, 4000.0),
)
EXPONENT_TARGET = 1.15


# ----------------------------------------------------------------------------- problem

def exact(points):
    x, y = points[:, 0], points[:, 1]
    return 16.0 * x * (1 - x) * y * (1 - y)


def source(points, tensor=TENSOR):
    """g = -div(K grad u) = -(K00 u_xx + 2 K01 u_xy + K11 u_yy) for constant symmetric K."""
    x, y = points[:, 0], points[:, 1]
    u_xx = -32.0 * y * (1 - y)
    u_yy = -32.0 * x * (1 - x)
    u_xy = 16.0 * (1 - 2 * x) * (1 - 2 * y)
    return -(tensor[0, 0] * u_xx + 2 * tensor[0, 1] * u_xy + tensor[1, 1] * u_yy)


def relative_error(numerical, reference, weights):
    """||u - u_h||_V / ||u||_V with weights V."""
    return float(np.sqrt(weights @ (numerical - reference) ** 2 / (weights @ reference ** 2)))


def peak_rss_mb():
    """Peak resident set size of this process [MB] (Linux reports ru_maxrss in KiB)."""
    kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kib / 1024.0 if sys.platform != "darwin" else kib / 2**20


def current_rss_mb():
    try:
        with open("/proc/self/statm") as handle:
            return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:
        return float("nan")


# ----------------------------------------------------------------------------- resim run

def run_resim(n, scheme, solver, smoothing):
    """One resim solve on the n x n lattice; returns a dict of measurements."""
    import resim

    kwargs = {} if smoothing is None else {"smoothing_ratio": smoothing}
    spacing = 1.0 / (n - 1)
    cpu_start = time.process_time()
    start = time.perf_counter()
    cloud = resim.lattice([0.0, 0.0], [1.0, 1.0], spacing, **kwargs)
    cloud_seconds = time.perf_counter() - start
    points = cloud.points
    g = source(points)
    mask = cloud.boundary_mask
    start = time.perf_counter()
    pressure, info = resim.solve_pressure(cloud, TENSOR, dirichlet=(mask, np.zeros(int(mask.sum()))),
                                          source=g, scheme=scheme, solver=solver, return_info=True)
    call_seconds = time.perf_counter() - start
    cpu_seconds = time.process_time() - cpu_start
    linear = info.linear
    return {
        "n_side": n,
        "particles": cloud.n_particles,
        "unknowns": int((~mask).sum()),
        "pairs": cloud.n_pairs,
        "nnz": int(info.nnz),
        "scheme": info.scheme,
        "cloud_s": cloud_seconds,
        "setup_s": info.setup_seconds,
        "assembly_s": info.assembly_seconds,
        "precond_s": linear.setup_seconds,
        "iterate_s": linear.solve_seconds,
        "solve_s": info.solve_seconds,
        "total_s": cloud_seconds + call_seconds,
        "cpu_s": cpu_seconds,
        "method": linear.method,
        "iterations": int(linear.iterations),
        "residual": float(linear.residual),
        "error": relative_error(pressure, exact(points), cloud.volumes),
        "pairs_per_s": cloud.n_pairs / info.assembly_seconds if info.assembly_seconds > 0 else float("nan"),
    }


# ----------------------------------------------------------------------------- TPFA run

def tpfa_system(n, tensor=TENSOR):
    """5-point TPFA / finite-difference system with diag(K) on the n x n vertex lattice.

    Unknowns are the (n-2)^2 interior nodes, numbered i * m + j with i the x index
    (the lattice's ordering); u = 0 on the boundary, so nothing is moved to the rhs.
    Returns (matrix CSR, rhs, interior points, weights).
    """
    import scipy.sparse as sp

    h = 1.0 / (n - 1)
    m = n - 2
    axis = h * np.arange(1, n - 1)
    x, y = np.meshgrid(axis, axis, indexing="ij")
    points = np.column_stack([x.ravel(), y.ravel()])
    second = sp.diags([-np.ones(m - 1), 2.0 * np.ones(m), -np.ones(m - 1)], [-1, 0, 1],
                      shape=(m, m), format="csr")
    eye = sp.identity(m, format="csr")
    matrix = (tensor[0, 0] * sp.kron(second, eye, format="csr")
              + tensor[1, 1] * sp.kron(eye, second, format="csr")) / h**2
    return matrix.tocsr(), source(points, tensor), points, np.full(m * m, h * h)


def run_tpfa(n, solver):
    from resim.pressure.linear_solvers import solve_linear

    cpu_start = time.process_time()
    start = time.perf_counter()
    matrix, rhs, points, weights = tpfa_system(n)
    build_seconds = time.perf_counter() - start
    x, linear = solve_linear(matrix, rhs, solver)
    total = time.perf_counter() - start
    cpu_seconds = time.process_time() - cpu_start
    # boundary nodes carry u = u_h = 0 exactly, so the interior sums give the V-weighted norm
    return {
        "n_side": n,
        "tpfa_unknowns": matrix.shape[0],
        "tpfa_nnz": int(matrix.nnz),
        "tpfa_build_s": build_seconds,
        "tpfa_precond_s": linear.setup_seconds,
        "tpfa_iterate_s": linear.solve_seconds,
        "tpfa_total_s": total,
        "tpfa_cpu_s": cpu_seconds,
        "tpfa_method": linear.method,
        "tpfa_iterations": int(linear.iterations),
        "tpfa_error": relative_error(x, exact(points), weights),
    }


# ----------------------------------------------------------------------------- warm-up

def warm_up(scheme, solver, smoothing):
    """Compile / load the numba kernels and import the solver back ends on a tiny problem."""
    run_resim(WARMUP_SIZE, scheme, solver, smoothing)
    run_tpfa(WARMUP_SIZE, solver)
    if solver == "auto":  # large sizes switch to the AMG path: import pyamg now
        run_resim(WARMUP_SIZE, scheme, "gmres-amg", smoothing)
        run_tpfa(WARMUP_SIZE, "gmres-amg")


def worker(args):
    """Subprocess entry: warm up, run one size, print the result as JSON."""
    start = time.perf_counter()
    warm_up(args.scheme, args.solver, args.smoothing)
    warm = time.perf_counter() - start
    baseline = current_rss_mb()
    if args.worker == "resim":
        result = run_resim(args.n, args.scheme, args.solver, args.smoothing)
    else:
        result = run_tpfa(args.n, args.solver)
    prefix = "" if args.worker == "resim" else "tpfa_"
    result[prefix + "peak_mb"] = peak_rss_mb()
    result[prefix + "baseline_mb"] = baseline
    result[prefix + "warmup_s"] = warm
    print(RESULT_MARKER + json.dumps(result), flush=True)


def spawn(kind, n, args):
    command = [sys.executable, os.path.abspath(__file__), "--worker", kind, "--n", str(n),
               "--scheme", args.scheme, "--solver", args.solver]
    if args.smoothing is not None:
        command += ["--smoothing", repr(args.smoothing)]
    environment = dict(os.environ)
    if args.blas_threads > 0:
        environment.update({name: str(args.blas_threads) for name in THREAD_VARIABLES})
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=args.timeout,
                              env=environment)
    except subprocess.TimeoutExpired:
        return {"failed": f"{kind} timed out after {args.timeout} s"}
    for line in done.stdout.splitlines():
        if line.startswith(RESULT_MARKER):
            return json.loads(line[len(RESULT_MARKER):])
    tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
    return {"failed": f"{kind} exited with code {done.returncode}: {' | '.join(tail)}"}


def best_of(repeat, key, run):
    """The run with the smallest ``key`` among ``repeat`` fresh runs (a failure if all fail)."""
    runs = [run() for _ in range(max(repeat, 1))]
    good = [r for r in runs if key in r]
    if not good:
        return runs[-1]
    best = min(good, key=lambda r: r[key])
    best[key.replace("total_s", "repeats")] = len(good)
    return best


# ----------------------------------------------------------------------------- reporting

def fmt(value, spec):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, spec)


def markdown(headers, rows):
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h)
              for i, h in enumerate(headers)]
    lines = ["| " + " | ".join(h.rjust(w) for h, w in zip(headers, widths)) + " |",
             "|" + "|".join("-" * (w + 1) + ":" for w in widths) + "|"]
    lines += ["| " + " | ".join(c.rjust(w) for c, w in zip(r, widths)) + " |" for r in rows]
    return "\n".join(lines)


def resim_table(results):
    headers = ["n", "particles", "nnz", "cloud+nbr s", "setup s", "assembly s", "prec s",
               "iter s", "total s", "cpu s", "solver", "its", "peak MB", "rel L2 err", "pairs/s"]
    rows = []
    for r in results:
        if "failed" in r and "particles" not in r:
            rows.append([f"{r['n_side']}^2", f"{r['n_side']**2:,}"] + ["-"] * 13)
            continue
        rows.append([f"{r['n_side']}^2", f"{r['particles']:,}", f"{r['nnz']:,}",
                     fmt(r["cloud_s"], ".3f"), fmt(r["setup_s"], ".3f"), fmt(r["assembly_s"], ".3f"),
                     fmt(r["precond_s"], ".3f"), fmt(r["iterate_s"], ".3f"), fmt(r["total_s"], ".2f"),
                     fmt(r["cpu_s"], ".2f"), r["method"], str(r["iterations"]), fmt(r["peak_mb"], ".0f"),
                     fmt(r["error"], ".2e"), fmt(r["pairs_per_s"], ".3g")])
    return markdown(headers, rows)


def tpfa_table(results):
    headers = ["n", "TPFA unknowns", "TPFA nnz", "build s", "prec s", "iter s", "TPFA total s",
               "cpu s", "solver", "its", "peak MB", "TPFA rel L2 err", "resim/TPFA"]
    rows = []
    for r in results:
        if "tpfa_total_s" not in r:
            rows.append([f"{r['n_side']}^2"] + ["-"] * 12)
            continue
        ratio = r["total_s"] / r["tpfa_total_s"] if "total_s" in r else None
        rows.append([f"{r['n_side']}^2", f"{r['tpfa_unknowns']:,}", f"{r['tpfa_nnz']:,}",
                     fmt(r["tpfa_build_s"], ".3f"), fmt(r["tpfa_precond_s"], ".3f"),
                     fmt(r["tpfa_iterate_s"], ".3f"), fmt(r["tpfa_total_s"], ".3f"),
                     fmt(r["tpfa_cpu_s"], ".3f"), r["tpfa_method"], str(r["tpfa_iterations"]), fmt(r["tpfa_peak_mb"], ".0f"),
                     fmt(r["tpfa_error"], ".2e"), fmt(ratio, ".1f")])
    return markdown(headers, rows)


def exponent(results, key):
    pairs = [(r["particles"], r[key]) for r in results if key in r and r[key] > 0]
    if len(pairs) < 2:
        return None
    n, t = np.array(pairs, dtype=float).T
    return float(np.polyfit(np.log(n), np.log(t), 1)[0])


def target_checks(results):
    lines = []
    for label, (low, high), max_error, max_total, max_mb in TARGETS:
        r = next((r for r in results if "total_s" in r and low <= r["particles"] <= high), None)
        if r is None:
            continue
        n = r["n_side"]
        checks = []
        if max_error is not None:
            checks.append(f"error {r['error']:.2e} <= {max_error:.1e}: "
                          f"{'PASS' if r['error'] <= max_error else 'FAIL'}")
        checks.append(f"total {r['total_s']:.3f} s <= {max_total:g} s: "
                      f"{'PASS' if r['total_s'] <= max_total else 'FAIL'}")
        if max_mb is not None:
            checks.append(f"peak {r['peak_mb']:.0f} MB <= {max_mb:.0f} MB: "
                          f"{'PASS' if r['peak_mb'] <= max_mb else 'FAIL'}")
        lines.append(f"  {label} ({n}^2 = {n * n:,} particles): " + "; ".join(checks))
    return lines


def _load():
    try:
        return "/".join(f"{value:.2f}" for value in os.getloadavg())
    except OSError:
        return "n/a"


def write_csv(path, results):
    keys = []
    for r in results:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=keys)
        writer.writeheader()
        writer.writerows(results)


# ----------------------------------------------------------------------------- main

def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=lambda s: [int(v) for v in s.replace(",", " ").split()],
                        default=None, help="particles per side, comma separated "
                        f"(default {','.join(map(str, FULL_SIZES))})")
    parser.add_argument("--quick", action="store_true",
                        help=f"sizes {','.join(map(str, QUICK_SIZES))} only")
    parser.add_argument("--scheme", default="default", help="resim scheme (default: 'default')")
    parser.add_argument("--solver", default="auto", help="linear solver for resim and TPFA (default auto)")
    parser.add_argument("--smoothing", type=float, default=None,
                        help="smoothing ratio c = h/dx (default: resim's default)")
    parser.add_argument("--output", default=None, help="also write the results to this CSV file")
    parser.add_argument("--repeat", type=int, default=1,
                        help="run every size this many times (fresh subprocesses) and keep the "
                        "fastest (default 1)")
    parser.add_argument("--no-tpfa", action="store_true", help="skip the TPFA yardstick")
    parser.add_argument("--blas-threads", type=int, default=1,
                        help="BLAS/OpenMP threads in the measuring subprocesses (default 1; "
                        "0 leaves the environment as it is)")
    parser.add_argument("--timeout", type=float, default=None, help="per-subprocess time limit [s]")
    parser.add_argument("--worker", choices=("resim", "tpfa"), help=argparse.SUPPRESS)
    parser.add_argument("--n", type=int, help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    if args.worker:
        worker(args)
        return 0
    from resim.pressure.linear_solvers import check_solver_name
    from resim.meshless.schemes import scheme_class

    check_solver_name(args.solver)
    scheme_name = scheme_class(args.scheme).name
    sizes = args.sizes or (QUICK_SIZES if args.quick else FULL_SIZES)
    if any(n < 3 for n in sizes):
        raise SystemExit("every size must be at least 3 particles per side")

    import resim
    from resim.meshless.generators import DEFAULT_SMOOTHING_RATIO

    smoothing = DEFAULT_SMOOTHING_RATIO if args.smoothing is None else args.smoothing
    print(f"# resim {resim.__version__} pressure scaling: scheme {args.scheme!r} ({scheme_name}), "
          f"solver {args.solver!r}, smoothing ratio c = {smoothing:g}")
    print("# problem: unit square, K = [[1.5, 0.5], [0.5, 1.5]], u = 16x(1-x)y(1-y), u = 0 on the boundary")
    start = time.perf_counter()
    warm_up(args.scheme, args.solver, args.smoothing)  # fills the numba cache for the workers
    print(f"# numba warm-up (compile or cache load) on a {WARMUP_SIZE}^2 problem: "
          f"{time.perf_counter() - start:.1f} s in the driver; every size then runs in a fresh "
          "subprocess that repeats the warm-up before timing. Warm-up is NOT counted.")
    threads = ("inherited from the environment" if args.blas_threads <= 0
               else f"{args.blas_threads} ({', '.join(THREAD_VARIABLES[:2])}, ... set in the workers)")
    print(f"# machine: {os.cpu_count()} logical CPUs, load average {_load()} at start; "
          f"BLAS threads: {threads}")
    if args.repeat > 1:
        print(f"# every size is run {args.repeat} times; the tables show the fastest run "
              "(total time), resim and TPFA chosen separately")
    print("# total = cloud+nbr + wall time of solve_pressure (setup + assembly + prec + iter + "
          "small bookkeeping); peak MB = ru_maxrss of the size's subprocess (includes the "
          "interpreter and libraries, see baseline below)")
    print(flush=True)

    results = []
    for n in sizes:
        t0 = time.perf_counter()
        result = {"n_side": n}
        result.update(best_of(args.repeat, "total_s", lambda: spawn("resim", n, args)))
        if not args.no_tpfa:
            tpfa = best_of(args.repeat, "tpfa_total_s", lambda: spawn("tpfa", n, args))
            if "failed" in tpfa:
                result["tpfa_failed"] = tpfa["failed"]
            else:
                result.update(tpfa)
        if "total_s" in result and "tpfa_total_s" in result:
            result["ratio"] = result["total_s"] / result["tpfa_total_s"]
        results.append(result)
        status = result.get("failed", f"total {result.get('total_s', float('nan')):.2f} s")
        print(f"#   {n}^2 done in {time.perf_counter() - t0:.1f} s wall ({status}); "
              f"load average now {_load()}", flush=True)
    print()

    print(f"## resim ({scheme_name} scheme)\n")
    print(resim_table(results))
    print()
    if not args.no_tpfa:
        print("## TPFA yardstick (5-point, diag(K) only, scipy.sparse, same linear solver choice)\n")
        print(tpfa_table(results))
        print()
    for r in results:
        for key in ("failed", "tpfa_failed"):
            if key in r:
                print(f"# {r['n_side']}^2: {r[key]}")
    ok = [r for r in results if "total_s" in r]
    if ok:
        print(f"# baseline RSS after imports + warm-up: {min(r['baseline_mb'] for r in ok):.0f}-"
              f"{max(r['baseline_mb'] for r in ok):.0f} MB")
    slope = exponent(ok, "total_s")
    if slope is not None:
        print(f"\nGrowth exponent of total time, t ~ N^a over {len(ok)} sizes "
              f"({ok[0]['particles']:,}..{ok[-1]['particles']:,} particles): a = {slope:.3f} "
              f"(target <= {EXPONENT_TARGET}: {'PASS' if slope <= EXPONENT_TARGET else 'FAIL'})")
        same = [r for r in ok if r["method"] == ok[-1]["method"]]
        if 2 <= len(same) < len(ok):
            same_slope = exponent(same, "total_s")
            print(f"  over the {len(same)} sizes solved with {ok[-1]['method']} "
                  f"({same[0]['particles']:,}..{same[-1]['particles']:,}): a = {same_slope:.3f}")
        cpu_slope = exponent(ok, "cpu_s")
        if cpu_slope is not None:
            print(f"  CPU time instead of wall time, all sizes: a = {cpu_slope:.3f}")
        subsets = [("all sizes", ok)]
        if 2 <= len(same) < len(ok):
            subsets.append((f"{ok[-1]['method']} sizes", same))
        for name, subset in subsets:
            phases = [(label, exponent(subset, key)) for label, key in
                      (("cloud+nbr", "cloud_s"), ("setup", "setup_s"), ("assembly", "assembly_s"),
                       ("prec", "precond_s"), ("iter", "iterate_s"))]
            print(f"  per phase, {name}: " + ", ".join(f"{label} {value:.2f}"
                                                        for label, value in phases if value is not None))
        tpfa = [r for r in ok if "tpfa_total_s" in r]
        if len(tpfa) >= 2:
            n_, t_ = np.array([(r["particles"], r["tpfa_total_s"]) for r in tpfa]).T
            tpfa_slope = float(np.polyfit(np.log(n_), np.log(t_), 1)[0])
            print(f"  TPFA total: {tpfa_slope:.2f}")
    print()
    print(PEER)
    checks = target_checks(results) if args.scheme == "default" else []
    if checks:
        print("Measured against the targets:")
        print("\n".join(checks))
    if args.output:
        write_csv(args.output, results)
        print(f"\n# results written to {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
