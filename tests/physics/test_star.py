"""The paper's star test (sec. 3.2): the polytrope oscillates in its fundamental radial mode.

Gamma = 5/3, K = 1e12, rho_c = 5.2e6 (CGS); thermokinetic SPH with FMM self-gravity and
kernel softening.  The lattice's truncation error sets the star oscillating; the period
of E_grav(t) (damped-sinusoid fit after the first 3 s of settling) is compared with the
linear adiabatic fundamental mode (``flecsph.analytic.stars``: 7.754 s; the paper: 7.75 s).
Structure (R = 4793 km, M = 0.201 Msun) is tested in tests/unit/test_stars.py.

Measured (``benchmarks/star.py``, 3.1 periods, theta 0.5): 15012 particles, order 0
(the paper's set-up): 7.986 s (+3.0%), energy drift 9.4e-3 of |E_grav|, momentum 2.5e-15,
angular momentum 7.0e-16; 4010 particles, order 2: 7.964 s (+2.7%), energy 2.7e-6,
angular momentum 1.1e-2 (the quadrupole's torque error against a star at rest); 4010
particles, order 0: 8.175 s (+5.4%), energy 1.25e-2 (the 5% force error of eq. 9 heats
the star).  So the period test runs the quadrupole, and the conservation test order 0.
"""

import pytest

from flecsph.drivers.bench_gravity import STAR_PERIOD, star_run

pytestmark = pytest.mark.slow


def _report(what, row):
    print(f"\nstar, {what}, {row['n']} particles, {row['steps']} steps: period {row['period']:.3f} "
          f"+- {row['period_error']:.3f} s ({100 * row['period_rel_diff']:+.2f}% from the LAWE "
          f"{row['exact_period']:.3f} s); energy drift {row['energy_drift']:.2e}; "
          f"momentum {row['momentum_drift']:.1e}, angular momentum {row['angular_momentum_drift']:.1e}")


def test_fundamental_period(tmp_path):
    row = star_run(4000, theta=0.5, order=2, t_end=3.1 * STAR_PERIOD, directory=tmp_path)
    _report("quadrupole", row)
    assert abs(row["period_rel_diff"]) < 0.05
    assert row["amplitude"] > 1e-4  # a real oscillation of E_grav / |E_grav(0)|
    assert abs(row["energy_drift"]) < 1e-4
    assert row["momentum_drift"] < 1e-10


def test_momenta_conserved_to_round_off_with_the_papers_fmm(tmp_path):
    row = star_run(2000, theta=0.5, order=0, t_end=1.0 * STAR_PERIOD, directory=tmp_path,
                   fit_from=0.0)
    _report("order 0", row)
    assert row["momentum_drift"] < 1e-10
    assert row["angular_momentum_drift"] < 1e-10
