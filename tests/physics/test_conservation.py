"""Linear and angular momentum are conserved to round-off without external forces.

The pair forces are exactly antisymmetric and central (along r_ab), so total
linear momentum and, without periodic images, angular momentum change only by
rounding: the issue asks for 1e-12 relative.  Energy is recorded.
"""

import numpy as np
import pytest

from flecsph.testing.conservation import angular_momentum, momentum_error

BLAST = """\
dimension = 2
generator = sedov
generator.lattice_nx = 24
generator.domain_type = 1
generator.sedov_blast_radius = 3.0
generator.lattice_perturbation_amplitude = 0.1
formulation = {formulation}
viscosity = monaghan
time.final_time = 0.03
"""


@pytest.mark.parametrize("formulation", ["standard", "thermokinetic"])
def test_momenta_conserved_in_a_2d_blast(simulate, formulation):
    sim, run = simulate(BLAST.format(formulation=formulation))
    p = sim.p
    assert sim.step >= 10  # a few dozen kicks: enough for round-off to show
    assert momentum_error(p) < 1e-12
    L = angular_momentum(p)
    scale = float((p.m * np.linalg.norm(p.x, axis=1) * np.linalg.norm(p.v, axis=1)).sum())
    assert abs(L[0]) / scale < 1e-12
    table = np.loadtxt(run.scalar_path)
    drift = abs(table[-1, 6] - table[0, 6]) / table[0, 6]
    print(f"{formulation}: momentum {momentum_error(p):.2e}, angular {abs(L[0]) / scale:.2e}, "
          f"energy drift {drift:.2e} over {sim.step} steps")
    if formulation == "thermokinetic":
        assert drift < 1e-12  # total energy is a pair-antisymmetric sum too


@pytest.mark.parametrize("formulation", ["standard", "thermokinetic"])
def test_a_uniformly_accelerated_gas_keeps_its_internal_energy(formulation):
    """A uniform periodic gas in uniform gravity falls as a whole: nothing compresses
    it, so u stays constant and v = -g t.  In the total-energy formulation the work
    of the external force must enter de/dt (eq. 7 with a body force); without it
    u = e - v^2/2 fell by (g t)^2 / 2 and went negative within a few steps."""
    from flecsph.core.config import load_config
    from flecsph.core.particles import Particles
    from flecsph.drivers.hydro import HydroSimulation

    g = 100.0
    cfg = load_config(text=f"dimension = 2\neos = ideal\neos.gamma = 1.4\nformulation = {formulation}\n"
                           "boundary.periodic_x = yes\nboundary.periodic_y = yes\n"
                           f"force = uniform_gravity\nforce.uniform_gravity.g = {g}\n")
    k = 16
    s = 1.0 / k
    gx, gy = np.meshgrid((np.arange(k) + 0.5) * s, (np.arange(k) + 0.5) * s)
    p = Particles(k * k, 2)
    p.x = np.stack([gx.ravel(), gy.ravel()], axis=1)
    p.m = np.full(k * k, s * s)
    p.rho = np.ones(k * k)
    p.u = np.ones(k * k)
    p.v = np.zeros((k * k, 2))
    p.h = np.full(k * k, cfg.sph.eta * cfg.component("kernel").width(2) * s)
    sim = HydroSimulation(cfg, p, box=(np.zeros(2), np.ones(2)), parallel=False)
    sim.initialise()
    for _ in range(20):
        sim.advance(sim.next_dt([1.0]))
    assert sim.t > 0.05
    assert np.allclose(sim.p.u, 1.0, rtol=1e-10, atol=0), (sim.p.u.min(), sim.p.u.max())
    assert np.allclose(sim.p.v[:, 1], -g * sim.t, rtol=1e-10, atol=0)
    assert np.allclose(sim.p.v[:, 0], 0.0, atol=1e-10 * g * sim.t)
