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
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

def run_star(n, theta, order, t_end, kernel="cubic_spline", eta=1.2, softening="kernel",
             viscosity="monaghan", echo=print):
    from flecsph.drivers.bench_gravity import star_run

    row = star_run(n, theta, order, t_end, kernel, eta, softening, viscosity)
    echo(f"  n {row['n']} theta {theta} order {order}: period {row['period']:.3f} +- "
         f"{row['period_error']:.3f} s ({100 * row['period_rel_diff']:+.2f}% from "
         f"{row['exact_period']:.3f}); dE/|E_grav| {row['energy_drift']:.2e}; "
         f"|dp| {row['momentum_drift']:.1e}; |dL| {row['angular_momentum_drift']:.1e}; "
         f"{row['seconds_per_step']:.3f} s/step")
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
