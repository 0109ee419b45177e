"""Exact solutions for the physics tests and ``flecsph compare``.

Pure numpy (no scipy, no numba), so importing them is cheap.

- :mod:`flecsph.analytic.riemann`: the exact Riemann solver of the 1D Euler
  equations for an ideal gas (Toro 2009, ch. 4): :func:`star_state`,
  :func:`sample`, :func:`wave_positions`, :func:`away_from_waves`.
- :mod:`flecsph.analytic.sedov`: the Sedov-Taylor point explosion in 1D, 2D
  and 3D (Sedov 1959; Kamm & Timmes 2007): :func:`sedov_shock_radius`,
  :func:`sedov_profile`, :func:`sedov_xi0`.
- :mod:`flecsph.analytic.noh`: the Noh implosion (Noh 1987):
  :func:`noh_solution`.
- :mod:`flecsph.analytic.lane_emden`: the Lane--Emden equation and polytropic
  stars (Chandrasekhar 1939, ch. IV): :func:`lane_emden_solve`,
  :func:`polytrope_structure` (a :class:`StarProfile`: R, M, rho(r), P(r), m(r)).
- :mod:`flecsph.analytic.stars`: zero-temperature white dwarfs
  (:func:`white_dwarf_structure`, :func:`chandrasekhar_mass`) and the radial
  pulsation modes of polytropes from the LAWE (:func:`radial_modes`,
  :func:`fundamental_period`; Cox 1980, ch. 8).
- :mod:`flecsph.analytic.norms`: :func:`l1_error` and the exact solutions at
  particle positions (:func:`riemann_at`, :func:`sedov_at`, :func:`noh_at`).

The shock-tube, blast and implosion functions return a ``dict(rho=, v=, P=, u=)`` of numpy arrays, ``u``
being the specific internal energy ``P / ((gamma - 1) rho)``.
"""

from flecsph.analytic import lane_emden, noh, norms, riemann, sedov, stars
from flecsph.analytic.lane_emden import StarProfile, polytrope_structure
from flecsph.analytic.lane_emden import solve as lane_emden_solve
from flecsph.analytic.noh import solution as noh_solution
from flecsph.analytic.norms import l1_error, l1_errors, noh_at, riemann_at, sedov_at
from flecsph.analytic.riemann import WavePositions, away_from_waves, sample, star_state, wave_positions
from flecsph.analytic.sedov import profile as sedov_profile
from flecsph.analytic.sedov import shock_radius as sedov_shock_radius
from flecsph.analytic.sedov import xi0 as sedov_xi0
from flecsph.analytic.stars import chandrasekhar_mass, fundamental_period, radial_modes, white_dwarf_structure

__all__ = [
    "riemann", "sedov", "noh", "norms",
    "star_state", "sample", "wave_positions", "WavePositions", "away_from_waves",
    "sedov_shock_radius", "sedov_profile", "sedov_xi0",
    "noh_solution",
    "l1_error", "l1_errors", "riemann_at", "sedov_at", "noh_at",
    "lane_emden", "stars", "lane_emden_solve", "polytrope_structure", "StarProfile",
    "white_dwarf_structure", "chandrasekhar_mass", "radial_modes", "fundamental_period",
]
