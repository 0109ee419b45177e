"""Stars: Lane--Emden, white dwarfs, radial pulsation, and the star and binary generators.

Every assertion compares with an analytic or published value, or with a
conservation law, and states its tolerance: the closed-form Lane--Emden
solutions (n = 0, 1, 5), the tabulated first zeros (Chandrasekhar 1939,
table 4), the paper's star (sec. 3.2: R = 4790 km, M = 0.20 M_sun, period
7.75 s), Chandrasekhar's limits of the white dwarf, Sterne's exact modes of the
homogeneous sphere, and for the generators the total mass, the enclosed-mass
profile, the SPH density and Kepler's orbit.
"""

import math

import numpy as np
import pytest

from flecsph.analytic import lane_emden as le
from flecsph.analytic import stars
from flecsph.core.config import load_config
from flecsph.core.errors import ConfigError

G = 6.674e-8
MSUN = le.SOLAR_MASS
PAPER = dict(gamma=5.0 / 3.0, K=1e12, rho_c=5.2e6)


def config(text: str):
    return load_config(text="dimension = 3\ngravity.G = 6.674e-8\n" + text)


def polytrope_config(extra: str = "", eos: str = "eos = polytrope\neos.K = 1e12"):
    return config(f"generator = polytrope_star\n{eos}\n{extra}\n")


# ---------------------------------------------------------------------------
# Lane--Emden


@pytest.mark.parametrize("n", [0, 1, 5])
def test_lane_emden_matches_the_closed_form_solutions(n):
    """RK4 at dxi = 1e-3 (error O(dxi^4)): 1e-10 on the grid and through the Hermite interpolant."""
    sol = le.solve(n, xi_max=10.0 if n == 5 else None)
    assert np.max(np.abs(sol.theta - le.exact_solution(n, sol.xi))) < 1e-10
    x = np.linspace(0.0, min(sol.xi[-1], 10.0), 777)
    assert np.max(np.abs(sol.theta_at(x) - le.exact_solution(n, x))) < 1e-9
    if n == 0:
        assert sol.xi1 == pytest.approx(math.sqrt(6.0), rel=1e-10)
        assert sol.mass_factor == pytest.approx(6.0**1.5 / 3.0, rel=1e-10)  # xi1^3 / 3
    if n == 1:
        assert sol.xi1 == pytest.approx(math.pi, rel=1e-10)
        assert sol.mass_factor == pytest.approx(math.pi, rel=1e-10)  # -pi^2 theta'(pi) = pi
        mu = np.sin(x) - x * np.cos(x)
        assert np.max(np.abs(sol.mu_at(x) - mu)) < 1e-9
    if n == 5:
        assert sol.xi1 == math.inf


@pytest.mark.parametrize("n, xi1, mass", [(1.5, 3.65375, 2.71406), (3.0, 6.89685, 2.01824)])
def test_lane_emden_first_zero_and_mass_are_the_tabulated_ones(n, xi1, mass):
    """Chandrasekhar (1939) table 4, 6 digits given: agreement to half a unit of the last digit."""
    sol = le.solve(n)
    assert sol.xi1 == pytest.approx(xi1, abs=5e-6)
    assert sol.mass_factor == pytest.approx(mass, abs=5e-6)


def test_the_papers_polytrope_has_its_radius_and_mass():
    """Sec. 3.2: Gamma = 5/3, K = 1e12, rho_c = 5.2e6 (CGS) gives R ~ 4790 km, M ~ 0.20 M_sun (1%)."""
    star = le.polytrope_structure(PAPER["gamma"], PAPER["K"], PAPER["rho_c"], G)
    assert star.R / 1e5 == pytest.approx(4790.0, rel=1e-2)
    assert star.M / MSUN == pytest.approx(0.20, rel=1e-2)
    assert star.enclosed_mass(star.R) == pytest.approx(star.M, rel=1e-13)
    assert star.density(0.0) == pytest.approx(PAPER["rho_c"], rel=1e-13)
    assert star.density(1.01 * star.R) == 0.0


@pytest.mark.parametrize("make", ["polytrope", "white_dwarf"])
def test_profiles_are_in_hydrostatic_equilibrium(make):
    """dP/dr = -G m rho / r^2, by centred differences of the interpolated profile (error ~1e-7 at dr = 1e-4 R)."""
    if make == "polytrope":
        star = le.polytrope_structure(PAPER["gamma"], PAPER["K"], PAPER["rho_c"], G)
    else:
        star = stars.white_dwarf_structure(3e7, G=G)
    r = np.linspace(0.1, 0.9, 9) * star.R
    dr = 1e-4 * star.R
    dPdr = (star.pressure(r + dr) - star.pressure(r - dr)) / (2 * dr)
    rhs = -G * star.enclosed_mass(r) * star.density(r) / r**2
    assert np.max(np.abs(dPdr / rhs - 1.0)) < 1e-6
    # and the inverse of m(r)
    assert np.allclose(star.radius_enclosing(star.enclosed_mass(r)), r, rtol=1e-12)


# ---------------------------------------------------------------------------
# white dwarfs


def test_white_dwarf_constants_are_chandrasekhars():
    """K_nr = 3.16e12 CGS (polytrope EOS docstring); M_Ch = 5.83 Ye^2 M_sun (Chandrasekhar 1939), 0.2%."""
    assert stars.nonrelativistic_K(0.5) == pytest.approx(3.16e12, rel=2e-3)
    assert stars.chandrasekhar_mass(0.5, G) / MSUN == pytest.approx(5.83 * 0.25, rel=2e-3)


def test_a_light_white_dwarf_is_the_n_three_halves_polytrope():
    """Low rho_c: relativistic corrections of order x_F^2 ~ rho_c^(2/3); 2e-3 at rho_c = 100 and falling as rho_c^(2/3)."""
    K = stars.nonrelativistic_K(0.5)
    rel = []
    for rho_c in (10.0, 100.0):
        wd = stars.white_dwarf_structure(rho_c, G=G)
        poly = le.polytrope_structure(5.0 / 3.0, K, rho_c, G)
        assert wd.M < poly.M and wd.R < poly.R  # relativity softens the EOS
        rel.append(1.0 - wd.M / poly.M)
        assert wd.R == pytest.approx(poly.R, rel=2e-3)
    assert rel[1] < 2e-3
    assert rel[0] / rel[1] == pytest.approx(10 ** (-2 / 3), rel=0.05)


def test_white_dwarf_mass_rises_monotonically_to_the_chandrasekhar_mass():
    m_ch = stars.chandrasekhar_mass(0.5, G)
    rho = np.logspace(4, 15, 8)
    masses = np.array([stars.white_dwarf_structure(r, G=G).M for r in rho])
    assert np.all(np.diff(masses) > 0)
    assert np.all(masses < m_ch)
    # the approach is slow (M_Ch - M ~ rho_c^(-2/3)): 0.1% at rho_c = 1e15
    assert masses[-1] == pytest.approx(m_ch, rel=1e-3)
    assert stars.white_dwarf_structure(1e7, G=G).M / MSUN == pytest.approx(0.815, rel=2e-3)


# ---------------------------------------------------------------------------
# radial pulsation


def test_homogeneous_sphere_modes_are_sternes():
    """n = 0: omega_j^2 = (4/3) pi G rho ((j+1)(2j+3) Gamma1 - 4) (Sterne 1937); 1e-6 relative."""
    gamma1 = 5.0 / 3.0
    modes = stars.radial_modes(math.inf, gamma1, modes=2)
    for j, mode in enumerate(modes):
        exact = ((j + 1) * (2 * j + 3) * gamma1 - 4.0) / 3.0  # in units of 4 pi G rho
        assert mode.Omega2 == pytest.approx(exact, rel=1e-6)
        assert mode.nodes == j
    # the fundamental is homologous: zeta constant
    assert np.allclose(modes[0].zeta, 1.0, atol=1e-5)


def test_the_papers_star_pulsates_with_the_papers_period():
    """Sec. 3.2 quotes 7.75 s (Cox 1980, table 8.1); we get 7.754 s: 0.2%."""
    mode = stars.radial_modes(PAPER["gamma"], K=PAPER["K"], rho_c=PAPER["rho_c"], G=G)[0]
    assert mode.period == pytest.approx(7.75, rel=2e-3)
    assert mode.nodes == 0
    star = le.polytrope_structure(PAPER["gamma"], PAPER["K"], PAPER["rho_c"], G)
    assert mode.omega2 == pytest.approx(mode.omega2_dyn * G * star.M / star.R**3, rel=1e-10)


# ---------------------------------------------------------------------------
# the star generators


@pytest.fixture(scope="module")
def paper_star():
    cfg = polytrope_config()
    gen = cfg.component("generator")
    return cfg, gen, gen.generate(cfg)


def _sph_density(cfg, part, index):
    """rho_a = sum_b m_b W(r_ab, (h_a + h_b)/2) (the paper's eq. 6) by brute force, for particles ``index``."""
    kernel = cfg.component("kernel")
    shape = np.vectorize(lambda q: type(kernel).shape(q, kernel.args()))
    sigma = kernel.normalisation(3)
    out = []
    for a in index:
        r = np.sqrt(np.sum((part.x - part.x[a]) ** 2, axis=1))
        h = 0.5 * (part.h + part.h[a])
        near = r < h
        out.append(np.sum(part.m[near] * sigma / h[near] ** 3 * shape(r[near] / h[near])))
    return np.array(out)


def _radii(part, centre=0.0):
    return np.sqrt(np.sum((part.x - centre) ** 2, axis=1))


def test_polytrope_star_has_the_profile_mass_inside_its_radius(paper_star):
    cfg, gen, part = paper_star
    star = gen.star
    assert part.n == pytest.approx(15000, rel=0.02)
    assert part.m.sum() == pytest.approx(star.M, rel=1e-12)
    assert np.all(part.m == part.m[0])  # stretched: equal masses
    assert np.all(_radii(part) < star.R)
    assert np.all(part.v == 0.0)
    lo, hi = gen.box
    assert np.all(part.x > lo) and np.all(part.x < hi)
    # the state is the polytrope's
    assert np.allclose(part.rho, star.density(_radii(part)), rtol=1e-12)
    assert np.allclose(part.P, PAPER["K"] * part.rho ** PAPER["gamma"], rtol=1e-12)
    assert np.allclose(part.u, part.P / ((PAPER["gamma"] - 1.0) * part.rho), rtol=1e-12)
    eta, width = cfg.sph.eta, cfg.component("kernel").width(3)
    assert np.allclose(part.h, eta * width * (part.m / part.rho) ** (1 / 3), rtol=1e-12)


def _enclosed_mass_deviation(part, star):
    r = _radii(part)
    grid = np.linspace(0.05, 1.0, 96) * star.R
    counted = np.array([part.m[r < x].sum() for x in grid])
    return np.max(np.abs(counted - star.enclosed_mass(grid))) / star.M


def test_stretched_star_follows_the_enclosed_mass_to_a_lattice_shell(paper_star):
    """By construction the count inside a lattice shell is m(r)/m_particle to half a shell, so
    between shells the deviation is below the largest shell: at most 100 particles of FCC (measured 0.27%)."""
    _, gen, part = paper_star
    assert _enclosed_mass_deviation(part, gen.star) < 100.0 / part.n


def test_density_weighted_star_follows_the_enclosed_mass_to_the_lattice_noise():
    """A uniform lattice ball counts particles to O((r/s)^2) (the lattice-point problem): measured 0.46%, bound 1%."""
    cfg = polytrope_config("generator.placement = density_weighted")
    gen = cfg.component("generator")
    part = gen.generate(cfg)
    assert part.m.sum() == pytest.approx(gen.star.M, rel=1e-12)
    assert np.all(_radii(part) < gen.star.R)
    assert np.std(part.m) > 0.1 * np.mean(part.m)  # the masses do follow rho
    assert _enclosed_mass_deviation(part, gen.star) < 1e-2
    rho = _sph_density(cfg, part, np.argsort(_radii(part))[:300:3])
    inner = np.argsort(_radii(part))[:300:3]
    assert np.max(np.abs(rho / part.rho[inner] - 1.0)) < 3e-2


def test_stretched_star_sph_density_is_the_profile_in_the_interior(paper_star):
    """Brute-force kernel sums for 250 particles within 0.6 R: smoothing bias (~h^2 rho''/rho) plus
    lattice noise, measured within 1.7% at N = 15000; bound 3% each, 1% on average."""
    cfg, gen, part = paper_star
    r = _radii(part)
    order = np.argsort(r)
    inside = order[: np.searchsorted(r[order], 0.6 * gen.star.R)]
    pick = inside[:: max(1, len(inside) // 250)]
    ratio = _sph_density(cfg, part, pick) / part.rho[pick]
    assert np.max(np.abs(ratio - 1.0)) < 3e-2
    assert abs(np.mean(ratio) - 1.0) < 1e-2


def test_lattice_nx_sets_the_particles_across_the_diameter():
    cfg = polytrope_config("generator.lattice_nx = 10\ngenerator.lattice_type = 0")
    part = cfg.component("generator").generate(cfg)
    # a cubic ball of 10 cells across: about pi/6 * 10^3 = 524 particles (surface cut: 10%)
    assert part.n == pytest.approx(math.pi / 6 * 1000, rel=0.1)


def test_exact_is_the_static_profile(paper_star):
    cfg, gen, part = paper_star
    solution, mask = gen.exact(cfg, part.x, 1.0)
    assert np.all(mask)
    assert np.allclose(solution["rho"], part.rho, rtol=1e-12)
    assert np.allclose(solution["P"], part.P, rtol=1e-12)
    assert np.allclose(solution["u"], part.u, rtol=1e-12)
    assert np.all(solution["v"] == 0.0)
    outside, mask = gen.exact(cfg, np.array([[2 * gen.star.R, 0.0, 0.0]]), 0.0)
    assert not mask[0] and outside["rho"][0] == 0.0


def test_polytrope_star_with_an_ideal_gas_of_the_same_gamma():
    cfg = polytrope_config("generator.n_particles = 500", eos="eos = ideal\neos.gamma = 1.6666666666666667")
    part = cfg.component("generator").generate(cfg)
    assert np.allclose(part.P, (5.0 / 3.0 - 1.0) * part.rho * part.u, rtol=1e-12)


@pytest.mark.parametrize("eos, names", [
    ("eos = ideal\neos.gamma = 1.4", "eos.gamma"),
    ("eos = polytrope\neos.K = 2e12", "eos.K"),
    ("eos = polytrope\neos.gamma = 2.0\neos.K = 1e12", "eos.gamma"),
    ("eos = white_dwarf", "eos = polytrope"),
])
def test_polytrope_star_rejects_an_inconsistent_eos(eos, names):
    cfg = polytrope_config("generator.n_particles = 500", eos=eos)
    with pytest.raises(ValueError, match=names):
        cfg.component("generator").generate(cfg)


def test_stars_are_3d_only():
    with pytest.raises((ConfigError, ValueError), match="dimension"):
        load_config(text="dimension = 2\ngenerator = polytrope_star\neos = polytrope\n")
    from flecsph.plugins.generators.star import PolytropeStar

    cfg2 = load_config(text="dimension = 2\ngenerator = sedov\n")
    with pytest.raises(ValueError, match="dimension = 3"):
        PolytropeStar().generate(cfg2)


def test_white_dwarf_star_uses_the_eos():
    cfg = config("generator = white_dwarf_star\ngenerator.rho_c = 1e7\ngenerator.n_particles = 2000\n"
                 "eos = white_dwarf\n")
    gen = cfg.component("generator")
    part = gen.generate(cfg)
    eos = cfg.component("eos")
    assert part.m.sum() == pytest.approx(gen.star.M, rel=1e-12)
    assert gen.star.M / MSUN == pytest.approx(0.815, rel=2e-3)
    assert np.all(_radii(part) < gen.star.R)
    assert np.allclose(part.u, eos.internal_energy_array(part.rho), rtol=1e-14)
    assert np.allclose(part.P, eos.pressure_array(part.rho, part.u), rtol=1e-14)


@pytest.mark.parametrize("text, match", [
    ("eos = white_dwarf\neos.Ye = 0.5\ngenerator.Ye = 0.46", "eos.Ye"),
    ("eos = polytrope", "eos = white_dwarf"),
])
def test_white_dwarf_star_rejects_an_inconsistent_eos(text, match):
    cfg = config(f"generator = white_dwarf_star\ngenerator.n_particles = 500\n{text}\n")
    with pytest.raises(ValueError, match=match):
        cfg.component("generator").generate(cfg)


def test_white_dwarf_star_needs_cgs_gravity():
    cfg = load_config(text="dimension = 3\ngenerator = white_dwarf_star\neos = white_dwarf\n")
    with pytest.raises(ValueError, match="gravity.G"):
        cfg.component("generator").generate(cfg)


# ---------------------------------------------------------------------------
# the binary


BINARY = ("generator = wd_binary\ngenerator.star_kind = polytrope_star\ngenerator.rho_c1 = 2e6\n"
          "generator.rho_c2 = 5.2e6\ngenerator.n_particles1 = 400\ngenerator.n_particles2 = 600\n"
          "generator.separation = 1.5e9\neos = polytrope\neos.K = 1e12\n")


def _binary(extra=""):
    cfg = config(BINARY + extra)
    gen = cfg.component("generator")
    return gen, gen.generate(cfg)


def _com(part, sel=slice(None)):
    m = part.m[sel]
    return (m[:, None] * part.x[sel]).sum(axis=0) / m.sum(), (m[:, None] * part.v[sel]).sum(axis=0) / m.sum()


@pytest.mark.parametrize("corotating", ["no", "yes"])
def test_binary_is_a_kepler_orbit_in_the_centre_of_mass_frame(corotating):
    gen, part = _binary(f"generator.corotating = {corotating}")
    a = 1.5e9
    m1, m2 = gen.masses
    total = m1 + m2
    n1 = gen.counts[0]
    assert m1 < m2  # lower rho_c, lower mass
    omega = math.sqrt(G * total / a**3)
    assert gen.omega == pytest.approx(omega, rel=1e-15)
    # momentum zero and centre of mass at the origin, to round-off
    momentum = np.abs((part.m[:, None] * part.v).sum(axis=0)).max()
    assert momentum < 1e-14 * np.sum(part.m * np.linalg.norm(part.v, axis=1))
    x_com, _ = _com(part)
    assert np.linalg.norm(x_com) < 1e-14 * a
    # the stars: separation a and speeds Omega * (distance to the centre of mass)
    (x1, v1), (x2, v2) = _com(part, slice(0, n1)), _com(part, slice(n1, None))
    assert np.linalg.norm(x2 - x1) == pytest.approx(a, rel=1e-13)
    assert np.linalg.norm(v1) == pytest.approx(omega * a * m2 / total, rel=1e-13)
    assert np.linalg.norm(v2) == pytest.approx(omega * a * m1 / total, rel=1e-13)
    assert np.linalg.norm(v2 - v1) == pytest.approx(math.sqrt(G * total / a), rel=1e-13)
    # angular momentum: mu a^2 Omega, plus the stars' spin I Omega when corotating
    L = (part.m[:, None] * np.cross(part.x, part.v)).sum(axis=0)
    expected = m1 * m2 / total * a**2 * omega
    if corotating == "yes":
        for sel, centre in ((slice(0, n1), x1), (slice(n1, None), x2)):
            d = part.x[sel] - centre
            expected += omega * np.sum(part.m[sel] * (d[:, 0] ** 2 + d[:, 1] ** 2))
    assert L[2] == pytest.approx(expected, rel=1e-13)
    if corotating == "yes":
        # rigid rotation about z through the centre of mass (L_x, L_y = -Omega I_xz, -Omega I_yz:
        # an FCC ball is not mirror-symmetric in z, so these are not zero)
        rigid = omega * np.stack([-part.x[:, 1], part.x[:, 0], np.zeros(part.n)], axis=1)
        assert np.allclose(part.v, rigid, rtol=1e-15, atol=0)
    else:
        assert abs(L[0]) + abs(L[1]) < 1e-14 * abs(L[2])
    # ids unique, the star recorded
    assert len(np.unique(part.id)) == part.n
    assert np.all(part.star[:n1] == 1.0) and np.all(part.star[n1:] == 2.0)
    lo, hi = gen.box
    assert np.all(part.x > lo) and np.all(part.x < hi)


def test_binary_reads_relaxed_stars_and_recentres_them(tmp_path):
    from flecsph.core.io import SnapshotWriter

    cfg = polytrope_config("generator.n_particles = 300")
    star = cfg.component("generator").generate(cfg)
    star.x = star.x + np.array([3e8, -1e8, 2e7])  # off-centre and moving, as after a relaxation
    star.v = star.v + np.array([1e5, 2e5, -3e5])
    SnapshotWriter(tmp_path / "star", 3, {"kernel": "wendland_c4"}).write(star, step=0, time=0.0, dt=1.0)
    path = str(next(tmp_path.glob("star*.h5part")))
    gen, part = _binary(f"generator.star1_file = {path}\ngenerator.star2_file = {path}\n"
                        "generator.corotating = no\n")
    n1 = gen.counts[0]
    assert gen.counts == (star.n, star.n)
    assert gen.masses[0] == pytest.approx(star.m.sum(), rel=1e-14)
    (x1, v1), (x2, v2) = _com(part, slice(0, n1)), _com(part, slice(n1, None))
    assert np.allclose(x1, [-0.75e9, 0, 0], rtol=0, atol=1e-13 * 1.5e9)  # equal masses: a/2 each
    assert np.allclose(v1, -v2, rtol=1e-13)
    # the shape of the star is kept: positions relative to its centre of mass
    rel = star.x - (star.m[:, None] * star.x).sum(axis=0) / star.m.sum()
    assert np.allclose(part.x[:n1] - x1, rel, rtol=0, atol=1e-6 * 1e8)


def test_binary_rejects_overlapping_stars():
    cfg = config(BINARY.replace("1.5e9", "5e8"))
    with pytest.raises(ValueError, match="separation"):
        cfg.component("generator").generate(cfg)
