r"""The Lane--Emden equation and the structure of polytropic stars.

A polytrope ``P = K rho**Gamma``, ``Gamma = 1 + 1/n``, in hydrostatic
equilibrium, with ``rho = rho_c theta**n`` and ``r = alpha xi``, obeys the
Lane--Emden equation (Chandrasekhar 1939, ch. IV, eqs. 10--12)::

    theta'' + (2/xi) theta' + theta**n = 0,   theta(0) = 1,  theta'(0) = 0,
    alpha**2 = (n + 1) K rho_c**(1/n - 1) / (4 pi G).

The surface is the first zero ``xi_1`` of theta; the star's radius and mass are
(ibid., eqs. 69, 78)::

    R = alpha xi_1,    M = 4 pi alpha**3 rho_c (-xi_1**2 theta'(xi_1)),
    m(r) = 4 pi alpha**3 rho_c (-xi**2 theta'(xi)).

**How it is solved.**  Written as a first-order system in ``theta`` and
``mu = -xi**2 theta'`` (the dimensionless enclosed mass),
``theta' = -mu / xi**2``, ``mu' = xi**2 theta**n``, which is the form that
carries over unchanged to any barotropic star (:func:`hydrostatic_profile`):
``theta`` is then the specific enthalpy ``h = int dP / rho`` over its central
value (for a polytrope ``h = (n + 1) K rho**(1/n)``, proportional to theta), and
``theta**n`` is replaced by ``rho(h) / rho_c``.  Enthalpy rather than density
is integrated because it falls *linearly* to zero at the surface for every n,
where the density falls as ``(R - r)**n`` and has no Taylor series.

The integration is classical fixed-step RK4 (step ``dxi``, default 1e-3) from
``xi_0 = 0.05`` where theta and mu are taken from the series about the centre
(Horedt 2004, *Polytropes*, eq. 2.3.1)::

    theta = 1 - xi**2/6 + n xi**4/120 - n (8n - 5) xi**6/15120
              + n (122 n**2 - 183 n + 70) xi**8/3265920 - ...

The last step is shortened to land on theta = 0 (regula falsi on its length,
each trial one RK4 step), so ``xi_1`` and ``mu(xi_1)`` carry the integrator's
error only.  With ``dxi = 1e-3`` the measured errors are below 1e-9 for
n = 0, 1 (exact solutions ``1 - xi**2/6``, ``sin xi / xi``) and the tabulated
``xi_1`` and ``-xi_1**2 theta'(xi_1)`` of Chandrasekhar (1939, table 4; n = 1.5:
3.65375, 2.71406; n = 3: 6.89685, 2.01824) are matched to all six digits
(ours: 3.6537537, 2.7140551; 6.8968486, 2.0182360).  n = 5 has no surface (``theta = (1 + xi**2/3)**(-1/2)``);
:func:`solve` then integrates to ``xi_max`` and reports ``xi_1 = inf``.

Profiles between the grid points are cubic Hermite interpolants of theta and
mu, which use the exact derivatives from the equation (error ``O(dxi**4)``).

Pure numpy; no scipy (a test-only dependency).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

__all__ = [
    "LaneEmdenSolution",
    "StarProfile",
    "solve",
    "hydrostatic_profile",
    "polytrope_structure",
    "exact_solution",
    "SOLAR_MASS",
    "G_CGS",
]

#: the solar mass [g] (IAU 2015 nominal G M_sun / G with CODATA 2018 G)
SOLAR_MASS = 1.98841e33
#: Newton's constant [cm^3 g^-1 s^-2] (CODATA 2018)
G_CGS = 6.67430e-8


def exact_solution(n: float, xi):
    """The closed-form solutions of Lane--Emden, n = 0, 1, 5 (Chandrasekhar 1939, ch. IV)."""
    xi = np.asarray(xi, dtype=float)
    if n == 0:
        return 1.0 - xi**2 / 6.0
    if n == 1:
        return np.sinc(xi / math.pi)  # sin(xi) / xi, 1 at xi = 0
    if n == 5:
        return (1.0 + xi**2 / 3.0) ** -0.5
    raise ValueError(f"Lane-Emden has closed-form solutions for n = 0, 1, 5 only, not n = {n!r}")


# ---------------------------------------------------------------------------
# the integrator (shared with the white-dwarf structure)


def _rk4_step(xi, theta, mu, d, density):
    """One RK4 step of theta' = -mu/xi^2, mu' = xi^2 density(theta)."""
    def rhs(x, t, m):
        return -m / (x * x), x * x * density(t)

    k1t, k1m = rhs(xi, theta, mu)
    k2t, k2m = rhs(xi + 0.5 * d, theta + 0.5 * d * k1t, mu + 0.5 * d * k1m)
    k3t, k3m = rhs(xi + 0.5 * d, theta + 0.5 * d * k2t, mu + 0.5 * d * k2m)
    k4t, k4m = rhs(xi + d, theta + d * k3t, mu + d * k3m)
    return (theta + d / 6.0 * (k1t + 2 * k2t + 2 * k3t + k4t),
            mu + d / 6.0 * (k1m + 2 * k2m + 2 * k3m + k4m))


def _integrate(density: Callable[[float], float], start, dxi: float, xi_max: float):
    """Integrate from the series start to theta = 0 (or xi_max).

    ``density(theta)`` is rho / rho_c as a function of the dimensionless
    enthalpy (``theta**n`` for a polytrope), called with theta in [0, 1] only
    (clipped: RK4's intermediate stages may step just below zero).
    ``start = (xi, theta, mu)``: arrays of the series from the centre to the
    first RK4 point.  Returns arrays xi, theta, mu and whether
    the surface was reached.
    """
    def rho(t):
        # n = 0 keeps its density up to theta = 0 (density(0) = 1), others vanish there
        return density(t if t > 0.0 else 0.0)

    xs, ts, ms = (list(a) for a in start)
    xi, theta, mu = xs[-1], ts[-1], ms[-1]
    surface = False
    while xi < xi_max:
        d = min(dxi, xi_max - xi)
        t_new, m_new = _rk4_step(xi, theta, mu, d, rho)
        if t_new <= 0.0:
            # shorten the step to land on theta = 0: theta after a step of length s
            # falls monotonically in s (theta' = -mu/xi^2 < 0); Illinois regula falsi
            lo, f_lo = 0.0, theta
            hi, f_hi = d, t_new
            side = 0
            s = d
            for _ in range(200):
                s = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
                f, m_s = _rk4_step(xi, theta, mu, s, rho)
                if f > 0.0:
                    lo, f_lo = s, f
                    if side == 1:
                        f_hi *= 0.5
                    side = 1
                else:
                    hi, f_hi = s, f
                    if side == -1:
                        f_lo *= 0.5
                    side = -1
                if abs(f) <= 1e-15 * ts[1] or hi - lo <= 1e-15 * (xi + d):
                    break
            _, m_new = _rk4_step(xi, theta, mu, s, rho)
            xi, theta, mu = xi + s, 0.0, m_new
            xs.append(xi), ts.append(0.0), ms.append(mu)
            surface = True
            break
        xi, theta, mu = xi + d, t_new, m_new
        xs.append(xi), ts.append(theta), ms.append(mu)
    return np.array(xs), np.array(ts), np.array(ms), surface


def _hermite(x, xs, ys, dys):
    """Cubic Hermite interpolation of (ys, dys) on the increasing grid xs, at x (clipped)."""
    x = np.clip(np.asarray(x, dtype=float), xs[0], xs[-1])
    k = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, len(xs) - 2)
    x0, x1 = xs[k], xs[k + 1]
    hstep = x1 - x0
    t = (x - x0) / hstep
    h00 = (1 + 2 * t) * (1 - t) ** 2
    h10 = t * (1 - t) ** 2
    h01 = t * t * (3 - 2 * t)
    h11 = t * t * (t - 1)
    return h00 * ys[k] + h10 * hstep * dys[k] + h01 * ys[k + 1] + h11 * hstep * dys[k + 1]


@dataclass(frozen=True)
class LaneEmdenSolution:
    """A solution theta(xi) of the Lane--Emden equation (or its barotropic form).

    ``xi``, ``theta``, ``mu`` (= ``-xi**2 theta'``) on the RK4 grid, last point
    at the surface when ``surface``; ``xi1`` the first zero (inf for n = 5 or
    when ``xi_max`` came first); ``mass_factor`` ``= -xi1**2 theta'(xi1)`` (mu at
    the last point).  ``density(theta)`` is rho/rho_c as a function of theta.
    """

    n: float
    xi: np.ndarray
    theta: np.ndarray
    mu: np.ndarray
    surface: bool
    density: Callable[[float], float] = field(repr=False)

    @property
    def xi1(self) -> float:
        return float(self.xi[-1]) if self.surface else math.inf

    @property
    def mass_factor(self) -> float:
        """``-xi_1**2 theta'(xi_1)``: M / (4 pi alpha**3 rho_c)."""
        return float(self.mu[-1])

    @property
    def dtheta(self) -> np.ndarray:
        """theta' on the grid (0 at the centre)."""
        out = np.zeros_like(self.xi)
        out[1:] = -self.mu[1:] / self.xi[1:] ** 2
        return out

    def density_ratio(self, theta) -> np.ndarray:
        """rho / rho_c at theta (clipped at 0; for n = 0 it is 1 up to the surface)."""
        theta = np.asarray(theta, dtype=float)
        flat = [self.density(t if t > 0.0 else 0.0) for t in theta.ravel()]
        return np.array(flat, dtype=float).reshape(theta.shape)

    def _dmu(self) -> np.ndarray:
        return self.xi**2 * self.density_ratio(self.theta)

    def theta_at(self, xi) -> np.ndarray:
        """theta at ``xi`` (cubic Hermite; 0 beyond the surface)."""
        xi = np.asarray(xi, dtype=float)
        out = _hermite(xi, self.xi, self.theta, self.dtheta)
        return np.where(xi >= self.xi[-1], self.theta[-1], np.maximum(out, 0.0))

    def mu_at(self, xi) -> np.ndarray:
        """mu = -xi**2 theta' at ``xi`` (cubic Hermite; the total beyond the surface)."""
        return _hermite(xi, self.xi, self.mu, self._dmu_cache)

    def xi_of_mu(self, mu) -> np.ndarray:
        """The inverse of mu(xi), for 0 <= mu <= mass_factor (bisection on the interpolant)."""
        mu = np.asarray(mu, dtype=float)
        k = np.clip(np.searchsorted(self.mu, mu, side="right") - 1, 0, len(self.xi) - 2)
        lo, hi = self.xi[k].copy(), self.xi[k + 1].copy()
        # mu is increasing; the Hermite cubic on one interval is monotone here to
        # round-off, and 60 halvings of a 1e-3 interval reach float64's resolution
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = self.mu_at(mid) < mu
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        return 0.5 * (lo + hi)

    def __post_init__(self):
        object.__setattr__(self, "_dmu_cache", self._dmu())


def _series_start(n: float, xi0: float, terms: int = 5):
    """theta and mu = -xi^2 theta' on [0, xi0] from the central series (``terms`` terms).

    Coefficients of xi**0, 2, 4, 6, 8: 1, -1/6, n/120, -n(8n-5)/15120,
    n(122n^2-183n+70)/3265920 (Horedt 2004, eq. 2.3.1).
    """
    coefficients = (1.0, -1.0 / 6.0, n / 120.0, -n * (8 * n - 5) / 15120.0,
                    n * (122 * n * n - 183 * n + 70) / 3265920.0)[:terms]
    # five points on [0, xi0], so that interpolation there is as good as elsewhere
    xi = np.linspace(0.0, xi0, 5)
    theta = sum(c * xi ** (2 * k) for k, c in enumerate(coefficients))
    dtheta = sum(2 * k * c * xi ** (2 * k - 1) for k, c in enumerate(coefficients) if k > 0)
    return xi, theta, -xi * xi * dtheta


def solve(n: float, dxi: float = 1e-3, xi_max: float | None = None) -> LaneEmdenSolution:
    """Solve Lane--Emden of index ``n`` from the centre to the surface.

    ``n`` in [0, 5]; for n = 5 (no surface) give ``xi_max``.  ``dxi`` is the
    RK4 step; the error in ``xi_1`` is below 1e-8 at the default 1e-3.
    """
    if not 0.0 <= n <= 5.0:
        raise ValueError(f"Lane-Emden index n must be in [0, 5], got {n!r} (n = 1/(Gamma - 1))")
    if not dxi > 0:
        raise ValueError(f"dxi must be positive, got {dxi!r}")
    if xi_max is None:
        if n >= 5.0:
            raise ValueError("n = 5 has no surface: give xi_max")
        xi_max = math.inf
    if n == 0:
        def density(t):
            return 1.0
    elif n == 1:
        def density(t):
            return t
    else:
        def density(t):
            return t**n
    # The series to xi**8 is good to 1e-13 at xi = 0.05 for every n <= 5; starting
    # there rather than at xi = dxi avoids the steps where mu/xi^2 is stiffest
    # (measured: the error of theta for n = 0, 1 falls from 4e-9 to round-off).
    xs, ts, ms, surface = _integrate(density, _series_start(n, min(0.05, xi_max)), dxi, xi_max)
    return LaneEmdenSolution(float(n), xs, ts, ms, surface, density)


# ---------------------------------------------------------------------------
# stars in physical units


@dataclass(frozen=True)
class StarProfile:
    """A spherical star in hydrostatic equilibrium, in physical units.

    ``R``, ``M``, ``rho_c``, ``G``; grids ``r``, ``rho``, ``P``, ``m`` (the
    RK4 grid, from the centre to the surface).  Functions of radius:
    :meth:`density`, :meth:`pressure`, :meth:`enclosed_mass`, and the inverse
    :meth:`radius_enclosing`.  ``alpha`` is the length unit (``r = alpha xi``),
    ``solution`` the dimensionless solution, ``pressure_of_density`` the EOS.
    """

    R: float
    M: float
    rho_c: float
    G: float
    alpha: float
    solution: LaneEmdenSolution = field(repr=False)
    pressure_of_density: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    name: str = "star"

    @property
    def r(self) -> np.ndarray:
        return self.alpha * self.solution.xi

    @property
    def rho(self) -> np.ndarray:
        return self.rho_c * self.solution.density_ratio(self.solution.theta)

    @property
    def P(self) -> np.ndarray:
        return self.pressure_of_density(self.rho)

    @property
    def m(self) -> np.ndarray:
        return self._mass_unit * self.solution.mu

    @property
    def _mass_unit(self) -> float:
        return 4.0 * math.pi * self.alpha**3 * self.rho_c

    def density(self, r) -> np.ndarray:
        """rho(r) [mass/volume]; 0 outside the star."""
        r = np.asarray(r, dtype=float)
        theta = self.solution.theta_at(r / self.alpha)
        return np.where(r < self.R, self.rho_c * self.solution.density_ratio(theta), 0.0)

    def pressure(self, r) -> np.ndarray:
        """P(r) from the EOS at rho(r); 0 outside."""
        return self.pressure_of_density(self.density(r))

    def enclosed_mass(self, r) -> np.ndarray:
        """m(r), the mass inside radius r; M outside the star."""
        r = np.asarray(r, dtype=float)
        xi = np.minimum(r / self.alpha, self.solution.xi[-1])
        return self._mass_unit * self.solution.mu_at(xi)

    def radius_enclosing(self, m) -> np.ndarray:
        """The radius r with m(r) = m, for 0 <= m <= M."""
        m = np.asarray(m, dtype=float)
        if np.any(m < 0) or np.any(m > self.M * (1 + 1e-12)):
            raise ValueError(f"enclosed mass must be in [0, M = {self.M:.6g}]")
        return self.alpha * self.solution.xi_of_mu(np.minimum(m, self.M) / self._mass_unit)


def hydrostatic_profile(
    density_of_enthalpy: Callable[[float], float],
    rho_c: float,
    h_c: float,
    G: float,
    pressure_of_density: Callable,
    n_centre: float,
    dxi: float = 1e-3,
    name: str = "star",
) -> StarProfile:
    """A barotropic star from hydrostatic equilibrium, with the Lane--Emden integrator.

    ``dh/dr = -G m / r**2``, ``dm/dr = 4 pi r**2 rho(h)`` with ``h = int dP/rho``
    the specific enthalpy; in ``theta = h / h_c``, ``r = alpha xi``,
    ``alpha**2 = h_c / (4 pi G rho_c)`` and ``mu = m / (4 pi alpha**3 rho_c)``
    this is the system of :func:`solve` with ``theta**n`` replaced by
    ``density_of_enthalpy(theta) = rho(theta h_c) / rho_c``.  ``n_centre`` is
    the local polytropic index ``d ln rho / d ln h`` at the centre, for the
    series start (``theta = 1 - xi**2/6 + n xi**4/120``; its xi**4 term enters the
    start value at the 1e-13 level only).
    """
    alpha = math.sqrt(h_c / (4.0 * math.pi * G * rho_c))
    # only the xi**4 term of the series holds for a general EOS (the xi**6 term
    # needs d^2 rho/dh^2); at xi = 0.01 the xi**6 term is below 1e-15
    xs, ts, ms, surface = _integrate(density_of_enthalpy, _series_start(n_centre, 0.01, terms=3), dxi, math.inf)
    sol = LaneEmdenSolution(n_centre, xs, ts, ms, surface, density_of_enthalpy)
    mass = 4.0 * math.pi * alpha**3 * rho_c * sol.mass_factor
    return StarProfile(alpha * sol.xi1, mass, rho_c, G, alpha, sol, pressure_of_density, name)


def polytrope_structure(gamma: float, K: float, rho_c: float, G: float = 1.0, dxi: float = 1e-3) -> StarProfile:
    """The polytrope ``P = K rho**gamma`` of central density ``rho_c``: R, M and profiles.

    Units are those of K, rho_c and G (CGS with ``G = 6.674e-8``).  The
    paper's star (sec. 3.2): gamma = 5/3, K = 1e12, rho_c = 5.2e6 g/cm^3 gives
    R = 4.79e8 cm, M = 0.20 M_sun.
    """
    if not 1.2 < gamma:
        raise ValueError(f"gamma must exceed 6/5 (n < 5) for a star of finite radius, got {gamma!r}")
    if not (K > 0 and rho_c > 0 and G > 0):
        raise ValueError(f"K, rho_c and G must be positive, got {K!r}, {rho_c!r}, {G!r}")
    n = 1.0 / (gamma - 1.0)
    sol = solve(n, dxi)
    alpha = math.sqrt((n + 1.0) * K * rho_c ** (1.0 / n - 1.0) / (4.0 * math.pi * G))
    mass = 4.0 * math.pi * alpha**3 * rho_c * sol.mass_factor

    def pressure(rho):
        return K * np.asarray(rho, dtype=float) ** gamma

    return StarProfile(alpha * sol.xi1, mass, rho_c, G, alpha, sol, pressure, "polytrope")
