"""The hydro+gravity driver: conservation with self-gravity, both formulations, relaxation.

A uniform ball of ideal gas (G = 1) that is not in equilibrium: it falls in and
bounces, so gravity and pressure both do work.  Small N (about 1400 particles),
a few dozen steps: the facts asserted are exact properties of the scheme
(symmetric pair forces and symmetric FMM: momentum to round-off; KDK: energy to
the integrator's accuracy), not the resolution.
"""

import numpy as np
import pytest

from flecsph.core.config import dump_config, load_config
from flecsph.core.particles import Particles
from flecsph.drivers.hydro_gravity import HydroGravityRun, HydroGravitySimulation
from flecsph.plugins.generators.lattice import sphere

BASE = """\
dimension = 3
driver = hydro_gravity
kernel = wendland_c4
eos = ideal
eos.gamma = 1.6666666666666667
viscosity = monaghan
gravity.G = 1.0
gravity.theta = {theta}
gravity.order = 2
gravity.softening = kernel
formulation = {formulation}
time.final_time = 0.6
time.final_iteration = {steps}
output.screen_every = 0
output.h5data_every = 0
output.scalar_every = 1
output.prefix = ball
"""


def _ball(cfg, u0=0.05, spin=0.0, seed=3, jitter=0.1):
    lat = sphere((0.0, 0.0, 0.0), 1.0, 0.14, jitter=jitter, seed=seed)
    x = lat.x if hasattr(lat, "x") else lat.positions
    x = x - x.mean(axis=0)  # centre of mass at the origin (equal masses)
    n = len(x)
    p = Particles(n, 3)
    p.x = x
    p.m = np.full(n, 1.0 / n)
    p.rho = np.full(n, 1.0 / (4.0 / 3.0 * np.pi))
    p.u = np.full(n, u0)
    v = np.zeros((n, 3))
    v[:, 0] = -spin * x[:, 1]  # rigid rotation about z: angular momentum to conserve
    v[:, 1] = spin * x[:, 0]
    p.v = v
    kernel = cfg.component("kernel")
    p.h = cfg.sph.eta * kernel.width(3) * (p.m / p.rho) ** (1 / 3)
    return p


def _run(tmp_path, formulation="thermokinetic", theta=0.5, steps=30, spin=0.3, extra=(), u0=0.05,
         jitter=0.1):
    cfg = load_config(text=BASE.format(formulation=formulation, theta=theta, steps=steps),
                      overrides=list(extra))
    p = _ball(cfg, spin=spin, u0=u0, jitter=jitter)
    run = HydroGravityRun.__new__(HydroGravityRun)
    # the Run machinery with hand-made initial data
    from pathlib import Path

    run.config, run.config_text, run.dir = cfg, dump_config(cfg), Path(tmp_path)
    run.echo = lambda *a, **k: None
    prefix = cfg.output.prefix
    run.snapshot_path = run.dir / f"{prefix}.h5part"
    run.checkpoint_path = run.dir / f"{prefix}.checkpoint.h5"
    run.scalar_path = run.dir / f"{prefix}.scalars.dat"
    run.failed_path = run.dir / f"{prefix}.failed.h5part"
    run.config_path = run.dir / f"{prefix}.config.par"
    run.sim = HydroGravitySimulation(cfg, p)
    run.state, run.box = None, None
    sim = run.execute()
    return sim, run


def _scalars(run):
    return np.genfromtxt(run.scalar_path, names=True)


@pytest.mark.parametrize("formulation", ["standard", "thermokinetic"])
def test_momentum_and_energy_with_self_gravity(tmp_path, formulation):
    sim, run = _run(tmp_path, formulation=formulation)
    s = _scalars(run)
    assert "E_grav" in s.dtype.names and np.all(np.asarray(s["E_grav"]) < 0)
    e_grav = np.asarray(s["E_grav"])
    assert abs(e_grav[-1] - e_grav[0]) > 1e-3 * abs(e_grav[0])  # the ball moved: gravity did work
    scale = float(np.sum(sim.p.m * np.linalg.norm(sim.p.v, axis=1)))
    p = np.array([s["p_x"], s["p_y"], s["p_z"]])
    p = p - p[:, :1]
    assert np.max(np.abs(p)) < 1e-12 * scale, np.max(np.abs(p)) / scale
    L = np.asarray(s["L_z"])
    # the FMM's quadrupole truncation does not conserve angular momentum exactly
    # (the paper, sec. 3.2); the SPH forces do
    assert np.max(np.abs(L - L[0])) < 1e-4 * abs(L[0]), np.max(np.abs(L - L[0])) / abs(L[0])
    E = np.asarray(s["E_tot"])
    drift = abs(E[-1] - E[0]) / abs(e_grav[0])
    # the FMM's truncation error (theta 0.5) and the leapfrog's: see the dt test below
    assert drift < 2e-3, drift
    print(f"{formulation}: |dp|/sum m|v| = {np.max(np.abs(p)) / scale:.1e}, "
          f"dL/L = {np.max(np.abs(L - L[0])) / abs(L[0]):.1e}, dE/|E_grav| = {drift:.1e}")


def test_energy_converges_at_second_order_in_dt_with_the_gradh_term(tmp_path):
    """Kernel softening with adaptive h: with Price & Monaghan's grad-h term the only
    energy error is the leapfrog's, O(dt^2); without it a drift independent of dt stays
    (measured: 3.4e-4, 8.3e-5, 2.1e-5 at cfl 0.3, 0.15, 0.075 with it; -2.2e-3, -2.4e-3,
    -2.5e-3 without)."""
    drifts = {}
    for cfl, term in ((0.3, "yes"), (0.15, "yes"), (0.15, "no")):
        where = tmp_path / f"cfl{cfl}{term}"
        where.mkdir()
        sim, run = _run(where, steps=100000, theta=0.0,
                        extra=[f"time.cfl_factor={cfl}", "time.final_time=0.6",
                               f"gravity.gradh_term={term}"])
        s = _scalars(run)
        drifts[cfl, term] = abs(s["E_tot"][-1] - s["E_tot"][0]) / abs(s["E_grav"][0])
    order = np.log2(drifts[0.3, "yes"] / drifts[0.15, "yes"])
    print(f"energy drift {drifts}: order {order:.2f}")
    assert drifts[0.15, "yes"] < 2e-4 and order > 1.7, (drifts, order)
    assert drifts[0.15, "no"] > 10 * drifts[0.15, "yes"]


def test_exact_sum_conserves_angular_momentum(tmp_path):
    sim, run = _run(tmp_path, theta=0.0, steps=15)
    s = _scalars(run)
    L = np.asarray(s["L_z"])
    # every interaction is a central pair force: angular momentum to round-off
    assert np.max(np.abs(L - L[0])) < 1e-12 * abs(L[0])


def test_relaxation_damps_the_motion_and_stops(tmp_path):
    # near the virial equilibrium 3 (gamma - 1) U = |W| (u = 0.29), off by 15%
    sim, run = _run(tmp_path, spin=0.0, steps=400, u0=0.25,
                    extra=["driver.relax=yes", "driver.relax_tolerance=1e-4",
                           "driver.relax_damping=0.3", "time.final_time=100"])
    s = _scalars(run)
    ekin = np.asarray(s["E_kin"])
    egrav = np.asarray(s["E_grav"])
    assert sim.finished(), (ekin[-1], egrav[-1])
    assert ekin[-1] < 1e-4 * abs(egrav[-1])
    assert sim.step < 400


@pytest.mark.parametrize("formulation", ["standard", "thermokinetic"])
def test_a_barotropic_gas_keeps_u_of_rho_and_conserves_its_energy(tmp_path, formulation):
    """P(rho) alone (a polytrope, as the white-dwarf EOS): u is u(rho) from the first law,
    not integrated, so it cannot drift below zero, and without viscosity the energy
    sum m (v^2/2 + u(rho)) + E_grav is the Lagrangian's, conserved to O(dt^2)."""
    drifts = {}
    for cfl in (0.3, 0.15):
        where = tmp_path / f"cfl{cfl}"
        where.mkdir()
        sim, run = _run(where, formulation=formulation, steps=100000, theta=0.0,
                        extra=["eos=polytrope", "eos.gamma=1.6666666666666667", "eos.K=0.0866",
                               "viscosity=none", f"time.cfl_factor={cfl}",
                               "time.final_time=0.6"])
        s = _scalars(run)
        drifts[cfl] = abs(s["E_tot"][-1] - s["E_tot"][0]) / abs(s["E_grav"][0])
        u_rho = sim.eos.internal_energy_array(sim.p.rho)
        assert np.array_equal(sim.p.u, u_rho)
        if formulation == "thermokinetic":  # e follows u(rho), and is the particles' field
            assert sim.e is sim.p.fields["e"]
            assert np.allclose(sim.e, sim.p.u + 0.5 * np.einsum("ij,ij->i", sim.p.v, sim.p.v),
                               rtol=1e-15, atol=0)
        e_int = np.asarray(s["E_int"])
        assert abs(e_int[-1] - e_int[0]) > 1e-3 * abs(e_int[0])  # compressed: u(rho) changed
    order = np.log2(drifts[0.3] / drifts[0.15])
    print(f"{formulation}: barotropic energy drift {drifts}, order {order:.2f}")
    assert drifts[0.15] < 2e-4 and order > 1.7, (drifts, order)


def _closest_pairs(p, etac):
    """Per particle, the nearest neighbour's distance over the local mean spacing h / etac."""
    from scipy.spatial import cKDTree

    d, _ = cKDTree(p.x).query(p.x, k=2)
    return d[:, 1] / (p.h / etac)


def test_relaxation_repulsion_spreads_clumped_particles(tmp_path):
    """A ball of strongly jittered particles relaxed for 60 steps: the short-range
    repulsion (relax_repulsion) lifts the closest pairs towards the mean spacing,
    pairwise, so linear momentum stays at round-off."""
    out = {}
    for strength in (0.0, 1.0):
        where = tmp_path / f"rep{strength}"
        where.mkdir()
        sim, run = _run(where, spin=0.0, steps=60, u0=0.25, jitter=0.45,
                        extra=["driver.relax=yes", "driver.relax_tolerance=1e-12",
                               "driver.relax_damping=0.3", "time.final_time=100",
                               f"driver.relax_repulsion={strength}"])
        s = _scalars(run)
        q = _closest_pairs(sim.p, sim.etac)
        scale = float(np.sum(sim.p.m * np.linalg.norm(sim.p.v, axis=1)))
        dp = max(abs(float(s[k][-1] - s[k][0])) for k in ("p_x", "p_y", "p_z"))
        out[strength] = (np.percentile(q, 1), np.median(q), dp / scale)
    print(f"closest pair / mean spacing (1st percentile, median), |dp|/sum m|v|: {out}")
    assert out[1.0][0] > 1.15 * out[0.0][0]  # the closest pairs pushed apart
    assert out[1.0][2] < 1e-12 and out[0.0][2] < 1e-12


def test_relaxation_repulsion_is_pairwise_for_unequal_particles():
    """The repulsion's pair terms cancel in sum m a for unequal masses, h and c (the
    m_b / m_ab factor), the parallel loop equals the serial one, and it matches a sum
    over all pairs."""
    from flecsph.core.traversal import neighbour_lists
    from flecsph.drivers.hydro_gravity import _repulsion_parallel, _repulsion_serial

    rng = np.random.default_rng(5)
    n, etac = 1500, 1.8
    x = rng.random((n, 3))
    m = rng.uniform(0.5, 2.0, n)
    h = rng.uniform(0.8, 1.2, n) * etac * n ** (-1 / 3)
    c = rng.uniform(0.5, 2.0, n)
    off, nbr = neighbour_lists(x, h)
    a_s, a_p = np.zeros((n, 3)), np.zeros((n, 3))
    _repulsion_serial(x, m, h, c, off, nbr, 0.7, etac, a_s)
    _repulsion_parallel(x, m, h, c, off, nbr, 0.7, etac, a_p)
    assert np.array_equal(a_s, a_p)
    scale = float(np.sum(m * np.linalg.norm(a_s, axis=1)))
    assert scale > 0 and np.linalg.norm((m[:, None] * a_s).sum(axis=0)) < 1e-13 * scale
    # brute force over all pairs
    d = x[:, None, :] - x[None, :, :]
    r = np.linalg.norm(d, axis=-1)
    s = 0.5 * (h[:, None] + h[None, :]) / etac
    q = np.where((r < s) & (r > 0), 1.0 - r / s, 0.0)
    f = 0.7 * (2 * m[None, :] / (m[:, None] + m[None, :])) * 0.5 * (c[:, None] ** 2 + c[None, :] ** 2)
    f = f * q * q / (s * np.where(r > 0, r, 1.0))
    brute = (f[..., None] * d).sum(axis=1)
    assert np.allclose(a_s, brute, rtol=1e-10, atol=1e-12 * np.abs(brute).max())
