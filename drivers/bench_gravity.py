"""Gravity scenes of ``flecsph bench``: force error against time, and the star's period.

``run_force_point``: a Plummer sphere or a uniform cube of N equal masses; the FMM
(``core/gravity.py``, tree build included in the time) against the exact direct sum at
up to 2000 target particles; errors are the median, 99th percentile and maximum of
|a - a_exact| / |a_exact|.

``run_star_point``: the paper's polytrope star (sec. 3.2) with N particles for a few
fundamental periods; the errors are the relative difference of the measured period
(a damped-sinusoid fit of E_grav(t)) from the linear adiabatic fundamental mode, and
the energy drift relative to |E_grav|.  ``star_run`` is the same run for
``benchmarks/star.py``.
"""

from __future__ import annotations

import tempfile
import time as _time

import numpy as np

__all__ = ["plummer_sphere", "uniform_cube", "run_force_point", "run_star_point", "star_run"]


def plummer_sphere(n: int, seed: int = 1, a: float = 1.0):
    """Positions of a Plummer sphere of scale a (Aarseth, Henon & Wielen 1974), radii < 20 a."""
    rng = np.random.default_rng(seed)
    out = np.empty((0, 3))
    while out.shape[0] < n:
        m = rng.uniform(0.0, 1.0, 2 * n)
        r = a / np.sqrt(m ** (-2.0 / 3.0) - 1.0)
        r = r[r < 20 * a]
        v = rng.normal(size=(r.size, 3))
        v /= np.linalg.norm(v, axis=1)[:, None]
        out = np.concatenate([out, r[:, None] * v])
    return out[:n]


def uniform_cube(n: int, seed: int = 1):
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (n, 3))


def run_force_point(point: dict) -> dict:
    """One (N, theta, order) point of the Plummer or cube scene."""
    import numba

    from flecsph.core import gravity as grav
    from flecsph.core.tree import build_tree

    if point.get("threads"):
        numba.set_num_threads(min(int(point["threads"]), numba.config.NUMBA_NUM_THREADS))
    n = int(point["size"])
    s = point.get("settings", {})
    theta, order = float(s.get("theta", 0.5)), int(s.get("order", 2))
    x = plummer_sphere(n) if point["scene"] == "plummer" else uniform_cube(n)
    m = np.full(n, 1.0 / n)
    rng = np.random.default_rng(7)
    targets = np.sort(rng.choice(n, size=min(n, 2000), replace=False))
    exact = grav.gravity_direct(x, m, targets=targets)
    ref = exact.acc if exact.acc.shape[0] == targets.size else exact.acc[targets]
    t0 = _time.perf_counter()
    tree = build_tree(x, m, bucket_size=16)
    grav.gravity(tree, theta=theta, order=order)  # first call: compile or cache load
    startup = _time.perf_counter() - t0
    best = np.inf
    for _ in range(2):
        t0 = _time.perf_counter()
        tree = build_tree(x, m, bucket_size=16)
        res = grav.gravity(tree, theta=theta, order=order)
        best = min(best, _time.perf_counter() - t0)
    inv = np.empty(n, dtype=np.int64)
    inv[tree.order] = np.arange(n)
    acc = res.acc[inv][targets]
    err = np.linalg.norm(acc - ref, axis=1) / np.linalg.norm(ref, axis=1)
    return {"particles": n, "steps": 1, "run_seconds": best, "startup_seconds": startup,
            "compiled": None, "status": "ok",
            "errors": {"median_force_error": float(np.median(err)),
                       "p99_force_error": float(np.percentile(err, 99)),
                       "max_force_error": float(err.max())},
            "phases": {"tree+gravity": best}}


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

#: the linear adiabatic fundamental radial mode of the paper's star
#: (``flecsph.analytic.stars.fundamental_period``; the paper quotes 7.75 s)
STAR_PERIOD = 7.754


def star_run(n, theta, order, t_end, kernel="cubic_spline", eta=1.2, softening="kernel",
             viscosity="monaghan", fit_from=3.0, directory=None):
    """Run the paper's star; returns a dict of measured numbers and the E_grav(t) record."""
    from flecsph.analytic.stars import fundamental_period
    from flecsph.analytic.timeseries import damped_sinusoid_fit
    from flecsph.core.config import dump_config, load_config
    from flecsph.drivers.hydro_gravity import HydroGravityRun

    cfg = load_config(text=STAR.format(n=n, theta=theta, order=order, t_end=t_end, kernel=kernel,
                                       eta=eta, softening=softening, viscosity=viscosity))
    with tempfile.TemporaryDirectory() as d:
        run = HydroGravityRun(cfg, dump_config(cfg), directory=directory or d, echo=None)
        t0 = _time.perf_counter()
        sim = run.execute()
        wall = _time.perf_counter() - t0
        s = np.genfromtxt(run.scalar_path, names=True)
        timings = run.timings()
    p = sim.p
    t, eg = s["time"], s["E_grav"]
    # the first ~3 s carry the lattice's settling into SPH equilibrium (E_grav rises by
    # 0.8% as the star expands slightly), not the mode: fit from fit_from on (15000
    # particles: 8.30 s fitted from 0, 7.73 s from 3 s; maxima 7.51 s apart)
    keep = t > fit_from
    fit = damped_sinusoid_fit(t[keep], eg[keep] / abs(eg[0]), periods=(2.0, 20.0))
    exact_period = fundamental_period(5.0 / 3.0, 1e12, 5.2e6, 6.674e-8)
    mv = float(np.sum(p.m * np.linalg.norm(p.v, axis=1)))
    r = np.linalg.norm(p.x - np.average(p.x, axis=0, weights=p.m), axis=1)
    mrv = float(np.sum(p.m * r * np.linalg.norm(p.v, axis=1)))
    P = np.stack([s["p_x"], s["p_y"], s["p_z"]], 1)
    L = np.stack([s["L_x"], s["L_y"], s["L_z"]], 1)
    steps = timings["steps"]
    return {
        "n": int(p.n), "theta": theta, "order": order, "kernel": kernel, "eta": eta,
        "softening": softening, "viscosity": viscosity, "t_end": t_end, "steps": steps,
        "wall_seconds": wall, "run_seconds": sum(timings["phases"].values()),
        "startup_seconds": timings["startup_seconds"],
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
        "central_density_change": None,
        "time": t.tolist(), "E_grav": (eg / abs(eg[0])).tolist(),
    }


def run_star_point(point: dict) -> dict:
    """One (N, theta) point of the star scene (order 0, 2 periods)."""
    import numba

    if point.get("threads"):
        numba.set_num_threads(min(int(point["threads"]), numba.config.NUMBA_NUM_THREADS))
    s = point.get("settings", {})
    row = star_run(int(point["size"]), float(s.get("theta", 0.5)), int(s.get("order", 0)),
                   float(point.get("final_time", 2.5 * STAR_PERIOD)))
    return {"particles": row["n"], "steps": row["steps"], "run_seconds": row["run_seconds"],
            "startup_seconds": row["startup_seconds"], "compiled": row["compile_seconds"] > 0,
            "status": "ok",
            "errors": {"period_error": abs(row["period_rel_diff"]),
                       "energy_drift": abs(row["energy_drift"]),
                       "momentum_drift": row["momentum_drift"],
                       "angular_momentum_drift": row["angular_momentum_drift"]},
            "phases": row["phases_per_step"]}
