"""The paper's star test (Loiseau et al. 2020, sec. 3.2, Fig. 4).

A Gamma = 5/3 polytrope (K = 1e12, rho_c = 5.2e6 CGS: R = 4793 km, M = 0.201 Msun),
about 15,000 equal-mass particles, thermokinetic formulation, FMM self-gravity,
evolved for a few fundamental periods with the exact sum (theta = 0) and with
theta = 0.2, 0.3, 0.5.  For each run: the period of the gravitational energy's
oscillation (damped-sinusoid fit, ``flecsph.analytic.timeseries``) against the
linear adiabatic fundamental mode (``flecsph.analytic.stars``: 7.754 s), the
drifts of energy, linear and angular momentum, the wall time per step, and the
largest difference of E_grav(t) / |E_grav(0)| from the exact-sum run.

    python benchmarks/star.py                         # 15000 particles, 4 runs, ~1 h here
    python benchmarks/star.py --n 4000 --periods 2 --thetas 0,0.5

Writes ``benchmarks/results/star.json``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

STAR = """\
dimension = 3
driver = hydro_gravity
generator = polytrope_star
generator.gamma = 1.6666666666666667
generator.K = 1e12
generator.rho_c = 5.2e6
generator.n_particles = {n}
eos = ideal
eos.gamma = 1.6666666666666667
kernel = {kernel}
sph.eta = {eta}
formulation = thermokinetic
viscosity = {viscosity}
gravity.G = 6.674e-8
gravity.theta = {theta}
gravity.order = {order}
gravity.softening = {softening}
time.final_time = {t_end}
output.prefix = star
output.h5data_every = 0
output.scalar_every = 1
output.screen_every = 0
"""


def run_star(n, theta, order, t_end, kernel="cubic_spline", eta=1.2, softening="kernel",
             viscosity="monaghan", echo=print):
    from flecsph.analytic.stars import fundamental_period
    from flecsph.analytic.timeseries import damped_sinusoid_fit
    from flecsph.core.config import dump_config, load_config
    from flecsph.drivers.hydro_gravity import HydroGravityRun

    cfg = load_config(text=STAR.format(n=n, theta=theta, order=order, t_end=t_end, kernel=kernel,
                                       eta=eta, softening=softening, viscosity=viscosity))
    with tempfile.TemporaryDirectory() as d:
        run = HydroGravityRun(cfg, dump_config(cfg), directory=d, echo=None)
        t0 = time.perf_counter()
        sim = run.execute()
        wall = time.perf_counter() - t0
        s = np.genfromtxt(run.scalar_path, names=True)
        timings = run.timings()
    p = sim.p
    t, eg = s["time"], s["E_grav"]
    fit = damped_sinusoid_fit(t, eg / abs(eg[0]), periods=(2.0, 20.0))
    exact_period = fundamental_period(5.0 / 3.0, 1e12, 5.2e6, 6.674e-8)
    mv = float(np.sum(p.m * np.linalg.norm(p.v, axis=1)))
    r = np.linalg.norm(p.x - np.average(p.x, axis=0, weights=p.m), axis=1)
    mrv = float(np.sum(p.m * r * np.linalg.norm(p.v, axis=1)))
    P = np.stack([s["p_x"], s["p_y"], s["p_z"]], 1)
    L = np.stack([s["L_x"], s["L_y"], s["L_z"]], 1)
    steps = timings["steps"]
    row = {
        "n": int(p.n), "theta": theta, "order": order, "kernel": kernel, "eta": eta,
        "softening": softening, "viscosity": viscosity,
        "t_end": t_end, "steps": steps, "wall_seconds": wall,
        "seconds_per_step": sum(timings["phases"].values()) / max(steps, 1),
        "phases_per_step": {k: v / max(steps, 1) for k, v in timings["phases"].items()},
        "compile_seconds": timings["compile_seconds"],
        "period": fit.period, "period_error": fit.period_error, "exact_period": exact_period,
        "period_rel_diff": fit.period / exact_period - 1.0, "damping": fit.damping,
        "amplitude": fit.amplitude,
        # momenta relative to sum m|v| and sum m r |v| at the end (the star starts at rest)
        "momentum_drift": float(np.max(np.abs(P - P[0]))) / max(mv, 1e-300),
        "angular_momentum_drift": float(np.max(np.abs(L - L[0]))) / max(mrv, 1e-300),
        "energy_drift": float((s["E_tot"][-1] - s["E_tot"][0]) / abs(eg[0])),
        "time": t.tolist(), "E_grav": (eg / abs(eg[0])).tolist(),
    }
    echo(f"  n {row['n']} theta {theta} order {order}: period {fit.period:.3f} +- "
         f"{fit.period_error:.3f} s ({100 * row['period_rel_diff']:+.2f}% from {exact_period:.3f}); "
         f"dE/|E_grav| {row['energy_drift']:.2e}; |dp| {row['momentum_drift']:.1e}; "
         f"|dL| {row['angular_momentum_drift']:.1e}; {row['seconds_per_step']:.3f} s/step")
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=15000)
    ap.add_argument("--periods", type=float, default=3.0, help="run length in fundamental periods")
    ap.add_argument("--thetas", default="0,0.2,0.3,0.5")
    ap.add_argument("--order", type=int, default=0,
                    help="multipole order (0, FleCSPH's eq. 9: exact angular momentum)")
    ap.add_argument("--kernel", default="cubic_spline")
    ap.add_argument("--eta", type=float, default=1.2)
    ap.add_argument("--softening", default="kernel", choices=("kernel", "none"))
    ap.add_argument("--viscosity", default="monaghan")
    ap.add_argument("--json", default=str(HERE / "results" / "star.json"))
    args = ap.parse_args(argv)
    t_end = args.periods * 7.754
    thetas = [float(v) for v in args.thetas.split(",")]
    rows = [run_star(args.n, th, args.order, t_end, args.kernel, args.eta, args.softening,
                     args.viscosity) for th in thetas]
    ref = next((r for r in rows if r["theta"] == 0.0), None)
    if ref is not None:
        te = np.asarray(ref["time"])
        for r in rows:
            e = np.interp(te, r["time"], r["E_grav"])
            r["max_diff_from_exact"] = float(np.max(np.abs(e - np.asarray(ref["E_grav"]))))
    print(f"\n{'theta':>6} {'N':>6} {'period s':>9} {'vs LAWE':>8} {'dE/|Eg|':>9} "
          f"{'|dp|':>8} {'|dL|':>8} {'max|dEg|':>9} {'s/step':>7}")
    for r in rows:
        print(f"{r['theta']:6.2f} {r['n']:6d} {r['period']:9.3f} {100 * r['period_rel_diff']:+7.2f}% "
              f"{r['energy_drift']:9.1e} {r['momentum_drift']:8.1e} {r['angular_momentum_drift']:8.1e} "
              f"{r.get('max_diff_from_exact', float('nan')):9.2e} {r['seconds_per_step']:7.3f}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"rows": rows}, indent=1))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
