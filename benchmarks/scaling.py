"""Strong and weak scaling of the distributed hydro driver (issue 12).

Each point runs the 3D Sedov blast (``examples/sedov_3d.par``, a cubic
lattice of ``lattice_nx^3`` particles) for a few steps under ``mpiexec -n R``
with ``T`` numba threads per rank, after one untimed evaluation (compilation
or cache loading).  Per step it reports the wall time and its split into
phases (the largest over the ranks: the slowest rank sets the pace), the halo
particles received and the halo bytes sent per rank.  The one-rank baseline is
the serial driver itself (``drivers/hydro.py``), not the distributed one on
one rank.

    python benchmarks/scaling.py                          # strong 1e6: 1x1, 1x2, 2x1, 4x1
    python benchmarks/scaling.py --strong 1e5 --weak 1e5 --steps 3
    python benchmarks/scaling.py --points 1x1,2x1 --strong 1e6

Points are ``RANKSxTHREADS``; N and the rank counts are arguments, so the same
runs extend to a cluster (there, give mpiexec's own options through
``--mpiexec "mpiexec --hostfile hosts"``).  Writes
``benchmarks/results/scaling.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--strong", default="1e6", help="particle numbers for strong scaling (comma list)")
    p.add_argument("--weak", default="", help="particles per rank for weak scaling (comma list)")
    p.add_argument("--points", default="1x1,1x2,2x1,4x1", help="RANKSxTHREADS points")
    p.add_argument("--steps", type=int, default=3, help="timed steps per point")
    p.add_argument("--mpiexec", default="mpiexec", help="the launcher and its options")
    p.add_argument("--exact-halo", action="store_true",
                   help="halos refined to the exact off-rank neighbours (default: the curve boxes' superset)")
    p.add_argument("--json", default=str(HERE / "results" / "scaling.json"))
    p.add_argument("--worker", nargs=3, metavar=("NX", "STEPS", "OUT"), help=argparse.SUPPRESS)
    p.add_argument("--serial", action="store_true", help=argparse.SUPPRESS)
    return p.parse_args(argv)


def worker(nx: int, steps: int, out: str, serial: bool, exact: bool = False):
    import numpy as np

    from flecsph.core.comm import world
    from flecsph.core.config import load_config
    from flecsph.drivers.distributed import DistributedHydroSimulation, share_of
    from flecsph.drivers.hydro import HydroSimulation, initial_particles

    DistributedHydroSimulation.exact_halo = exact
    cfg = load_config(ROOT / "examples" / "sedov_3d.par", overrides=[f"generator.lattice_nx={nx}"])
    particles, box = initial_particles(cfg)
    comm = world()
    if serial:
        sim = HydroSimulation(cfg, particles, box=box)
    else:
        sim = DistributedHydroSimulation(cfg, share_of(particles, comm.rank, comm.size), box=box,
                                         comm=comm)
    sim.initialise()
    sim.phases.seconds.clear()
    bytes0 = getattr(sim, "bytes_sent", 0)
    comm.barrier()
    t0 = time.perf_counter()
    c0 = time.process_time()
    for _ in range(steps):
        sim.advance(sim.next_dt([cfg.time.final_time]))
    comm.barrier()
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    mine = {"phases": {k: v / steps for k, v in sim.phases.seconds.items()},
            "owned": int(sim.p.n), "halo": int(getattr(sim, "halo_received", 0)),
            "bytes_per_step": (getattr(sim, "bytes_sent", 0) - bytes0) / steps,
            "cpu_per_step": cpu / steps}
    every = comm.allgather(mine)
    if comm.rank == 0:
        phases = {}
        for r in every:
            for k, v in r["phases"].items():
                phases[k] = max(phases.get(k, 0.0), v)
        result = {"n": int(particles.n), "ranks": comm.size, "wall_per_step": wall / steps,
                  "phases_max_over_ranks": phases,
                  "owned": [r["owned"] for r in every], "halo": [r["halo"] for r in every],
                  "bytes_per_step": [r["bytes_per_step"] for r in every],
                  "cpu_per_step": [r["cpu_per_step"] for r in every]}
        Path(out).write_text(json.dumps(result))
    del np


def run_point(args, nx, ranks, threads, tmp):
    out = Path(tmp) / f"p{nx}_{ranks}x{threads}.json"
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads), OMP_NUM_THREADS="1")
    me = [sys.executable, str(Path(__file__).resolve()), "--worker", str(nx), str(args.steps), str(out)]
    if args.exact_halo:
        me.append("--exact-halo")
    if ranks == 1:
        cmd = me + ["--serial"]
    else:
        cmd = shlex.split(args.mpiexec) + ["-n", str(ranks)] + me
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"point {ranks}x{threads} N = {nx}^3 failed:\n{proc.stderr[-3000:]}")
    result = json.loads(out.read_text())
    result.update(threads=threads, process_seconds=time.perf_counter() - t0, nx=nx)
    return result


def _nx(n):
    return max(4, round(float(n) ** (1 / 3)))


def main(argv=None):
    import tempfile

    args = parse_args(argv)
    if args.worker:
        nx, steps, out = args.worker
        worker(int(nx), int(steps), out, args.serial, args.exact_halo)
        return 0
    points = [tuple(int(v) for v in p.split("x")) for p in args.points.split(",") if p]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in [s for s in args.strong.split(",") if s]:
            nx = _nx(n)
            for ranks, threads in points:
                r = run_point(args, nx, ranks, threads, tmp)
                r["kind"] = "strong"
                rows.append(r)
                _print(r)
        for n in [s for s in args.weak.split(",") if s]:
            for ranks, threads in points:
                nx = _nx(float(n) * ranks)
                r = run_point(args, nx, ranks, threads, tmp)
                r["kind"] = "weak"
                rows.append(r)
                _print(r)
    base = {}
    for r in rows:
        if r["ranks"] == 1 and r["threads"] == 1:
            base[(r["kind"], r["nx"] if r["kind"] == "strong" else None)] = r["wall_per_step"]
    for r in rows:
        ref = base.get((r["kind"], r["nx"] if r["kind"] == "strong" else None))
        if ref:
            r["speedup_vs_1x1"] = ref / r["wall_per_step"]
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"machine": os.uname().nodename, "cores": os.cpu_count(),
                                           "load_before": os.getloadavg(),
                                           "exact_halo": args.exact_halo, "rows": rows}, indent=2))
    print(f"wrote {args.json}")
    return 0


def _print(r):
    phases = ", ".join(f"{k} {v:.3f}" for k, v in sorted(r["phases_max_over_ranks"].items(),
                                                         key=lambda kv: -kv[1]))
    mb = max(r["bytes_per_step"]) / 1e6
    print(f"{r['kind']:6s} N = {r['n']:8d}  {r['ranks']} rank(s) x {r['threads']} thread(s): "
          f"{r['wall_per_step']:.3f} s/step  halo {max(r['halo'])} particles, {mb:.2f} MB/step/rank  "
          f"[{phases}]", flush=True)


if __name__ == "__main__":
    sys.exit(main())
