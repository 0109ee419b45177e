"""A white-dwarf binary inside the Roche limit merges, keeping its angular momentum.

Two 0.6 Msun zero-temperature white dwarfs (rho_c = 3.3e6 g/cm^3, R = 8.9e8 cm;
1000 particles each, generated, not relaxed) on a corotating circular orbit at
a = 2e9 cm (period 45 s), evolved for 100 s with the order-0 FMM (eq. 9), as
examples/white_dwarf_binary.par does with 20,000 particles.  Facts asserted:
the run ends without NaN or negative energy; angular and linear momentum are
conserved to round-off (every force is a central pair force: SPH, viscosity and
eq. 9's cell-cell fields along the line of centres); the stars merge (their
centres of mass end within a fraction of a stellar radius).

Measured here: 1992 particles, 2105 steps, |dL|/L = 4.0e-15, |dp|/sum m|v| =
1.9e-15, separation 2.0e9 -> 1.5e8 cm (46 s on one thread); the thermokinetic
formulation gives the same trajectory (u = u(rho) for this barotropic EOS, and
both formulations share the momentum equation), so it is not run twice.  The example, 19972
relaxed particles, 4577 steps: |dL|/L = 1.6e-14; the separation falls below
6e8 cm after t = 40 s and oscillates at 1e8-6e8 cm; the remnant's central
density rises from 3.15e6 to 4.0e6.
"""

import numpy as np
import pytest

from flecsph.core.config import dump_config, load_config
from flecsph.drivers.hydro_gravity import HydroGravityRun

pytestmark = pytest.mark.slow

TEXT = """\
dimension = 3
driver = hydro_gravity
generator = wd_binary
generator.rho_c1 = 3.3e6
generator.rho_c2 = 3.3e6
generator.n_particles1 = 1000
generator.n_particles2 = 1000
generator.separation = 2.0e9
generator.corotating = yes
eos = white_dwarf
kernel = cubic_spline
sph.eta = 1.2
formulation = standard
viscosity = monaghan
gravity.G = 6.674e-8
gravity.theta = 0.5
gravity.order = 0
gravity.softening = kernel
time.final_time = 100.0
output.prefix = binary
output.h5data_every = 0
output.scalar_every = 10
output.screen_every = 0
"""
A = 2.0e9
R_STAR = 8.9e8


def test_a_white_dwarf_binary_merges_and_keeps_its_angular_momentum(tmp_path):
    cfg = load_config(text=TEXT)
    run = HydroGravityRun(cfg, dump_config(cfg), directory=tmp_path, echo=None)
    x0 = run.sim.p.x.copy()
    m0 = run.sim.p.m.copy()
    star = np.asarray(run.sim.p.fields["star"]).copy()
    sim = run.execute()
    assert sim.t == pytest.approx(100.0)
    assert np.all(np.isfinite(sim.p.x)) and np.all(sim.p.u >= 0)

    s = np.genfromtxt(tmp_path / "binary.scalars.dat", names=True)
    L = np.array([s["L_x"], s["L_y"], s["L_z"]])
    L0 = np.linalg.norm(L[:, 0])
    dL = np.max(np.linalg.norm(L - L[:, :1], axis=0)) / L0
    m = sim.p.m
    scale = float(np.sum(m * np.linalg.norm(sim.p.v, axis=1)))
    P = np.array([s["p_x"], s["p_y"], s["p_z"]])
    dP = np.max(np.linalg.norm(P - P[:, :1], axis=0)) / scale

    def separation(x, which, m):
        lo = which == which.min()
        c1 = (m[lo, None] * x[lo]).sum(0) / m[lo].sum()
        c2 = (m[~lo, None] * x[~lo]).sum(0) / m[~lo].sum()
        return float(np.linalg.norm(c1 - c2))

    # the particles were re-sorted along the curve: take the star tag along
    star_now = np.asarray(sim.p.fields["star"])
    d0, d1 = separation(x0, star, m0), separation(sim.p.x, star_now, sim.p.m)
    print(f"\nbinary, {sim.p.n} particles, {sim.step} steps: dL/L = {dL:.1e}, "
          f"dp/sum m|v| = {dP:.1e}, separation {d0:.3e} -> {d1:.3e} cm")
    assert d0 == pytest.approx(A, rel=0.01)
    assert d1 < 0.5 * R_STAR  # merged: the two centres of mass inside one star
    assert dL < 1e-10
    assert dP < 1e-10
