"""Benchmark: the reference catenary through Catenary.fmu with fmpy, against its own lower bound.

Run::

    python benchmarks/bench_catenary.py [--spans 10] [--element 0.25] [--dt 1e-3]

Reference model (EN 50318 reconstruction), >= 10 spans, elements <= 0.25 m,
dt = 1 ms, a constant 169 N moving at 320 km/h over the line, stepped through
``Catenary.fmu`` by fmpy's ``FMU2Slave`` (set F_contact, doStep, get z_wire,
v_wire: what an FMI master does each step; through the FMI functions fmpy loaded, with
preallocated argument buffers, as pantocat's orchestrator does).

Printed, all measured in the same run (each the best of ``--repeat`` rounds, default 3,
the three measurements interleaved round by round: this VM's timings vary by up to 25 %
from run to run):

* DOFs, steps, wall time, simulated time / wall time;
* the lower bound: the bare factorized solve plus the right-hand-side products
  of one step (the banded Cholesky back-substitution with the iteration matrix
  and the [K | C] product), times the number of steps;
* co-simulation cost / lower bound, and the in-process solver (no FMI) cost /
  lower bound, which splits the overhead into solver bookkeeping and FMI.

Targets (issue: Catenary benchmark): co-simulation <= 1.5 x lower bound and
>= 2 x faster than real time.  This is a script, not a timed test.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def lower_bound(sim, steps: int, repeat: int = 3) -> float:
    """Wall time of `steps` bare solves + RHS products with the run's own matrices (best of repeat).

    The same kernels as the step, in place on preallocated vectors (no allocation, no
    Python-level sparse dispatch): the [K | C] product into the right-hand side, then the
    banded Cholesky back-substitution.
    """
    from pantocat.integrators import _csr_matvec

    integ = sim.integ
    w = np.random.default_rng(0).standard_normal(2 * integ.n)
    rhs = np.zeros(integ.n)
    KC, S = integ._KC, integ._S
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(steps):
            rhs.fill(0.0)
            _csr_matvec(KC, w, rhs)
            S.solve_inplace(rhs)
        best = min(best, time.perf_counter() - t0)
    return best


def print_table(title: str, rows) -> None:
    """Print (label, value) rows aligned under a title."""
    w = max(len(r[0]) for r in rows)
    print(title)
    for k, v in rows:
        print(f"  {k:<{w}}  {v}")


def run_fmu(fmu_path: Path, spans: int, element: float, dt: float, speed: float, force: float, x0: float, n_steps: int):
    """Step Catenary.fmu with fmpy the way pantocat's own master does (FmuSlave: fmpy's
    FMU2Slave with a collecting logger; RealPort: its fmi2SetReal/fmi2GetReal with
    preallocated buffers): set F_contact, doStep, get z_wire and v_wire, every step."""
    from pantocat.catenary import reference_data
    from pantocat.cosim.orchestrator import FmuSlave
    from pantocat.tomlio import to_toml

    cfg = ROOT / "benchmarks" / f"_bench_{spans}spans.toml"
    data = reference_data()
    data["layout"]["n_spans"] = spans
    cfg.write_text(to_toml(data))
    cat = FmuSlave(fmu_path, "catenary")
    try:
        cat.fmu.setupExperiment(startTime=0.0)
        cat.set({"config": str(cfg), "speed": speed, "x0": x0, "element_length": element})
        cat.fmu.enterInitializationMode()
        cat.fmu.exitInitializationMode()
        f_in, out = cat.real_port(["F_contact"]), cat.real_port(["z_wire", "v_wire"])
        z = np.empty(n_steps)
        t0 = time.perf_counter()
        for n in range(n_steps):
            f_in.set(force)
            cat.do_step(n * dt, dt)
            z[n] = out.get()[0]
        wall = time.perf_counter() - t0
    finally:
        cat.close()
        cfg.unlink()
    return wall, z


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spans", type=int, default=10)
    ap.add_argument("--element", type=float, default=0.25)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--speed-kmh", type=float, default=320.0)
    ap.add_argument("--force", type=float, default=169.0)
    ap.add_argument("--repeat", type=int, default=3, help="runs of each measurement; the best is reported")
    args = ap.parse_args(argv)

    from build import build
    from pantocat.catenary import CatenaryModel, reference_description

    speed = args.speed_kmh / 3.6
    x0 = 1.0 * 55.0
    length = args.spans * 55.0
    n_steps = int((length - 55.0 - x0) / speed / args.dt)

    fmu = build(["Catenary"])["Catenary"]
    # the three measurements are interleaved, round by round, so that a slow phase of this
    # shared VM hits them alike; each reports its best round
    model = CatenaryModel(reference_description(n_spans=args.spans), element_length=args.element)
    wall_core = wall_fmu = wall_lb = np.inf
    for _ in range(args.repeat):
        # in-process solver (same model, no FMI), for the overhead split
        sim = model.dynamics(args.dt)
        t0 = time.perf_counter()
        for n in range(n_steps):
            p = model.point(x0 + speed * (n + 1) * args.dt)
            sim.step_point(p, args.force)
            sim.height_at(p)
            sim.velocity_at(p)
        wall_core = min(wall_core, time.perf_counter() - t0)
        z_core = sim.height_at(model.point(x0 + speed * n_steps * args.dt))
        w, z_fmu = run_fmu(fmu, args.spans, args.element, args.dt, speed, args.force, x0, n_steps)
        wall_fmu = min(wall_fmu, w)
        wall_lb = min(wall_lb, lower_bound(sim, n_steps, repeat=1))

    sim_time = n_steps * args.dt
    rows = [
        ("model", f"reference catenary, {args.spans} spans, elements <= {args.element} m"),
        ("DOFs (free)", f"{model.n_dof}"),
        ("half-bandwidth", f"{model.half_bandwidth}"),
        ("load", f"{args.force:g} N at {args.speed_kmh:g} km/h, dt = {args.dt:g} s"),
        ("steps", f"{n_steps}"),
        ("simulated time", f"{sim_time:.3f} s"),
        ("wall, Catenary.fmu via fmpy", f"{wall_fmu:.3f} s  ({1e6 * wall_fmu / n_steps:.0f} us/step)"),
        ("wall, in-process solver", f"{wall_core:.3f} s  ({1e6 * wall_core / n_steps:.0f} us/step)"),
        ("wall, lower bound (solve + RHS products)", f"{wall_lb:.3f} s  ({1e6 * wall_lb / n_steps:.0f} us/step)"),
        ("simulated / wall (FMU)", f"{sim_time / wall_fmu:.2f} x real time   [target >= 2]"),
        ("co-simulation / lower bound", f"{wall_fmu / wall_lb:.2f}   [target <= 1.5]"),
        ("in-process solver / lower bound", f"{wall_core / wall_lb:.2f}"),
        ("dropper active-set iterations", f"{sim.links.total_iterations}"),
        ("FMU vs in-process final z_wire", f"{abs(z_fmu[-1] - z_core):.2e} m"),
    ]
    print_table("pantocat catenary benchmark", rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
