"""A 1:1000 contact discontinuity in pressure equilibrium (1D, periodic).

400 equally spaced particles in the unit box: the central half has rho = 1,
the rest rho = 1e-3 (masses differ by 1000), P = 1 everywhere, gamma 5/3, at
rest.  u is set from the *SPH* density of the initial particles,
``u = P / ((gamma - 1) rho_SPH)``, so the initial pressure is exactly uniform
in the SPH sense (otherwise the density smoothed over h against a sharp u
makes a pressure blip of order the contrast).  The run lasts t = 0.01: about
2.5 sound-crossing times of the kernel (h / c) in the dense gas and 80 in the
light gas.

The spurious velocity is max |v| over particles and time, in units of the
sound speed of the dense gas (c = 1.29, the stricter) and of the light gas
(40.8).  It comes from the zeroth-order error of the standard SPH force at a
contact between unequal masses (sum_j m_j (1/rho_i^2 + 1/rho_j^2) grad W is
not zero for a light particle next to dense ones), the known weakness that
equal-mass set-ups avoid; it is a transient of the first kernel crossing of
the light gas, and the run stays bounded after it.  Measured (cubic spline,
eta 1.2, Monaghan, grad-h): 4.5 c_dense = 0.14 c_light with
``formulation.conductivity = 1`` and the same without (the conductivity acts
on u, whose pressure is already uniform; it halves the time step through its
signal speed).
"""

import numpy as np
import pytest

from flecsph.core.particles import Particles

TEXT = """\
dimension = 1
kernel = cubic_spline
sph.eta = 1.2
eos = ideal
eos.gamma = 1.6666666666666667
viscosity = monaghan
formulation.conductivity = {conductivity}
boundary.periodic_x = yes
"""
GAMMA = 5.0 / 3.0
N = 400
RATIO = 1000.0
T_END = 0.01


def contact(sph, conductivity):
    cfg = sph.config(TEXT.format(conductivity=conductivity))
    s = 1.0 / N
    x = (np.arange(N) + 0.5) * s
    rho = np.where((x > 0.25) & (x < 0.75), 1.0, 1.0 / RATIO)

    def particles(u):
        p = Particles(N, 1)
        p.x = x[:, None].copy()
        p.m = rho * s
        p.rho = rho.copy()
        p.v = np.zeros((N, 1))
        p.u = u
        p.h = np.full(N, cfg.sph.eta * cfg.component("kernel").width(1) * s)
        return p

    box = (np.zeros(1), np.ones(1))
    probe = sph.simulation(cfg, particles(1.0 / ((GAMMA - 1.0) * rho)), box=box)
    probe.initialise()  # the SPH density of the initial particles
    u = 1.0 / ((GAMMA - 1.0) * probe.p.rho)
    order = np.argsort(probe.p.x[:, 0])  # the probe sorted its particles along the curve
    u_sorted = np.empty(N)
    u_sorted[np.argsort(x)] = u[order]
    return sph.simulation(cfg, particles(u_sorted), box=box)


def spurious_velocity(sph, conductivity):
    sim = contact(sph, conductivity)
    vmax = [0.0]

    def every(sim):
        vmax[0] = max(vmax[0], float(np.abs(sim.p.v).max()))

    wall = sph.evolve(sim, T_END, every)
    assert sph.healthy(sim)
    c_dense = np.sqrt(GAMMA * 1.0 / 1.0)
    c_light = np.sqrt(GAMMA * 1.0 * RATIO)
    return {"v_over_c_dense": vmax[0] / c_dense, "v_over_c_light": vmax[0] / c_light,
            "final_over_c_dense": float(np.abs(sim.p.v).max()) / c_dense,
            "steps": sim.step, "run_seconds": wall}


@pytest.mark.slow
def test_contact_1_to_1000_spurious_velocity(sph, record):
    on = spurious_velocity(sph, 1.0)
    record("contact 1:1000, conductivity 1", **on)
    off = spurious_velocity(sph, 0.0)
    record("contact 1:1000, conductivity 0", **off)
    # measured 4.50 c_dense (0.142 c_light) with, 4.49 (0.142) without
    assert on["v_over_c_dense"] < 6.0
    assert on["v_over_c_light"] < 0.2
    assert off["v_over_c_light"] < 0.2
