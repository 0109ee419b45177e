"""Disordered initial data: Sedov 2D and Sod 2D from randomly displaced lattices.

The same runs on the regular lattice and on the lattice with every particle
displaced by a uniform random offset of up to ``a`` spacings per axis (the
generators' ``lattice_perturbation_amplitude``; for the Sod tube, which has no
such option, the same displacement applied here, in units of each particle's
own spacing ``(m / rho)^(1/D)``, wrapped across the periodic faces).  Random
data seed noise at the particle scale that regular lattices do not have; the
runs must stay healthy and their errors within a stated factor of the lattice
runs' (measured values are recorded).
"""

import numpy as np
import pytest

from flecsph.analytic import sedov
from flecsph.analytic.norms import l1_error
from flecsph.drivers.hydro import initial_particles

SEDOV = """\
dimension = 2
generator = sedov
generator.lattice_nx = 48
generator.sedov_blast_radius = 2.0
generator.pressure_initial = 1e-5
generator.lattice_perturbation_amplitude = {a}
generator.seed = 3
eos = ideal
eos.gamma = 1.4
kernel = wendland_c4
sph.eta = 1.5
boundary.periodic_x = yes
boundary.periodic_y = yes
"""


def sedov_errors(sph, amplitude):
    cfg = sph.config(SEDOV.format(a=amplitude))
    sim = sph.simulation(cfg)
    wall = sph.evolve(sim, 0.1)
    assert sph.healthy(sim)
    r = np.linalg.norm(sim.p.x, axis=1)
    edges = np.linspace(0.0, 0.5, 49)
    which = np.digitize(r, edges) - 1
    prof = np.array([sim.p.rho[which == i].mean() if np.any(which == i) else 0.0 for i in range(48)])
    r_s = float(0.5 * (edges[1:] + edges[:-1])[prof.argmax()])
    exact_r = sedov.shock_radius(sim.t, 1.0, 1.0, 1.4, 2)
    gen = cfg.component("generator")
    gen.generate(cfg)
    exact, _ = gen.exact(cfg, sim.p.x, sim.t)
    return {"radius_error": (r_s - exact_r) / exact_r,
            "l1_rho_behind": l1_error(sim.p.rho, exact["rho"], mask=r < exact_r), "run_seconds": wall}


@pytest.mark.slow
def test_sedov_2d_from_a_random_lattice(sph, record):
    lattice = sedov_errors(sph, 0.0)
    random = sedov_errors(sph, 0.3)
    record("Sedov 2D 48^2 lattice", **lattice)
    record("Sedov 2D 48^2 jitter 0.3", **random)
    assert abs(random["radius_error"]) < 0.05
    assert random["l1_rho_behind"] < 1.5 * lattice["l1_rho_behind"]


SOD = """\
dimension = 2
generator = sodtube
generator.sodtest_num = 1
generator.lattice_nx = 150
generator.box_width = 0.7
kernel = wendland_c4
sph.eta = 1.5
eos = ideal
eos.gamma = 1.4
boundary.periodic_x = yes
boundary.periodic_y = yes
"""


def sod_l1(sph, amplitude):
    cfg = sph.config(SOD)
    particles, box = initial_particles(cfg)
    if amplitude:
        rng = np.random.default_rng(5)
        spacing = (particles.m / particles.rho) ** 0.5
        x = particles.x + amplitude * spacing[:, None] * rng.uniform(-1, 1, particles.x.shape)
        lo, hi = box
        particles.x = lo + np.mod(x - lo, hi - lo)
    sim = sph.simulation(cfg, particles, box)
    wall = sph.evolve(sim, 0.2)
    assert sph.healthy(sim)
    gen = cfg.component("generator")
    gen.generate(cfg)
    exact, mask = gen.exact(cfg, sim.p.x, sim.t)
    return {"l1_rho": l1_error(sim.p.rho, exact["rho"], mask=mask), "run_seconds": wall}


@pytest.mark.slow
def test_sod_2d_from_a_random_lattice(sph, record):
    lattice = sod_l1(sph, 0.0)
    random = sod_l1(sph, 0.3)
    record("Sod 2D lattice_nx 150 (width 0.7) lattice", **lattice)
    record("Sod 2D lattice_nx 150 jitter 0.3", **random)
    assert random["l1_rho"] < 1.5 * lattice["l1_rho"]
