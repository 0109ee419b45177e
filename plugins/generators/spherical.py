r"""Spherical density profiles and the lattices that follow them (FleCSPH's
``include/physics/density_profiles.h`` and ``include/lattice.h`` types 3 and 4).

Profiles are functions of ``x = r / R`` normalised, as FleCSPH's, to unit mass in
the unit ball (``int_0^1 rho(x) dV = 1``): ``constant`` (``3 / (4 pi)`` in 3D),
``parabolic`` (``15 / (8 pi) (1 - x^2)``), ``mesa`` (flat to ``1 - q``, then
``rho0 (1 - (x - 1 + q)^2 / q^2)``, ``q = mesa_rim_width``) and ``from file`` (a
table ``r/R, rho R^3/M, m/M, drho/dr R^4/M``, FleCSPH's format, read with its
4-point Lagrange interpolation).  A physical profile is ``rho_initial *
f(x) / f(0)``: ``rho_initial`` is the central density.

Lattices for a ball of radius R (equal masses, the profile's mass):

- type 3, *icosahedral shells*: FleCSPH's counts, ``N_k = 12 + 30 (k-1) + 10 (k-1)(k-2)``
  particles in shell ``k`` (1 at the centre), ``K = (lattice_nx - 1) / 2`` shells;
  each shell sits at the radius that halves its mass interval of the profile, so the
  shells carry the profile; within a shell the particles lie on a Fibonacci spiral
  (rotated at random per shell; FleCSPH projects an icosahedron's triangulation,
  which gives the same counts);
- type 4, *random*: ``lattice_nx^D`` particles by rejection from the profile
  (FleCSPH's ``generator_random_lattice``; seeded here, FleCSPH seeds by the clock).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

PROFILES = ("constant", "parabolic", "mesa", "from_file")


def _mesa_mass_helper(r: float, q: float, dim: int) -> float:
    dr, r0 = q, 1.0 - q
    if dim == 2:
        return r**2 * (1.0 - (0.5 * r**2 + r0**2) / dr**2) + (0.5 * r0**3 + 4.0 * r**3) * r0 / (3.0 * dr**2)
    return (r0**3 / 3.0 + (r**3 - r0**3) / 3.0 * (1.0 - r0**2 / dr**2)
            + r0 * (r**2 - r0**2) * (r**2 + r0**2) / (2.0 * dr**2) - (r**5 - r0**5) / (5.0 * dr**2))


class RadialProfile:
    """``rho(x)``, ``m(x)`` (enclosed mass fraction) and ``drho/dx`` of one profile."""

    def __init__(self, kind: str, dim: int, rim_width: float = 0.25, table: np.ndarray | None = None):
        self.kind, self.dim, self.q = kind, dim, rim_width
        if kind == "mesa":
            if dim == 1:
                self.rho0 = 0.5 / (1.0 - rim_width / 3.0)
            elif dim == 2:
                self.rho0 = 1.0 / (math.pi * _mesa_mass_helper(1.0, rim_width, 2))
            else:
                self.rho0 = 1.0 / (4.0 * math.pi * _mesa_mass_helper(1.0, rim_width, 3))
        if kind == "from_file":
            if table is None:
                raise ValueError("density_profile = from file needs input_density_file")
            self.table = table

    @staticmethod
    def read_table(path) -> np.ndarray:
        """FleCSPH's profile file: lines with a '#' or blank are skipped, FleCSPH's own
        reader; four numbers per line (r/R, rho R^3/M, m/M, R^4/M drho/dr).  Header
        lines without '#' (the shipped white-dwarf file's) are skipped here too."""
        rows = []
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise ValueError(f"input_density_file = {path}: {exc.strerror or exc}") from None
        for line in text.splitlines():
            if "#" in line or not line.strip():
                continue
            parts = line.split()
            try:
                row = [float(v) for v in parts[:4]]
            except ValueError:
                continue  # a header line
            if len(row) == 4:
                rows.append(row)
        if len(rows) < 4:
            raise ValueError(f"input_density_file = {path}: {len(rows)} rows of 4 numbers; "
                             "FleCSPH's cubic interpolation needs at least 4")
        table = np.array(rows)
        if np.any(np.diff(table[:, 0]) <= 0):
            raise ValueError(f"input_density_file = {path}: the radii (first column) must increase")
        return table

    def _interp(self, x, column: int):
        """FleCSPH's cubic_interp: Lagrange through 4 neighbouring points."""
        xp, yp = self.table[:, 0], self.table[:, column]
        x = np.atleast_1d(np.asarray(x, dtype=float))
        n = len(xp)
        i2 = np.clip(np.searchsorted(xp, x, side="right") - 1, 1, n - 3)
        out = np.zeros_like(x)
        idx = [i2 - 1, i2, i2 + 1, i2 + 2]
        for a in range(4):
            term = yp[idx[a]].copy()
            for b in range(4):
                if a != b:
                    term *= (x - xp[idx[b]]) / (xp[idx[a]] - xp[idx[b]])
            out += term
        return out

    def rho(self, x):
        x = np.asarray(x, dtype=float)
        d = self.dim
        if self.kind == "constant":
            c = {1: 0.5, 2: 1.0 / math.pi, 3: 0.75 / math.pi}[d]
            return np.where(x <= 1.0, c, 0.0)
        if self.kind == "parabolic":
            c = {1: 0.75, 2: 2.0 / math.pi, 3: 15.0 / (8.0 * math.pi)}[d]
            return np.where(x <= 1.0, c * (1.0 - x**2), 0.0)
        if self.kind == "mesa":
            r0 = 1.0 - self.q
            return np.where(x < r0, self.rho0,
                            np.where(x < 0.9999, self.rho0 * (1.0 - (x - r0) ** 2 / self.q**2), 0.0))
        return np.where(x <= self.table[-1, 0], np.maximum(self._interp(x, 1), 0.0), 0.0).reshape(np.shape(x))

    def drho_dx(self, x):
        x = np.asarray(x, dtype=float)
        d = self.dim
        if self.kind == "constant":
            return np.zeros_like(x)
        if self.kind == "parabolic":
            c = {1: 1.5, 2: 4.0 / math.pi, 3: 15.0 / (4.0 * math.pi)}[d]
            return np.where(x <= 1.0, -c * x, 0.0)
        if self.kind == "mesa":
            r0 = 1.0 - self.q
            return np.where((x > r0) & (x < 0.9999), -2.0 * self.rho0 * (x - r0) / self.q**2, 0.0)
        return np.where(x <= self.table[-1, 0], self._interp(x, 3), 0.0).reshape(np.shape(x))

    def mass(self, x):
        """Enclosed mass fraction m(x) / m(1), by quadrature of rho (exact for the
        analytic profiles to 1e-10)."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        grid = np.linspace(0.0, 1.0, 20001)
        shell = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}[self.dim] * grid ** (self.dim - 1)
        dm = self.rho(grid) * shell
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (dm[1:] + dm[:-1]) * np.diff(grid))])
        return np.interp(x, grid, cum / cum[-1])

    def total_mass_unit(self) -> float:
        """Mass of the profile in the unit ball (1 for FleCSPH's normalised profiles)."""
        grid = np.linspace(0.0, 1.0, 20001)
        shell = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}[self.dim] * grid ** (self.dim - 1)
        return float(np.trapezoid(self.rho(grid) * shell, grid))


def shell_count(k: int) -> int:
    """FleCSPH's npart_icosahedral_shell."""
    return 1 if k == 0 else 12 + 30 * (k - 1) + 10 * (k - 1) * (k - 2)


def _fibonacci_sphere(n: int, rng) -> np.ndarray:
    if n == 1:
        return np.zeros((1, 3))
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * i
    r = np.sqrt(1.0 - z * z)
    pts = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    # a random rotation per shell, so no spiral lines up across shells
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return pts @ q.T


def shell_lattice(profile: RadialProfile, radius: float, lattice_nx: int, seed: int = 0) -> np.ndarray:
    """Type 3: FleCSPH's shell counts, radii from the profile's mass (module docstring); 3D."""
    if profile.dim != 3:
        raise ValueError("lattice_type = 3 (icosahedral shells) is 3D only, as in FleCSPH")
    rng = np.random.default_rng(seed)
    shells = max(1, (lattice_nx - 1) // 2)
    counts = np.array([shell_count(k) for k in range(shells + 1)])
    edges = np.concatenate([[0.0], np.cumsum(counts)]) / counts.sum()
    # the shell's radius: where the enclosed mass reaches the middle of its interval
    grid = np.linspace(0.0, 1.0, 20001)
    mgrid = profile.mass(grid)
    pos = [np.zeros((1, 3))]
    for k in range(1, shells + 1):
        target = 0.5 * (edges[k] + edges[k + 1])
        xk = float(np.interp(target, mgrid, grid))
        pos.append(radius * xk * _fibonacci_sphere(int(counts[k]), rng))
    return np.concatenate(pos)


def random_lattice(profile: RadialProfile, radius: float, lattice_nx: int, seed: int = 0) -> np.ndarray:
    """Type 4: lattice_nx^D points drawn from the profile by rejection (FleCSPH's)."""
    dim = profile.dim
    rng = np.random.default_rng(seed)
    n = lattice_nx**dim
    rho_max = float(np.max(profile.rho(np.linspace(0.0, 1.0, 2001))))
    out = np.empty((0, dim))
    while len(out) < n:
        cand = rng.uniform(-radius, radius, size=(2 * n, dim))
        r = np.sqrt(np.sum(cand**2, axis=1))
        keep = (r <= radius) & (rng.uniform(0.0, rho_max, size=len(cand)) <= profile.rho(r / radius))
        out = np.concatenate([out, cand[keep]])
    return out[:n]
