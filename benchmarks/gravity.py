"""FMM self-gravity (core/gravity.py): accuracy and speed, optionally against pytreegrav.

For a Plummer sphere (scale radius 1, truncated at 99.9% of the mass) and a uniform
unit cube, equal masses, G = 1, for each N, multipole order and opening angle theta:

- ``median`` / ``p99`` / ``max``: relative acceleration error |a - a_exact| / |a_exact|
  against the direct sum (``gravity_direct``) over all particles for N <= 20000, else
  over ``--targets`` random particles;
- ``build s``: ``build_tree`` (reported apart, included in ``total s``);
- ``grav s``: ``gravity(tree, ...)`` (wall; ``cpu s``: its process CPU time, all
  threads, steadier on a loaded machine); ``total s`` = build + grav; ``us/part``;
- ``m2l/p``, ``p2p/p``: accepted cell pairs and particle pairs per particle.

Compile time (the first calls in this process: numba compiles or loads its cache) is
reported apart.  Times are the best of ``--repeat`` runs: the machine is shared.

With ``--pytreegrav`` (``pip install pytreegrav``; benchmark-only), ``pytreegrav.Accel``
(Barnes-Hut, ``parallel=True``) runs on the same particles at a few theta, and the
speed ratio at equal median error is interpolated on our fastest time-vs-error curve
(log-log, over orders and theta, tree build included).

    python benchmarks/gravity.py                      # N = 1e4, 1e5
    python benchmarks/gravity.py --n 1e5 1e6 --pytreegrav --threads 2

Writes ``benchmarks/results/gravity.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", nargs="+", default=["1e4", "1e5"], help="particle numbers")
    p.add_argument("--threads", type=int, default=None, help="numba threads (default: all)")
    p.add_argument("--orders", nargs="+", type=int, default=[0, 1, 2, 3])
    p.add_argument("--thetas", nargs="+", type=float, default=[0.3, 0.5, 0.7, 1.0])
    p.add_argument("--dists", nargs="+", default=["plummer", "cube"],
                   choices=["plummer", "cube"])
    p.add_argument("--targets", type=int, default=1000, help="exact-sum targets for large N")
    p.add_argument("--repeat", type=int, default=2, help="best of this many runs")
    p.add_argument("--bucket", type=int, default=16, help="tree bucket size")
    p.add_argument("--ncrit", type=int, default=None, help="walk leaf size (default bucket)")
    p.add_argument("--pytreegrav", action="store_true", help="compare with pytreegrav.Accel")
    p.add_argument("--ptg-thetas", nargs="+", type=float, default=[0.5, 0.7, 1.0])
    p.add_argument("--json", default=str(HERE / "results" / "gravity.json"))
    return p.parse_args(argv)


def plummer(N, rng):
    import numpy as np

    u = rng.uniform(0.0, 0.999, N)
    r = 1.0 / np.sqrt(u ** (-2.0 / 3.0) - 1.0)
    v = rng.normal(size=(N, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    return r[:, None] * v


def best_of(fn, repeat, cpu=None):
    """Best wall time of ``repeat`` calls; with a list ``cpu``, the best process CPU
    time (all threads: on a loaded machine the steadier number) is appended to it."""
    best, best_cpu, out = float("inf"), float("inf"), None
    for _ in range(repeat):
        c = time.process_time()
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
        best_cpu = min(best_cpu, time.process_time() - c)
    if cpu is not None:
        cpu.append(best_cpu)
    return best, out


def errors(acc, ref):
    import numpy as np

    e = np.linalg.norm(acc - ref, axis=1) / np.linalg.norm(ref, axis=1)
    return float(np.median(e)), float(np.percentile(e, 99)), float(e.max())


def interpolate_time(curve, err):
    """Time at median error ``err`` on the lower envelope of (error, time) points,
    log-log linear between the neighbouring points; None outside the range."""
    import numpy as np

    pts = sorted(curve)
    env = []  # fastest time reaching at most this error
    for e, t in pts:
        if not env or t < env[-1][1]:
            env.append((e, t))
    # env: increasing error, decreasing time
    for (e0, t0), (e1, t1) in zip(env, env[1:]):
        if e0 <= err <= e1:
            w = (np.log(err) - np.log(e0)) / (np.log(e1) - np.log(e0))
            return float(np.exp((1 - w) * np.log(t0) + w * np.log(t1)))
    if env and abs(np.log(err / env[0][0])) < 1e-12:
        return env[0][1]
    return None


def main(argv=None):
    args = parse_args(argv)
    import numba
    import numpy as np

    from flecsph.core import gravity as grav
    from flecsph.core.tree import build_tree

    if args.threads:
        numba.set_num_threads(args.threads)
    threads = numba.get_num_threads()
    sizes = [int(float(s)) for s in args.n]

    # -- compile (or load the cache) on small inputs, serial and parallel ------------
    t = time.perf_counter()
    rng = np.random.default_rng(0)
    for n in (2000, grav.PARALLEL_MIN_PARTICLES + 10):
        tr = build_tree(plummer(n, rng), np.full(n, 1.0 / n), None, bucket_size=args.bucket)
        for order in args.orders:
            grav.gravity(tr, theta=0.5, order=order, ncrit=args.ncrit)
    grav.gravity_direct(tr.pos, tr.mass, targets=np.arange(10))
    grav.gravity_direct(tr.pos[:3000], tr.mass[:3000])
    compile_s = time.perf_counter() - t
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    print(f"flecsph FMM gravity benchmark: {threads} thread(s), bucket {args.bucket}, "
          f"ncrit {args.ncrit or grav.NCRIT}, best of {args.repeat}")
    print(f"first calls (compile or cache load): {compile_s:.2f} s; "
          f"load average {load:.1f} on {os.cpu_count()} cpus\n")

    rows, ptg_rows, ratios = [], [], []
    header = (f"{'dist':>7} {'N':>8} {'ord':>3} {'theta':>5} {'median':>9} {'p99':>9} "
              f"{'max':>9} {'build s':>8} {'grav s':>8} {'cpu s':>7} {'total s':>8} {'us/part':>8} "
              f"{'m2l/p':>6} {'p2p/p':>7}")
    for dist in args.dists:
        print(header)
        print("-" * len(header))
        for N in sizes:
            rng = np.random.default_rng(1)
            pos = plummer(N, rng) if dist == "plummer" else rng.random((N, 3))
            mass = np.full(N, 1.0 / N)
            t_build, tree = best_of(lambda: build_tree(pos, mass, None,
                                                       bucket_size=args.bucket), args.repeat)
            # exact reference, in the tree's (sorted) order
            if N <= 20_000:
                sub = np.arange(N)
            else:
                sub = np.sort(np.random.default_rng(2).choice(N, args.targets, replace=False))
            t = time.perf_counter()
            ref = grav.gravity_direct(tree.pos, tree.mass, targets=sub).acc
            t_direct = time.perf_counter() - t
            curve = []
            for order in args.orders:
                for theta in args.thetas:
                    cpu = []
                    t_grav, res = best_of(lambda: grav.gravity(tree, theta=theta, order=order,
                                                               ncrit=args.ncrit), args.repeat,
                                          cpu)
                    med, p99, mx = errors(res.acc[sub], ref)
                    row = dict(dist=dist, N=N, order=order, theta=theta, median=med, p99=p99,
                               max=mx, build_s=t_build, gravity_s=t_grav,
                               gravity_cpu_s=cpu[0],
                               total_s=t_build + t_grav,
                               us_per_particle=1e6 * (t_build + t_grav) / N,
                               m2l_per_particle=res.n_cell_cell / N,
                               p2p_per_particle=res.n_p2p / N, timings=res.timings,
                               direct_targets=int(sub.size), direct_s=t_direct)
                    rows.append(row)
                    curve.append((med, t_build + t_grav))
                    print(f"{dist:>7} {N:>8} {order:>3} {theta:>5.2f} {med:>9.2e} {p99:>9.2e} "
                          f"{mx:>9.2e} {t_build:>8.3f} {t_grav:>8.3f} {cpu[0]:>7.3f} {t_build + t_grav:>8.3f} "
                          f"{row['us_per_particle']:>8.2f} {row['m2l_per_particle']:>6.1f} "
                          f"{row['p2p_per_particle']:>7.1f}", flush=True)
            if args.pytreegrav and dist == "plummer":
                from pytreegrav import Accel

                unsorted_sub = tree.order[sub]  # the same particles in the caller's order
                # warm-up on enough particles to compile every path (a 2000-particle
                # warm-up left a 70 s compile inside the first timed call)
                for th in args.ptg_thetas:
                    Accel(pos[:50_000], mass[:50_000], np.zeros(min(N, 50_000)), theta=th,
                          parallel=True)
                for theta in args.ptg_thetas:
                    t_ptg, a = best_of(lambda: Accel(pos, mass, np.zeros(N), theta=theta,
                                                     parallel=True, G=1.0), args.repeat)
                    med, p99, mx = errors(a[unsorted_sub], ref)
                    ours = interpolate_time(curve, med)
                    ratio = t_ptg / ours if ours else None
                    ptg_rows.append(dict(dist=dist, N=N, theta=theta, median=med, p99=p99,
                                         max=mx, time_s=t_ptg, ours_at_equal_error_s=ours,
                                         speed_ratio=ratio))
                    rs = f"{ratio:.2f}x" if ratio else "n/a (outside our error range)"
                    os_ = f"{ours:.3f} s" if ours else "-"
                    print(f"  pytreegrav N={N} theta={theta:.2f}: median {med:.2e}, "
                          f"p99 {p99:.2e}, {t_ptg:.3f} s; ours at equal median error "
                          f"{os_}: speed ratio {rs}", flush=True)
                    if ratio:
                        ratios.append(ratio)
        print()

    # time per particle at fixed theta against N
    print("time per particle (us, build included) against N, per order, theta:")
    for dist in args.dists:
        for order in args.orders:
            for theta in args.thetas:
                vals = [r["us_per_particle"] for r in rows
                        if r["dist"] == dist and r["order"] == order and r["theta"] == theta]
                if len(vals) > 1:
                    print(f"  {dist:>7} order {order} theta {theta:.2f}: "
                          + "  ".join(f"{v:.2f}" for v in vals)
                          + f"   (log N ratio {np.log(sizes[-1]) / np.log(sizes[0]):.2f},"
                          f" measured {vals[-1] / vals[0]:.2f})")

    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(dict(
        benchmark="gravity", threads=threads, bucket=args.bucket, ncrit=args.ncrit,
        repeat=args.repeat, compile_s=compile_s, load_average=load,
        machine=platform.machine(), python=platform.python_version(),
        numba=numba.__version__, rows=rows, pytreegrav=ptg_rows), indent=1))
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
