"""Time-step robustness: time.cfl_factor swept up to instability on a Sod tube, per formulation.

1D Sod test 1 (lattice_nx 800, cubic spline, eta 1.2, Monaghan) to t = 0.2 at
Courant factors up to 2.0 (the schema's bound).  A factor counts as stable
when the run ends without a failure (NaN, negative u, h diverging, dt below its
floor) *and* its L1(rho) is within 1.5x of the run at the smallest factor
(an integration that survives but is garbage is not stable).  The largest
stable factor below the first unstable one is reported; the default 0.3 must
be stable with a margin of at least 2x.
"""

import pytest

from flecsph.analytic.norms import l1_error
from flecsph.core.errors import FlecsphError

SOD = """\
dimension = 1
generator = sodtube
generator.sodtest_num = 1
generator.lattice_nx = 800
kernel = cubic_spline
sph.eta = 1.2
eos = ideal
eos.gamma = 1.4
viscosity = monaghan
boundary.periodic_x = yes
"""
FACTORS = (0.15, 0.3, 0.45, 0.6, 0.7, 0.8, 1.0, 1.25, 1.5, 1.75, 2.0)


def sod_l1(sph, formulation, cfl):
    cfg = sph.config(SOD, f"formulation={formulation}", f"time.cfl_factor={cfl}")
    sim = sph.simulation(cfg)
    try:
        sph.evolve(sim, 0.2, max_steps=100_000)
    except FlecsphError as exc:
        return float("inf"), str(exc)[:90], sim.step
    if not sph.healthy(sim):
        return float("inf"), "unhealthy", sim.step
    gen = cfg.component("generator")
    gen.generate(cfg)
    exact, mask = gen.exact(cfg, sim.p.x, sim.t)
    return l1_error(sim.p.rho, exact["rho"], mask=mask), "ok", sim.step


@pytest.mark.slow
@pytest.mark.parametrize("formulation", ["standard", "thermokinetic"])
def test_cfl_sweep(formulation, sph, record):
    reference, _, _ = sod_l1(sph, formulation, FACTORS[0])
    largest, first_unstable, seen = None, None, {}
    for cfl in FACTORS[1:]:
        err, status, steps = sod_l1(sph, formulation, cfl)
        seen[cfl] = (err, status, steps)
        if err <= 1.5 * reference:
            largest = cfl
        else:
            first_unstable = cfl
            break
    record(f"CFL sweep ({formulation})", reference_l1_rho=reference, largest_stable=largest,
           first_unstable=first_unstable if first_unstable is not None else "none up to 2.0",
           **{f"l1_rho at {c}": f"{v[0]:.3e} ({v[1]}, {v[2]} steps)" for c, v in seen.items()})
    assert largest is not None and largest >= 0.6  # the default 0.3 with a 2x margin
    err, status, _ = seen[0.3]
    assert status == "ok" and err <= 1.1 * reference  # the default is as accurate as half of it
