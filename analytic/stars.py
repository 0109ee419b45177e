r"""Reference solutions for stars: zero-temperature white dwarfs and radial pulsation.

**White dwarfs** (:func:`white_dwarf_structure`).  Hydrostatic equilibrium of
a barotropic star, ``dP/dr = -G m rho / r**2``, ``dm/dr = 4 pi r**2 rho``, is
integrated in the specific enthalpy ``h = int dP / rho`` (``dh/dr = -G m /
r**2``), which falls linearly to zero at the surface; at zero temperature
``h = u + P / rho`` (the first law with ``T ds = 0``).  ``u``, ``P`` and
``c**2 = dP/drho`` are taken from the ``white_dwarf`` EOS component (any
barotropic EOS component works), tabulated on a logarithmic grid of density,
and ``rho(h)`` is the cubic Hermite interpolant of ``ln rho`` against ``ln h``
with the exact slope ``d ln rho / d ln h = h / c**2``.  The integrator is the
Lane--Emden one (:func:`flecsph.analytic.lane_emden.hydrostatic_profile`).
Limits (Chandrasekhar 1939, ch. XI): at low central density the electrons
are non-relativistic and the star is the n = 3/2 polytrope with
``K_nr = (1/20) (3/pi)**(2/3) h**2 / m_e (Y_e / m_u)**(5/3)``
(:func:`nonrelativistic_K`); as ``rho_c -> inf`` it becomes the n = 3
polytrope with ``K_r = (1/8) (3/pi)**(1/3) h c (Y_e / m_u)**(4/3)`` and the
mass tends from below to Chandrasekhar's mass
``M_Ch = 4 pi (K_r / (pi G))**(3/2) (-xi_1**2 theta'(xi_1))_(n=3)
= 5.83 Y_e**2 M_sun`` (:func:`chandrasekhar_mass`).

**Radial pulsation** (:func:`radial_modes`).  The linear adiabatic wave
equation (LAWE; Cox 1980, *Theory of Stellar Pulsation*, ch. 8, eq. 8.16)
for a displacement ``delta r = zeta r exp(i omega t)`` with Lagrangian pressure
perturbation ``eta = delta P / P``, written as a first-order system::

    d zeta / dr = -(3 zeta + eta / Gamma_1) / r
    d eta  / dr = (rho / P) [(4 g + omega**2 r) zeta + g eta],    g = G m / r**2

(the first is the linearised continuity equation, the second the linearised
momentum equation in Lagrangian form: ``d delta P/dr = rho delta r (omega**2 +
4 g / r)``).  Regularity at the centre requires ``eta = -3 Gamma_1 zeta`` and at
the surface, where ``rho / P`` diverges, ``eta = -(4 + omega**2 R**3 / (G M))
zeta``.  For a polytrope, with Lane--Emden's ``x = r / alpha``, ``theta``,
``mu = -x**2 theta'`` and ``Omega**2 = omega**2 / (4 pi G rho_c)``::

    d zeta / dx = -(3 zeta + eta / Gamma_1) / x
    d eta  / dx = ((n + 1) / theta) [(4 mu / x**2 + Omega**2 x) zeta + (mu / x**2) eta]

integrated together with Lane--Emden (so no interpolation enters), outward
from the centre series and inward from the surface series (Frobenius: the
solution regular at the surface), matched at ``x_1 / 2`` by the vanishing
Wronskian ``zeta_in eta_out - zeta_out eta_in``.  The eigenvalue is bracketed
by sign changes of that Wronskian on a grid of ``Omega**2`` and refined by
subdividing the bracket; mode k has k nodes of zeta.  Check: the homogeneous sphere (n = 0)
has the exact fundamental ``zeta = const``, ``omega**2 = (4/3) pi G rho (3
Gamma_1 - 4)`` (Sterne 1937; Cox 1980, eq. 8.24), reproduced to 1e-10, and
its overtones ``omega_j**2 = (4/3) pi G rho ((j + 1)(2j + 3) Gamma_1 - 4)``
(Sterne 1937); the n = 3/2 fundamental with Gamma_1 = 5/3 is
``omega**2 = 2.7059 G M / R**3``, the n = 3 one 9.2547 G M / R**3.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from flecsph.analytic.lane_emden import G_CGS, StarProfile, hydrostatic_profile, solve

__all__ = [
    "white_dwarf_structure",
    "barotropic_structure",
    "nonrelativistic_K",
    "relativistic_K",
    "chandrasekhar_mass",
    "RadialMode",
    "radial_modes",
    "fundamental_period",
]


# ---------------------------------------------------------------------------
# white dwarfs


def _white_dwarf_constants():
    from flecsph.plugins.eos import white_dwarf as wd

    return wd.PRESSURE_SCALE, wd.DENSITY_SCALE


def nonrelativistic_K(Ye: float = 0.5) -> float:
    """K of ``P = K rho**(5/3)``, the white_dwarf EOS at x << 1 (CGS): ``A (8/5) (Y_e / B)**(5/3)``.

    (``P = A f(x)``, ``f = 8/5 x**5 + ...``, ``x**3 = rho Y_e / B``; 3.16e12 for Y_e = 0.5.)
    """
    a, b = _white_dwarf_constants()
    return a * 1.6 * (Ye / b) ** (5.0 / 3.0)


def relativistic_K(Ye: float = 0.5) -> float:
    """K of ``P = K rho**(4/3)``, the white_dwarf EOS at x >> 1 (CGS): ``2 A (Y_e / B)**(4/3)``."""
    a, b = _white_dwarf_constants()
    return a * 2.0 * (Ye / b) ** (4.0 / 3.0)


def chandrasekhar_mass(Ye: float = 0.5, G: float = G_CGS) -> float:
    """``4 pi (K_r / (pi G))**(3/2) (-xi_1**2 theta'(xi_1))_(n=3)`` [g]; 1.457 M_sun for Y_e = 0.5."""
    return 4.0 * math.pi * (relativistic_K(Ye) / (math.pi * G)) ** 1.5 * solve(3.0).mass_factor


def barotropic_structure(eos, rho_c: float, G: float, rho_min_ratio: float = 1e-14,
                         table_points: int = 3000, dxi: float = 1e-3, name: str = "star") -> StarProfile:
    """Hydrostatic equilibrium of a star of barotropic ``eos`` (a component) and central density ``rho_c``.

    The EOS is tabulated on ``table_points`` densities from ``rho_min_ratio *
    rho_c`` to ``rho_c`` (module docstring); below the table rho(h) is extended
    with the last slope (the non-relativistic power law for a white dwarf,
    reached far above ``1e-14 rho_c``).
    """
    if not getattr(eos, "barotropic", False):
        raise ValueError(f"eos {getattr(eos, 'name', eos)!r} is not barotropic: no zero-temperature star")
    rho = rho_c * np.logspace(math.log10(rho_min_ratio), 0.0, table_points)
    u = eos.internal_energy_array(rho)
    P = eos.pressure_array(rho, u)
    c2 = eos.sound_speed_array(rho, u) ** 2
    h = u + P / rho
    if not (np.all(np.isfinite(h)) and np.all(np.diff(h) > 0)):
        raise ValueError(f"eos {eos.name!r}: h = u + P/rho is not increasing on [{rho[0]:.3g}, {rho_c:.3g}]")
    ln_h = np.log(h)
    ln_rho = np.log(rho)
    slope = h / c2  # d ln rho / d ln h
    h_c = float(h[-1])
    ln_hc = math.log(h_c)
    lh, lr, sl = ln_h.tolist(), ln_rho.tolist(), slope.tolist()
    ln_rho_c = math.log(rho_c)

    def density_of_enthalpy(theta):
        if theta <= 0.0:
            return 0.0
        y = math.log(theta) + ln_hc
        if y <= lh[0]:
            return math.exp(lr[0] + sl[0] * (y - lh[0]) - ln_rho_c)
        k = min(bisect.bisect_right(lh, y) - 1, len(lh) - 2)
        d = lh[k + 1] - lh[k]
        t = (y - lh[k]) / d
        value = ((1 + 2 * t) * (1 - t) ** 2 * lr[k] + t * (1 - t) ** 2 * d * sl[k]
                 + t * t * (3 - 2 * t) * lr[k + 1] + t * t * (t - 1) * d * sl[k + 1])
        return math.exp(value - ln_rho_c)

    def pressure_of_density(r):
        r = np.asarray(r, dtype=float)
        out = np.zeros(r.shape)
        pos = r > 0
        if np.any(pos):
            rp = r[pos]
            out[pos] = eos.pressure_array(rp, eos.internal_energy_array(rp))
        return out

    return hydrostatic_profile(density_of_enthalpy, rho_c, h_c, G, pressure_of_density,
                               n_centre=float(slope[-1]), dxi=dxi, name=name)


def white_dwarf_structure(rho_c: float, Ye: float = 0.5, G: float = G_CGS, eos=None, **kw) -> StarProfile:
    """The zero-temperature white dwarf of central density ``rho_c`` [g/cm^3] (CGS).

    ``eos``: a ``white_dwarf`` EOS component (default: one with ``Ye``).
    Returns a :class:`~flecsph.analytic.lane_emden.StarProfile` (R in cm, M in g).
    """
    if eos is None:
        from flecsph.plugins.eos.white_dwarf import WhiteDwarf

        eos = WhiteDwarf(Ye=Ye)
    return barotropic_structure(eos, rho_c, G, name="white_dwarf", **kw)


# ---------------------------------------------------------------------------
# radial pulsation of polytropes


@dataclass(frozen=True)
class RadialMode:
    """A radial mode: ``omega2`` [1/time^2], ``period`` [time], ``Omega2 = omega2 / (4 pi G rho_c)``,
    ``omega2_dyn = omega2 R**3 / (G M)``, ``nodes`` of zeta; eigenfunction ``x``, ``zeta``, ``eta``
    (centre to the matching point, then the matching point to the surface, zeta = 1 at the surface)."""

    order: int
    Omega2: float
    omega2: float
    omega2_dyn: float
    period: float
    nodes: int
    x: np.ndarray
    zeta: np.ndarray
    eta: np.ndarray


def _lawe_rhs(x, theta, mu, zeta, eta, n, gamma1, om2):
    """Right-hand side of Lane--Emden + LAWE; zeta, eta (and om2) are arrays over trial Omega^2."""
    th = theta if theta > 0.0 else 0.0
    x2 = x * x
    d_theta = -mu / x2
    d_mu = x2 * (1.0 if n == 0 else th**n)
    d_zeta = -(3.0 * zeta + eta / gamma1) / x
    d_eta = ((n + 1.0) / theta) * ((4.0 * mu / x2 + om2 * x) * zeta + (mu / x2) * eta)
    return d_theta, d_mu, d_zeta, d_eta


def _rk4(x, y, d, args):
    k1 = _lawe_rhs(x, *y, *args)
    k2 = _lawe_rhs(x + 0.5 * d, *(a + 0.5 * d * b for a, b in zip(y, k1)), *args)
    k3 = _lawe_rhs(x + 0.5 * d, *(a + 0.5 * d * b for a, b in zip(y, k2)), *args)
    k4 = _lawe_rhs(x + d, *(a + d * b for a, b in zip(y, k3)), *args)
    return tuple(a + d / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4))


def _shoot(n, gamma1, om2, x1, mu1, dx, keep=False):
    """(zeta, eta) at the matching point x1/2 integrated from the centre and from the surface.

    ``om2`` is an array of trial Omega^2: one integration serves all of them
    (the Lane--Emden part is shared), which is what makes the scan cheap.
    """
    om2 = np.asarray(om2, dtype=float)
    args = (n, gamma1, om2)
    xm = 0.5 * x1
    # centre: zeta = 1 + z2 x^2, eta = -3 G1 + e2 x^2 (regular solution), theta, mu from the series
    x = 1e-3
    e2 = 0.5 * (n + 1.0) * (4.0 / 3.0 + om2 - gamma1)
    z2 = -e2 / (5.0 * gamma1)
    y = (1.0 - x * x / 6.0 + n * x**4 / 120.0, x**3 / 3.0 - n * x**5 / 30.0, 1.0 + z2 * x * x,
         -3.0 * gamma1 + e2 * x * x)
    path_in = [(x, y)]
    while x < xm:
        d = min(dx, xm - x)
        y = _rk4(x, y, d, args)
        x += d
        if keep:
            path_in.append((x, y))
    inner = y
    # surface, where rho/P diverges: the Frobenius solution regular there (module docstring),
    # zeta = 1 at x1; to first order in eps = x1 - x
    b = mu1 / x1**2
    dmu = x1**2 if n == 0 else 0.0  # mu' = x^2 theta^n at theta = 0
    a = 4.0 * b + om2 * x1
    zeta_s, eta_s = 1.0, -(4.0 + om2 * x1**3 / mu1)
    dzeta = -(3.0 * zeta_s + eta_s / gamma1) / x1
    db = dmu / x1**2 - 2.0 * mu1 / x1**3
    da = 4.0 * db + om2
    # L'Hopital on eta' = (n+1) (a zeta + b eta) / theta with theta' = -b at x1
    deta = (n + 1.0) / (n + 2.0) * (da * zeta_s + a * dzeta + db * eta_s) / (-b)
    eps = 1e-7 * x1
    x = x1 - eps
    y = (b * eps, mu1 - dmu * eps, zeta_s - dzeta * eps, eta_s - deta * eps)
    path_out = [(x, y)]
    while x > xm:
        # steps of at most a tenth of the distance to the surface, where 1/theta varies fast
        d = min(dx, 0.1 * (x1 - x), x - xm)
        y = _rk4(x, y, -d, args)
        x -= d
        if keep:
            path_out.append((x, y))
    if keep:
        return inner, y, path_in, path_out
    return inner, y


def _mismatch(n, gamma1, om2, x1, mu1, dx):
    """The Wronskian of the inner and outer solutions at the matching point, scale-free."""
    (_, _, zi, ei), (_, _, zo, eo) = _shoot(n, gamma1, om2, x1, mu1, dx)
    return (zi * eo - zo * ei) / (np.hypot(zi, ei) * np.hypot(zo, eo))


def radial_modes(gamma: float, gamma1: float | None = None, K: float = 1.0, rho_c: float = 1.0,
                 G: float = 1.0, modes: int = 1, Omega2_max: float | None = None,
                 dx: float = 4e-3) -> list[RadialMode]:
    """The lowest ``modes`` radial modes of the polytrope ``P = K rho**gamma`` (LAWE, module docstring).

    ``gamma1`` is the adiabatic index of the perturbations (default ``gamma``:
    a barotropic SPH star oscillates with Gamma_1 = Gamma).  Units of K, rho_c,
    G; ``gamma`` > 6/5 gives n = 1/(gamma - 1) in [0, 5); pass ``gamma = inf``
    for n = 0 (the homogeneous sphere).  The eigenvalues are bracketed on a
    grid of ``Omega**2`` up to ``Omega2_max`` (default: enough for the
    requested modes) and refined by repeated subdivision of the bracket
    (32 points per round, to 1e-12 relative).  ``dx`` is the RK4 step in
    Lane--Emden's x: measured, ``omega**2`` of n = 1.5 changes by 9e-8
    relative between dx = 4e-3 and 1e-3, and the homogeneous sphere's first
    two modes are within 1e-10 and 7e-8 of Sterne's.
    """
    gamma1 = gamma if gamma1 is None else gamma1
    n = 0.0 if math.isinf(gamma) else 1.0 / (gamma - 1.0)
    if not 0.0 <= n < 5.0:
        raise ValueError(f"need 0 <= n < 5 (gamma > 6/5), got gamma = {gamma!r}")
    if gamma1 <= 4.0 / 3.0:
        raise ValueError(f"gamma1 = {gamma1!r} <= 4/3: the fundamental mode is unstable (omega^2 <= 0)")
    sol = solve(n)
    x1, mu1 = sol.xi1, sol.mass_factor
    dyn = mu1 / x1**3  # G M / R^3 in units of 4 pi G rho_c
    if Omega2_max is None:
        Omega2_max = dyn * (10.0 * gamma1 * (modes + 1) ** 2 + 10.0)
    grid = np.geomspace(1e-3 * dyn, Omega2_max, 400 * modes)
    values = _mismatch(n, gamma1, grid, x1, mu1, dx)
    change = np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[:modes]
    if len(change) < modes:
        raise ValueError(f"found {len(change)} of {modes} radial modes below Omega^2 = {Omega2_max:.4g}")
    lo, hi = grid[change], grid[change + 1]
    for _ in range(12):
        trial = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, 33)[None, :]
        v = _mismatch(n, gamma1, trial.ravel(), x1, mu1, dx).reshape(trial.shape)
        for k in range(len(lo)):
            j = np.flatnonzero(np.sign(v[k, :-1]) * np.sign(v[k, 1:]) <= 0)
            j = int(j[0]) if len(j) else 16
            lo[k], hi[k] = trial[k, j], trial[k, j + 1]
        if np.all(hi - lo < 1e-12 * hi):
            break
    found = 0.5 * (lo + hi)
    inner, outer, path_in, path_out = _shoot(n, gamma1, found, x1, mu1, dx, keep=True)
    out = []
    for order, om2 in enumerate(found):
        scale = outer[2][order] / inner[2][order]  # match zeta at the fitting point
        x = np.array([p[0] for p in path_in] + [p[0] for p in path_out[::-1]])
        zeta = np.array([p[1][2][order] * scale for p in path_in] + [p[1][2][order] for p in path_out[::-1]])
        eta = np.array([p[1][3][order] * scale for p in path_in] + [p[1][3][order] for p in path_out[::-1]])
        nodes = int(np.sum(np.diff(np.sign(zeta)) != 0))
        omega2 = om2 * 4.0 * math.pi * G * rho_c
        out.append(RadialMode(order, float(om2), float(omega2), float(om2 / dyn),
                              2.0 * math.pi / math.sqrt(omega2), nodes, x, zeta, eta))
    return out


def fundamental_period(gamma: float, K: float, rho_c: float, G: float = G_CGS,
                       gamma1: float | None = None) -> float:
    """Period of the fundamental radial mode of the polytrope (time units of G; seconds in CGS)."""
    return radial_modes(gamma, gamma1, K, rho_c, G, modes=1)[0].period

