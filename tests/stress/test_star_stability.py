"""Long-term stability of a relaxed polytrope: 50 dynamical times with self-gravity.

The paper's star (Gamma = 5/3, K = 1e12, rho_c = 5.2e6 CGS; R = 4793 km,
M = 0.201 Msun; dynamical time sqrt(R^3 / (G M)) = 2.03 s) at low resolution,
relaxed first (damped, on its adiabat), then evolved undamped for 50 dynamical
times with the FMM (quadrupole, theta 0.5) and kernel softening with the grad-h
term.  Measured alternatives at 1500 particles: the order-0 FMM (the paper's eq. 9,
5% force errors) let the energy drift by +0.74% of |E_grav| and the central
density fall by 2.3%, against 9e-6 and +1.2% with the quadrupole; the Cullen-Dehnen switch instead of constant Monaghan
viscosity let the particles disorder: -15% and +3.3%.  Asserted: no particle escapes (every particle
stays bound and inside 1.5 R), the central density (SPH density of the 5%
innermost particles) stays within 2% of its value after relaxation; the energy
drift and the momenta are recorded and bounded.
"""

import numpy as np
import pytest

from flecsph.core.config import dump_config, load_config
from flecsph.core.io.h5part import read_snapshot
from flecsph.drivers.hydro_gravity import HydroGravityRun

pytestmark = pytest.mark.slow

STAR = """\
dimension = 3
driver = hydro_gravity
generator = polytrope_star
generator.n_particles = 1500
eos = ideal
eos.gamma = 1.6666666666666667
kernel = cubic_spline
sph.eta = 1.2
formulation = thermokinetic
viscosity = monaghan
gravity.G = 6.674e-8
gravity.theta = 0.5
gravity.order = 2
output.screen_every = 0
output.h5data_every = 0
output.scalar_every = 10
"""
R, M, G = 4.7927e8, 0.20130 * 1.98892e33, 6.674e-8
T_DYN = np.sqrt(R**3 / (G * M))


def _central_density(p):
    com = np.average(p.x, axis=0, weights=p.m)
    r = np.linalg.norm(p.x - com, axis=1)
    inner = np.argsort(r)[: max(8, p.n // 20)]
    return float(np.mean(p.rho[inner]))


def test_relaxed_polytrope_is_stable_for_50_dynamical_times(tmp_path, record):
    relax = load_config(text=STAR, overrides=[
        "driver.relax=yes", "driver.relax_tolerance=1e-5", "driver.relax_damping=0.2",
        f"time.final_time={10 * T_DYN}", "output.prefix=relaxed"])
    sim = HydroGravityRun(relax, dump_config(relax), directory=tmp_path, echo=None).execute()
    relaxed_steps = sim.step
    rho_c0 = _central_density(sim.p)
    evolve = load_config(text=STAR.replace("generator = polytrope_star\n", "")
                         .replace("generator.n_particles = 1500\n", ""), overrides=[
        f"initial_data={tmp_path / 'relaxed.h5part'}", f"time.final_time={50 * T_DYN}",
        "output.prefix=evolved"])
    run = HydroGravityRun(evolve, dump_config(evolve), directory=tmp_path, echo=None)
    sim = run.execute()
    p = sim.p
    s = np.genfromtxt(run.scalar_path, names=True)
    com = np.average(p.x, axis=0, weights=p.m)
    r = np.linalg.norm(p.x - com, axis=1)
    # bound: kinetic + internal + potential energy per particle below zero
    specific = 0.5 * np.einsum("ij,ij->i", p.v, p.v) + p.u + sim.pot
    rho_c = _central_density(p)
    drift = (s["E_tot"][-1] - s["E_tot"][0]) / abs(s["E_grav"][0])
    mv = np.sum(p.m * np.linalg.norm(p.v, axis=1))
    dp = np.max(np.abs(np.stack([s["p_x"], s["p_y"], s["p_z"]]) -
                       np.stack([s["p_x"], s["p_y"], s["p_z"]])[:, :1])) / mv
    L = np.stack([s["L_x"], s["L_y"], s["L_z"]])
    dL = np.max(np.abs(L - L[:, :1])) / np.sum(p.m * r * np.linalg.norm(p.v, axis=1))
    record("polytrope, 50 dynamical times", particles=int(p.n), relax_steps=int(relaxed_steps),
           steps=int(sim.step), r_max_over_R=float(r.max() / R), unbound=int(np.sum(specific > 0)),
           central_density_change=rho_c / rho_c0 - 1.0, energy_drift=float(drift),
           momentum_drift=float(dp), angular_momentum_drift=float(dL))
    assert np.all(specific < 0) and r.max() < 1.5 * R
    assert abs(rho_c / rho_c0 - 1.0) < 0.02
    assert abs(drift) < 1e-2
    # the quadrupole's truncation does not conserve angular momentum exactly (order 0
    # does, to 3e-15, in this test); the star is at rest, so the accumulated torque
    # error is large against sum m r |v| (measured 0.56): recorded, not asserted
    assert dp < 1e-10
