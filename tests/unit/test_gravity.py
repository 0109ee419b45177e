"""The FMM self-gravity (core/gravity.py) against exact sums and analytic fields.

Tolerances: "round-off" comparisons are against sums of ~N terms in float64, so
1e-12 relative; sampled (statistical) comparisons state the scatter measured over
seeds (std) and allow about 3 std at the fixed seed used.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import quad

from flecsph.core import gravity as grav
from flecsph.core.tree import build_tree
from flecsph.plugins.kernels.cubic_spline import CubicSpline
from flecsph.plugins.kernels.wendland import WendlandC4

ORDERS = (0, 1, 2, 3)
THETAS = (0.3, 0.5, 0.7, 1.0)


def uniform_sphere(N, seed, R=1.0):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(N, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    return R * rng.random(N)[:, None] ** (1.0 / 3.0) * v


def plummer(N, seed, a=1.0):
    rng = np.random.default_rng(seed)
    u = rng.random(N)
    r = a / np.sqrt(u ** (-2.0 / 3.0) - 1.0)
    v = rng.normal(size=(N, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    return r[:, None] * v, r


def rel_err(acc, ref):
    return np.linalg.norm(acc - ref, axis=1) / np.linalg.norm(ref, axis=1)


def momentum_ratio(mass, acc):
    return (np.linalg.norm((mass[:, None] * acc).sum(axis=0))
            / (mass * np.linalg.norm(acc, axis=1)).sum())


@pytest.fixture(scope="module")
def blob():
    """A clumpy, unequal-mass set: a Gaussian blob plus a small dense satellite."""
    rng = np.random.default_rng(3)
    pos = np.concatenate([rng.normal(size=(1700, 3)),
                          0.05 * rng.normal(size=(300, 3)) + [2.0, 0.5, -1.0]])
    mass = rng.uniform(0.5, 2.0, pos.shape[0])
    tree = build_tree(pos, mass, None, bucket_size=8)
    return tree, grav.gravity_direct(tree.pos, tree.mass)


@pytest.fixture(scope="module")
def plummer_tree():
    pos, _ = plummer(3000, 11)
    tree = build_tree(pos, np.full(3000, 1.0 / 3000), None, bucket_size=8)
    return tree, grav.gravity_direct(tree.pos, tree.mass)


@pytest.fixture(scope="module")
def cube_tree():
    pos = np.random.default_rng(12).random((3000, 3))
    tree = build_tree(pos, np.full(3000, 1.0 / 3000), None, bucket_size=8)
    return tree, grav.gravity_direct(tree.pos, tree.mass)


# -- exactness -------------------------------------------------------------------

@pytest.mark.parametrize("order", ORDERS)
def test_theta_zero_is_the_direct_sum(blob, order):
    """theta = 0 accepts no cell pair: every interaction is P2P, the exact sum."""
    tree, ref = blob
    res = grav.gravity(tree, theta=0.0, order=order)
    assert res.n_cell_cell == 0
    N = tree.n_particles
    assert res.n_p2p == N * (N - 1) // 2
    assert rel_err(res.acc, ref.acc).max() < 1e-12
    assert np.abs(res.pot / ref.pot - 1).max() < 1e-12
    assert abs(res.potential_energy / ref.potential_energy - 1) < 1e-12


def test_two_particles_exact():
    """Two point masses: |a_1| = G m_2 / r^2 towards 2, pot_1 = -G m_2 / r."""
    pos = np.array([[0.1, 0.2, 0.3], [1.1, -0.8, 0.8]])
    mass = np.array([2.0, 3.0])
    G = 6.5
    d = pos[1] - pos[0]
    r = np.linalg.norm(d)
    for res in (grav.gravity_direct(pos, mass, G=G),
                grav.gravity_particles(pos, mass, theta=0.7, order=2, G=G)):
        np.testing.assert_allclose(res.acc[0], G * mass[1] * d / r**3, rtol=1e-14)
        np.testing.assert_allclose(res.acc[1], -G * mass[0] * d / r**3, rtol=1e-14)
        np.testing.assert_allclose(res.pot, [-G * mass[1] / r, -G * mass[0] / r], rtol=1e-14)
        assert res.potential_energy == pytest.approx(-G * 6.0 / r, rel=1e-14)



@pytest.mark.parametrize("N", [1, 2, 3, 17, 65])
def test_coincident_particles_and_awkward_sizes(N):
    """The vectorised P2P rows (masked inside a leaf) at awkward sizes, with every
    particle doubled at the same position: twins exert nothing on each other (as in
    the direct sum), no inf/NaN, and theta = 0 is the exact sum to round-off."""
    rng = np.random.default_rng(N)
    pos = rng.normal(size=(N, 3))
    pos = np.concatenate([pos, pos])
    mass = rng.uniform(0.5, 2.0, 2 * N)
    tree = build_tree(pos, mass, None, bucket_size=4)
    ref = grav.gravity_direct(tree.pos, tree.mass)
    res = grav.gravity(tree, theta=0.0, order=2, ncrit=5)
    assert np.isfinite(res.acc).all() and np.isfinite(res.pot).all()
    scale = np.abs(ref.acc).max() if N > 1 else 1.0
    assert np.abs(res.acc - ref.acc).max() <= 1e-12 * scale
    np.testing.assert_allclose(res.pot, ref.pot, rtol=1e-12, atol=0.0)

# -- the direct sum against analytic fields ------------------------------------------

def test_direct_uniform_sphere_interior_field():
    """Inside a uniform sphere a = -G M r / R^3: least-squares slope of -a_r against r
    over 0.2 < r/R < 0.8 is G M / R^3 = 1 (scatter over seeds 0.03 at N = 4000)."""
    N = 4000
    pos = uniform_sphere(N, 0)
    res = grav.gravity_direct(pos, np.full(N, 1.0 / N))
    r = np.linalg.norm(pos, axis=1)
    a_r = -(res.acc * pos).sum(axis=1) / r
    sel = (r > 0.2) & (r < 0.8)
    slope = np.sum(a_r[sel] * r[sel]) / np.sum(r[sel] ** 2)
    assert slope == pytest.approx(1.0, abs=0.1)


def test_direct_plummer_potential():
    """Plummer sphere: phi = -G M / sqrt(r^2 + a^2); median relative deviation of the
    sampled potential 0.006-0.009 over seeds at N = 4000."""
    N = 4000
    pos, r = plummer(N, 1)
    res = grav.gravity_direct(pos, np.full(N, 1.0 / N))
    dev = np.abs(res.pot * np.sqrt(r**2 + 1.0) + 1.0)
    assert np.median(dev) < 0.02


def test_potential_energy_uniform_sphere():
    """E[W] = -3 G M^2 (1 - 1/N) / (5 R) for N independent uniform points (the mean of
    1/r_ij over a uniform ball is 6/(5R)); sampled scatter 0.006 at N = 4000."""
    N = 4000
    tree = build_tree(uniform_sphere(N, 2), np.full(N, 1.0 / N), None, bucket_size=8)
    expected = -0.6 * (1.0 - 1.0 / N)
    direct = grav.gravity_direct(tree.pos, tree.mass).potential_energy
    assert direct == pytest.approx(expected, rel=0.02)
    for order in ORDERS:
        fmm = grav.gravity(tree, theta=0.5, order=order).potential_energy
        assert fmm == pytest.approx(direct, rel=1e-3)


# -- kernel softening ------------------------------------------------------------------

def enclosed_mass(kernel, q):
    sigma = kernel.normalisation(3)
    f = lambda s: 4 * np.pi * s * s * sigma * kernel.shape(s, kernel.args())  # noqa: E731
    return quad(f, 0.0, q, points=[0.5] if q > 0.5 else None, epsabs=1e-14, epsrel=1e-13)[0]


def softened_psi(kernel, q):
    """psi(q) = M(q)/q + int_q^1 4 pi s sigma f(s) ds: phi = -G m psi / h."""
    sigma = kernel.normalisation(3)
    f = lambda s: 4 * np.pi * s * sigma * kernel.shape(s, kernel.args())  # noqa: E731
    return enclosed_mass(kernel, q) / q + quad(f, q, 1.0, epsabs=1e-14, epsrel=1e-13)[0]


@pytest.mark.parametrize("kernel", [CubicSpline(), WendlandC4()], ids=lambda k: k.name)
def test_kernel_softened_pair(kernel):
    """One particle on another at r = q h: a = -G m M(q) / r^2 (M by quadrature here,
    tabulated in gravity.py), phi = -G m psi(q) / h; Newtonian for r >= h."""
    h = 0.7
    m = 1.3
    table = grav.softening_table(kernel)
    assert table.mass[-1] == pytest.approx(1.0, abs=1e-12)
    for q in (0.01, 0.2, 0.5, 0.61, 0.9, 0.999, 1.0, 1.5, 3.0):
        r = q * h
        pos = np.array([[0.0, 0.0, 0.0], [r, 0.0, 0.0]])
        res = grav.gravity_direct(pos, [m, m], [h, h], softening="kernel", kernel=kernel)
        M = enclosed_mass(kernel, q) if q < 1 else 1.0
        psi = softened_psi(kernel, q) if q < 1 else 1.0 / q
        assert res.acc[1, 0] == pytest.approx(-m * M / r**2, rel=1e-9)
        assert res.acc[0, 0] == -res.acc[1, 0]
        assert res.pot[1] == pytest.approx(-m * psi / h, rel=1e-9)
        if q >= 1.0:
            assert res.acc[1, 0] == pytest.approx(-m / r**2, rel=1e-15)
    # unequal h: the mean of the two softened forces (Price & Monaghan 2007)
    pos = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]])
    res = grav.gravity_direct(pos, [1.0, 1.0], [0.5, 1.0], softening="kernel", kernel=kernel)
    expect = -0.5 * (enclosed_mass(kernel, 0.6) + enclosed_mass(kernel, 0.3)) / 0.09
    assert res.acc[1, 0] == pytest.approx(expect, rel=1e-9)
    assert res.acc[0, 0] == -res.acc[1, 0]


def test_kernel_softened_fmm():
    """Softened FMM: theta = 0 is the softened direct sum; theta > 0 stays close to it
    (cell pairs are only accepted beyond every particle's support)."""
    tree = build_tree(*plummer_masses(2000), bucket_size=8)
    ref = grav.gravity_direct(tree.pos, tree.mass, tree.h, softening="kernel",
                              kernel="cubic_spline")
    exact = grav.gravity(tree, theta=0.0, softening="kernel", kernel=CubicSpline)
    assert rel_err(exact.acc, ref.acc).max() < 1e-12
    newton = grav.gravity_direct(tree.pos, tree.mass)
    assert np.median(rel_err(newton.acc, ref.acc)) > 1e-3  # the softening matters here
    for order in ORDERS:
        res = grav.gravity(tree, theta=0.5, order=order, softening="kernel",
                           kernel=CubicSpline())
        # order 0 is first order in theta (measured 2.0e-2 here)
        assert np.median(rel_err(res.acc, ref.acc)) < (5e-2 if order == 0 else 1e-2)
        assert momentum_ratio(tree.mass, res.acc) < 1e-13


def plummer_masses(N):
    pos, r = plummer(N, 4)
    h = 0.3 * np.sqrt(1.0 + r**2)  # larger h outside, as SPH would give
    return pos, np.full(N, 1.0 / N), h


# -- momentum, accuracy, invariance ----------------------------------------------------

@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("theta", THETAS)
def test_momentum_conserved(blob, theta, order):
    """Mutual interactions about centres of mass: sum m a = 0 to round-off."""
    tree, _ = blob
    res = grav.gravity(tree, theta=theta, order=order)
    assert res.n_cell_cell > 0
    assert momentum_ratio(tree.mass, res.acc) < 1e-13


@pytest.mark.parametrize("case", ["plummer_tree", "cube_tree"])
def test_accuracy_improves_with_order_and_theta(case, request):
    """Median error falls with order (truncation O(theta^(order+1))) and with theta.
    The quadrupole gain over the monopole is ~d/r of the accepted pairs, >= 2/theta:
    3x is asserted at theta <= 0.5; at 0.7 it measures 2.4-3x (2x asserted)."""
    tree, ref = request.getfixturevalue(case)
    med = {}
    for order in ORDERS:
        for theta in (0.3, 0.5, 0.7):
            med[order, theta] = np.median(rel_err(
                grav.gravity(tree, theta=theta, order=order).acc, ref.acc))
    for theta in (0.3, 0.5, 0.7):
        assert med[1, theta] * 3.0 < med[0, theta]  # the tidal term: O(theta) -> O(theta^2)
        assert med[2, theta] * (3.0 if theta <= 0.5 else 2.0) < med[1, theta]
        assert med[3, theta] * 1.5 < med[2, theta]
    for order in ORDERS:
        assert med[order, 0.3] < med[order, 0.5] < med[order, 0.7]
    assert med[2, 0.5] < 5e-3  # and the error is small in absolute terms


def test_translation_invariance(blob):
    """Shifting every particle by a power of two (exact in float64) changes neither
    the tree nor, beyond round-off, the accelerations and potentials."""
    tree, _ = blob
    shifted = build_tree(tree.pos + np.array([8.0, -16.0, 4.0]), tree.mass, None,
                         bucket_size=8)
    np.testing.assert_array_equal(shifted.order, np.arange(tree.n_particles))
    for order in ORDERS:
        a = grav.gravity(tree, theta=0.6, order=order)
        b = grav.gravity(shifted, theta=0.6, order=order)
        assert a.n_cell_cell == b.n_cell_cell
        assert rel_err(b.acc, a.acc).max() < 1e-10
        np.testing.assert_allclose(b.pot, a.pot, rtol=1e-12)


def test_caller_order_and_permutation(blob):
    """gravity_particles returns the caller's order: a permuted input gives the
    permuted output."""
    tree, ref = blob
    rng = np.random.default_rng(0)
    perm = rng.permutation(tree.n_particles)
    res = grav.gravity_particles(tree.pos[perm], tree.mass[perm], theta=0.0)
    assert rel_err(res.acc, ref.acc[perm]).max() < 1e-12
    a = grav.gravity_particles(tree.pos, tree.mass, theta=0.5)
    b = grav.gravity_particles(tree.pos[perm], tree.mass[perm], theta=0.5)
    np.testing.assert_allclose(b.acc, a.acc[perm], rtol=1e-12, atol=1e-12 * np.abs(a.acc).max())


def test_parallel_matches_serial_and_is_deterministic():
    N = 20_000  # above PARALLEL_MIN_PARTICLES
    pos, _ = plummer(N, 5)
    tree = build_tree(pos, np.full(N, 1.0 / N), None, bucket_size=8)
    ser = grav.gravity(tree, theta=0.6, order=2, parallel=False)
    par = grav.gravity(tree, theta=0.6, order=2, parallel=True)
    par2 = grav.gravity(tree, theta=0.6, order=2, parallel=True)
    assert rel_err(par.acc, ser.acc).max() < 1e-12
    np.testing.assert_array_equal(par.acc, par2.acc)
    np.testing.assert_array_equal(par.pot, par2.pot)
    assert momentum_ratio(tree.mass, par.acc) < 1e-13


# -- configuration errors and laziness ----------------------------------------------------

def test_errors():
    tree2d = build_tree(np.random.default_rng(0).random((10, 2)))
    with pytest.raises(ValueError, match="3D"):
        grav.gravity(tree2d)
    with pytest.raises(ValueError, match="3D"):
        grav.gravity_direct(np.zeros((4, 2)), np.ones(4))
    tree = build_tree(np.random.default_rng(0).random((10, 3)))
    with pytest.raises(ValueError, match="order"):
        grav.gravity(tree, order=4)
    with pytest.raises(ValueError, match="theta"):
        grav.gravity(tree, theta=-0.1)
    with pytest.raises(ValueError, match="softening"):
        grav.gravity(tree, softening="plummer")
    with pytest.raises(ValueError, match="kernel"):
        grav.gravity(tree, softening="kernel")


def test_not_imported_without_gravity():
    code = ("import sys, flecsph.core.tree, flecsph.core.traversal, flecsph.core.sph;"
            "print('flecsph.core.gravity' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("order", ORDERS)
def test_generated_m2l_is_current(order):
    """The unrolled M2L kernels in gravity.py are the generator's output for the
    current multi-index tables."""
    import inspect

    src = inspect.getsource(getattr(grav, f"_m2l_pair_{order}").py_func)
    assert src == grav._generate_m2l_source(order)


def test_derivative_tensors_of_one_over_r():
    """The McMurchie-Davidson recursion against closed forms of d^a (1/r)."""
    tb = grav._tables(3)
    W = np.empty((tb.P + 1, tb.nC))
    D = np.empty(tb.nC)
    x, y, z = 0.3, -0.7, 1.1
    grav._derivatives(x, y, z, tb.P, tb.nC, tb.deg, tb.rec_dir, tb.rec_p1, tb.rec_p2,
                      tb.rec_c, W, D)
    r = np.sqrt(x * x + y * y + z * z)
    midx = [(i, j, d - i - j) for d in range(tb.P + 1) for i in range(d, -1, -1)
            for j in range(d - i, -1, -1)]
    closed = {(0, 0, 0): 1 / r, (1, 0, 0): -x / r**3, (0, 1, 0): -y / r**3,
              (2, 0, 0): 3 * x * x / r**5 - 1 / r**3, (1, 1, 0): 3 * x * y / r**5,
              (1, 1, 1): -15 * x * y * z / r**7,
              (3, 0, 0): -15 * x**3 / r**7 + 9 * x / r**5,
              (4, 0, 0): 105 * x**4 / r**9 - 90 * x * x / r**7 + 9 / r**5}
    for m, v in closed.items():
        assert D[midx.index(m)] == pytest.approx(v, rel=1e-13)
    # Laplace: the trace of every tensor vanishes (1/r is harmonic)
    lap = D[midx.index((2, 0, 0))] + D[midx.index((0, 2, 0))] + D[midx.index((0, 0, 2))]
    assert abs(lap) < 1e-14 / r**3


@pytest.mark.parametrize("theta", THETAS)
def test_order_zero_conserves_angular_momentum(blob, theta):
    """The paper's eq. 9: one field per cell, along the line of the centres of mass, so
    every interaction is central: the total torque vanishes to round-off (higher orders
    do not have this property: the paper, sec. 3.2)."""
    tree, _ = blob
    torques = {}
    for order in (0, 2):
        res = grav.gravity(tree, theta=theta, order=order)
        torque = np.sum(tree.mass[:, None] * np.cross(tree.pos, res.acc), axis=0)
        scale = np.sum(tree.mass * np.linalg.norm(tree.pos, axis=1) * np.linalg.norm(res.acc, axis=1))
        torques[order] = np.max(np.abs(torque)) / scale
    assert torques[0] < 1e-14
    assert torques[2] > 1e3 * torques[0]  # the test can tell
