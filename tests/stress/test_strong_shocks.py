"""Strong shocks: Sedov at a pressure ratio of 1e6, Toro test 3 (1e5), a Mach-100 collision.

Each run must end with no NaN and no negative internal energy (the driver
stops a run that goes bad; :func:`healthy` checks the final state again), and
its error against the exact solution is recorded and bounded by about twice
the measured value (a regression in the shock capturing fails; noise does
not).
"""

import numpy as np
import pytest

from flecsph.analytic import sedov
from flecsph.analytic.norms import l1_error, riemann_at
from flecsph.core.particles import Particles
from flecsph.drivers.hydro import initial_particles

SEDOV = """\
dimension = 3
generator = sedov
generator.lattice_nx = 20
generator.sedov_blast_radius = 2.0
generator.pressure_initial = {p0}
eos = ideal
eos.gamma = 1.4
kernel = wendland_c4
sph.eta = 1.2
boundary.periodic_x = yes
boundary.periodic_y = yes
boundary.periodic_z = yes
"""


def shock_radius(x, rho, rmax, bins):
    r = np.linalg.norm(x, axis=1)
    edges = np.linspace(0.0, rmax, bins + 1)
    which = np.digitize(r, edges) - 1
    prof = np.array([rho[which == i].mean() if np.any(which == i) else 0.0 for i in range(bins)])
    return float(0.5 * (edges[1:] + edges[:-1])[prof.argmax()])


@pytest.mark.slow
def test_sedov_pressure_ratio_1e6(sph, record):
    # the blast's pressure is (gamma - 1) rho (u0 + dU): with dU = E / M_blast
    # (uniform deposit) the ratio 1 + dU / u0 is 1e6 for u0 = dU / (1e6 - 1)
    particles, _ = initial_particles(sph.config(SEDOV.format(p0=1e-5)))
    du = float(particles.u.max() - particles.u.min())
    gamma, ratio = 1.4, 1e6
    p0 = (gamma - 1.0) * 1.0 * du / (ratio - 1.0)
    cfg = sph.config(SEDOV.format(p0=p0))
    sim = sph.simulation(cfg)
    measured_ratio = float(sim.p.P.max() / sim.p.P.min())
    t_end = 0.08
    wall = sph.evolve(sim, t_end)
    assert sph.healthy(sim)
    r_s = shock_radius(sim.p.x, sim.p.rho, 0.5, 40)
    exact = sedov.shock_radius(sim.t, 1.0, 1.0, gamma, 3)
    err = (r_s - exact) / exact
    record("Sedov 3D 20^3, pressure ratio 1e6", pressure_ratio=measured_ratio, shock_radius=r_s,
           exact=exact, radius_error=err, u_min=float(sim.p.u.min()), steps=sim.step,
           run_seconds=wall)
    assert abs(measured_ratio / ratio - 1) < 1e-6
    assert abs(err) < 0.05  # measured -2.3% at 16^3 (bench), see the record for 20^3


TORO3 = """\
dimension = 1
generator = sodtube
generator.sodtest_num = 3
generator.lattice_nx = 600
kernel = cubic_spline
sph.eta = 1.2
eos = ideal
eos.gamma = 1.4
viscosity = monaghan
boundary.periodic_x = yes
"""


@pytest.mark.slow
@pytest.mark.parametrize("formulation", ["standard", "thermokinetic"])
def test_toro_3_pressure_ratio_1e5(formulation, sph, record):
    cfg = sph.config(TORO3, f"formulation={formulation}")
    sim = sph.simulation(cfg)
    wall = sph.evolve(sim, 0.012)
    assert sph.healthy(sim)
    gen = cfg.component("generator")
    gen.generate(cfg)
    exact, mask = gen.exact(cfg, sim.p.x, sim.t)
    err = {f: l1_error(getattr(sim.p, f), exact[f], mask=mask) for f in ("rho", "v", "P", "u")}
    record(f"Toro 3 ({formulation}), lattice_nx 600", **{f"l1_{k}": v for k, v in err.items()},
           u_min=float(sim.p.u.min()), steps=sim.step, run_seconds=wall)
    # measured 3.3e-2 at lattice_nx 900 (both formulations); README: 4.8e-2 at 900
    assert err["rho"] < 0.1
    assert err["P"] < 0.2 * 460.894  # of the star pressure p* = 460.9


MACH = 100.0
GAMMA = 5.0 / 3.0
COLLISION = """\
dimension = 1
kernel = cubic_spline
sph.eta = 1.2
eos = ideal
eos.gamma = 1.6666666666666667
viscosity = monaghan
formulation = {formulation}
"""


def collision(n=400, half_length=1.0):
    """Two cold streams at +-1 meeting at x = 0: rho 1, c_s = 1 / MACH."""
    s = 2 * half_length / n
    x = -half_length + (np.arange(n) + 0.5) * s
    p = Particles(n, 1)
    p.x = x[:, None]
    p.m = np.full(n, s)
    p.rho = np.ones(n)
    p.v = -np.sign(x)[:, None] * 1.0
    pressure = 1.0 / (GAMMA * MACH**2)
    p.u = np.full(n, pressure / (GAMMA - 1.0))
    return p, pressure


@pytest.mark.slow
@pytest.mark.parametrize("formulation", ["standard", "thermokinetic"])
def test_mach_100_collision_against_the_strong_shock_jump(formulation, sph, record):
    particles, pressure = collision()
    cfg = sph.config(COLLISION.format(formulation=formulation))
    kernel = cfg.component("kernel")
    particles.h = cfg.sph.eta * kernel.width(1) * particles.m / particles.rho
    sim = sph.simulation(cfg, particles)
    t_end = 0.4
    wall = sph.evolve(sim, t_end)
    assert sph.healthy(sim)
    left, right = (1.0, 1.0, pressure), (1.0, -1.0, pressure)
    x = sim.p.x[:, 0]
    exact = riemann_at(x, sim.t, left, right, GAMMA)
    rho_star = float(exact["rho"][np.argmin(np.abs(x))])
    u_star = float(exact["u"][np.argmin(np.abs(x))])
    # shock position from mass conservation: rho* D = rho0 (D + v0)  ->  D = v0 / (rho*/rho0 - 1)
    x_shock = sim.t * 1.0 / (rho_star - 1.0)
    plateau = (np.abs(x) > 0.3 * x_shock) & (np.abs(x) < 0.8 * x_shock)  # off the wall-heated centre
    rho_plateau = float(sim.p.rho[plateau].mean())
    u_plateau = float(sim.p.u[plateau].mean())
    ahead = np.abs(x) < 0.9 - sim.t  # away from the free ends (which stream in at v = 1)
    l1_rho = l1_error(sim.p.rho[ahead], exact["rho"][ahead])
    record(f"Mach-100 collision ({formulation}), 400 particles", rho_plateau=rho_plateau,
           rho_exact=rho_star, rho_error=rho_plateau / rho_star - 1, u_plateau=u_plateau,
           u_exact=u_star, u_error=u_plateau / u_star - 1, l1_rho=l1_rho,
           u_min=float(sim.p.u.min()), steps=sim.step, run_seconds=wall)
    assert abs(rho_plateau / rho_star - 1) < 0.05
    assert abs(u_plateau / u_star - 1) < 0.05
    assert l1_rho < 0.6  # measured 0.31 (standard), 0.11 (thermokinetic): the wall-heated centre
