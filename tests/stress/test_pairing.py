"""Pairing (tensile) stability: a noisy uniform periodic 3D box at 60, 120 and 200 neighbours.

Gas at rest (rho = 1, c_s = 1, gamma 5/3, Monaghan viscosity) on a 14^3 cubic
lattice in the unit box, each particle moved by a uniform random offset of up
to 0.1 spacings per axis, so the closest pair starts at 0.80 spacings.  eta is
set so that 4/3 pi (eta C)^3 = 60, 120, 200 (C the kernel's width), and the
box evolves for 1.5 sound-crossing times of the box (about 7 of the kernel at
200 neighbours).  The measure is the minimum pair separation (periodic) over
the mean spacing s, over time and at the end.

The Wendland kernels have positive Fourier transforms and do not pair at any
neighbour number (Dehnen & Aly 2012): their closest pair moves *apart* from
the initial 0.80 s as the noise relaxes (measured at the end: C4 0.96, 0.92,
0.89 s at 60, 120, 200 neighbours, C2 0.89 and C6 0.91 at 200; the minimum over
time is the initial pair, 0.805-0.808 s).  The cubic spline's closest pair
falls to 0.63, 0.55, 0.67 s (60, 120, 200), the onset of pairing (at 16^3 and
t = 2: 0.51, 0.37, 0.51); it needs longer to collapse fully, so its bound
below is the contrast with the Wendland kernels at 120 and 200 neighbours.
About 75 s for the eight runs on one thread.
"""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from flecsph.core.particles import Particles

N1 = 14
T_END = 1.5
JITTER = 0.1
TEXT = """\
dimension = 3
kernel = {kernel}
sph.eta = {eta}
eos = ideal
eos.gamma = 1.6666666666666667
viscosity = monaghan
boundary.periodic_x = yes
boundary.periodic_y = yes
boundary.periodic_z = yes
"""


def noisy_box(sph, kernel, neighbours):
    cfg = sph.config(TEXT.format(kernel=kernel, eta=1.5))
    width = cfg.component("kernel").width(3)
    eta = (3 * neighbours / (4 * math.pi)) ** (1 / 3) / width
    cfg = sph.config(TEXT.format(kernel=kernel, eta=eta))
    rng = np.random.default_rng(7)
    s = 1.0 / N1
    g = (np.arange(N1) + 0.5) * s
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    x = np.mod(x + rng.uniform(-JITTER * s, JITTER * s, x.shape), 1.0)
    p = Particles(len(x), 3)
    p.x = x
    p.m = np.full(p.n, 1.0 / p.n)
    p.rho = np.ones(p.n)
    gamma = 5.0 / 3.0
    p.u = np.full(p.n, 1.0 / (gamma * (gamma - 1.0)))  # c_s = 1
    p.v = np.zeros((p.n, 3))
    p.h = np.full(p.n, eta * width * s)
    return cfg, p, eta, s


def min_separation(x, s):
    d, _ = cKDTree(x, boxsize=1.0).query(x, k=2)
    return float(d[:, 1].min() / s)


def run_box(sph, kernel, neighbours):
    cfg, p, eta, s = noisy_box(sph, kernel, neighbours)
    sim = sph.simulation(cfg, p, box=(np.zeros(3), np.ones(3)))
    seen = []

    def every(sim):
        if sim.step % 10 == 0:
            seen.append(min_separation(sim.p.x, s))

    wall = sph.evolve(sim, T_END, every)
    return {"eta": eta, "final": min_separation(sim.p.x, s), "over_time": min(seen),
            "listed": float(np.diff(sim.neighbours[0]).mean()), "steps": sim.step, "wall": wall}


@pytest.mark.slow
@pytest.mark.parametrize("neighbours", [60, 120, 200])
@pytest.mark.parametrize("kernel", ["wendland_c4", "cubic_spline"])
def test_pairing(kernel, neighbours, sph, record):
    r = run_box(sph, kernel, neighbours)
    record(f"pairing {kernel} {neighbours} neighbours", eta=r["eta"], listed=r["listed"],
           min_sep_final=r["final"], min_sep_over_time=r["over_time"], steps=r["steps"],
           run_seconds=r["wall"])
    if kernel.startswith("wendland"):
        # no pair closer than the initial noise put them (0.80 s), ever; measured
        # 0.80 over time (the initial pair) and 0.90-0.96 at the end
        assert r["over_time"] > 0.78
        assert r["final"] > 0.85
    else:
        # the cubic spline's pairs close in: measured 0.63, 0.55, 0.67 s at the end
        # at 60, 120, 200 neighbours, against Wendland C4's 0.96, 0.92, 0.89
        if neighbours >= 120:
            assert r["final"] < 0.75


@pytest.mark.slow
@pytest.mark.parametrize("kernel", ["wendland_c2", "wendland_c6"])
def test_other_wendland_kernels_do_not_pair_at_200_neighbours(kernel, sph, record):
    r = run_box(sph, kernel, 200)
    record(f"pairing {kernel} 200 neighbours", eta=r["eta"], min_sep_final=r["final"],
           min_sep_over_time=r["over_time"], run_seconds=r["wall"])
    assert r["over_time"] > 0.78 and r["final"] > 0.85
