r"""Two stars on a circular Keplerian orbit, in the centre-of-mass frame (3D); see :class:`StarBinary`."""

from __future__ import annotations

import math
from typing import Literal, Optional

import numpy as np
from pydantic import Field

from flecsph.core.component import Generator, Params
from flecsph.core.particles import Particles
from flecsph.plugins.generators.lattice import smoothing_lengths

__all__ = ["StarBinary", "StarBinaryParams", "orbit"]


class StarBinaryParams(Params):
    separation: float = Field(
        2.0e9, gt=0.0,
        description="separation a of the two stars' centres of mass (length; cm in CGS)",
    )
    corotating: bool = Field(
        True,
        description="yes: every particle rotates rigidly with the orbital angular velocity "
                    "(v = Omega z x r, tidally locked stars); no: each star moves with its "
                    "orbital velocity, without spin",
    )
    star1_file: Optional[str] = Field(
        None, description="H5part file of a relaxed star 1 (its last step is used); none: generate it"
    )
    star2_file: Optional[str] = Field(
        None, description="H5part file of a relaxed star 2 (its last step is used); none: generate it"
    )
    star_kind: Literal["white_dwarf_star", "polytrope_star"] = Field(
        "white_dwarf_star", description="generator of a star that has no file"
    )
    rho_c1: float = Field(
        3e6, gt=0.0, description="central density of a generated star 1 (mass / length^3; g/cm^3)"
    )
    rho_c2: float = Field(
        1e7, gt=0.0, description="central density of a generated star 2 (mass / length^3; g/cm^3)"
    )
    n_particles1: int = Field(
        10000, ge=8, le=100_000_000, description="target particle number of a generated star 1"
    )
    n_particles2: int = Field(
        10000, ge=8, le=100_000_000, description="target particle number of a generated star 2"
    )
    gamma: float = Field(
        5.0 / 3.0, gt=1.2, le=10.0,
        description="polytropic exponent of generated polytrope stars (dimensionless)",
    )
    K: float = Field(
        1e12, gt=0.0, description="polytropic constant of generated polytrope stars (P / rho^gamma)"
    )
    lattice_type: Literal[0, 1, 2] = Field(
        2, description="lattice of generated stars: 0 cubic, 1 HCP, 2 FCC"
    )
    placement: Literal["stretched", "density_weighted"] = Field(
        "stretched", description="particle placement of generated stars (see polytrope_star)"
    )
    box_margin: float = Field(
        1.0, ge=0.0, le=100.0,
        description="the reported box extends this many times the larger star's radius beyond the stars",
    )


def orbit(m1: float, m2: float, separation: float, G: float):
    """Circular Kepler orbit in the centre-of-mass frame, along x, angular velocity along +z.

    Returns ``(X1, X2, V1, V2, Omega)``: centres ``X1 = (-a m2/M, 0, 0)``,
    ``X2 = (a m1/M, 0, 0)``, velocities ``V = Omega z x X`` with
    ``Omega = sqrt(G M / a**3)``, so the relative speed is ``sqrt(G M / a)``
    and ``m1 V1 + m2 V2 = 0``.
    """
    total = m1 + m2
    omega = math.sqrt(G * total / separation**3)
    x1 = np.array([-separation * m2 / total, 0.0, 0.0])
    x2 = np.array([separation * m1 / total, 0.0, 0.0])
    v1 = np.array([0.0, omega * x1[0], 0.0])
    v2 = np.array([0.0, omega * x2[0], 0.0])
    return x1, x2, v1, v2, omega


def _recentred(part: Particles) -> Particles:
    """The star moved to its centre of mass and brought to rest (its bulk velocity removed)."""
    m = part.m
    total = m.sum()
    part.x = part.x - (m[:, None] * part.x).sum(axis=0) / total
    part.v = part.v - (m[:, None] * part.v).sum(axis=0) / total
    return part


class StarBinary(Generator):
    r"""Two stars on a circular orbit of separation a in their centre-of-mass frame (3D).

    Each star is read from a relaxed snapshot (``star1_file``, ``star2_file``:
    the last step of an H5part file) or generated (``star_kind``:
    ``white_dwarf_star`` with the run's white_dwarf EOS, or ``polytrope_star``
    with ``gamma``, ``K``; central densities ``rho_c1``, ``rho_c2``).  Each is
    moved to its own centre of mass and brought to rest, then placed at
    ``X1 = (-a M2/M, 0, 0)``, ``X2 = (a M1/M, 0, 0)`` with ``M = M1 + M2``, and
    given the Kepler orbit ``Omega = sqrt(G M / a**3)`` about z (Kepler's third
    law for point masses): without ``corotating`` each particle takes its
    star's velocity ``V = Omega z x X`` (speeds ``sqrt(G M / a) M2/M`` and
    ``... M1/M``), with it every particle the rigid rotation ``v = Omega z x x``
    (both stars tidally locked, as in the paper's sec. 3.3).  Total momentum is
    zero and the centre of mass is at the origin to round-off; without
    corotation the angular momentum is exactly the point-mass ``mu a**2 Omega``
    (``mu = M1 M2 / M``).  Ids: star 1 keeps 0..N1-1, star 2 follows; the field
    ``star`` is 1 or 2.  The separation must exceed the sum of the radii (no
    check of Roche-lobe overflow: a merger set-up overflows on purpose).
    """

    name = "wd_binary"
    summary = "two (white-dwarf or polytrope) stars on a circular Kepler orbit, optionally corotating"
    citation = (
        "Loiseau J. et al., SoftwareX 12, 100602 (2020), sec. 3.3; Rasio F.A., Shapiro S.L., "
        "ApJ 438, 887 (1995)"
    )
    Params = StarBinaryParams
    dimensions = (3,)
    size_options = ("n_particles1", "n_particles2")

    def estimate_particles(self, config) -> int | None:
        """The generated stars' n_particles; a star from a file: unknown (None)."""
        p = self.params
        if p.star1_file is not None or p.star2_file is not None:
            return None
        return p.n_particles1 + p.n_particles2

    def _star(self, config, which: int) -> tuple[Particles, float]:
        """Star ``which`` (1 or 2) at rest at the origin, and its radius (the farthest particle)."""
        p = self.params
        path = p.star1_file if which == 1 else p.star2_file
        if path is not None:
            from pathlib import Path

            from flecsph.core.io.h5part import read_snapshot

            if not Path(path).is_file():
                raise ValueError(f"wd_binary: generator.star{which}_file = {path!r}: no such file "
                                 "(relax a star first, e.g. examples/white_dwarf_relax.par)")
            allow = bool(getattr(getattr(config, "input", None), "allow_external", False))
            part, _info = read_snapshot(path, allow_external=allow)
            if part.dim != 3:
                raise ValueError(f"wd_binary: star{which}_file {path!r} is {part.dim}D, a 3D star is needed")
        else:
            from flecsph.plugins.generators.star import PolytropeStar, WhiteDwarfStar

            rho_c = p.rho_c1 if which == 1 else p.rho_c2
            count = p.n_particles1 if which == 1 else p.n_particles2
            common = dict(rho_c=rho_c, n_particles=count, lattice_type=p.lattice_type,
                          placement=p.placement, box_margin=0.0)
            if p.star_kind == "white_dwarf_star":
                gen = WhiteDwarfStar(**common)
            else:
                gen = PolytropeStar(gamma=p.gamma, K=p.K, **common)
            try:
                part = gen.generate(config)
            except ValueError as exc:
                raise ValueError(f"wd_binary, star {which}: {exc}") from None
        part = _recentred(part)
        radius = float(np.sqrt(np.max(np.sum(part.x**2, axis=1))))
        return part, radius

    def generate(self, config) -> Particles:
        if config.dimension != 3:
            raise ValueError(f"wd_binary is a 3D set-up: set dimension = 3 (got {config.dimension})")
        p = self.params
        s1, r1 = self._star(config, 1)
        s2, r2 = self._star(config, 2)
        m1, m2 = float(s1.m.sum()), float(s2.m.sum())
        if p.separation <= r1 + r2:
            raise ValueError(
                f"wd_binary: separation = {p.separation:.4g} but the stars' radii add to {r1 + r2:.4g}: "
                f"raise separation"
            )
        x1, x2, v1, v2, omega = orbit(m1, m2, p.separation, config.gravity.G)
        n1, n2 = s1.n, s2.n
        part = Particles(n1 + n2, 3)
        part.x = np.concatenate([s1.x + x1, s2.x + x2])
        if p.corotating:
            x = part.x
            part.v = omega * np.stack([-x[:, 1], x[:, 0], np.zeros(len(x))], axis=1)
        else:
            part.v = np.concatenate([np.broadcast_to(v1, (n1, 3)), np.broadcast_to(v2, (n2, 3))])
        for name in ("m", "rho", "u", "P"):
            setattr(part, name, np.concatenate([getattr(s1, name), getattr(s2, name)]))
        h = np.concatenate([s1.h, s2.h])
        part.h = np.where(h > 0, h, smoothing_lengths(config, part.m, part.rho))
        part.id = np.arange(n1 + n2, dtype=np.int64)
        star = part.require("star")
        star[:n1], star[n1:] = 1.0, 2.0
        # the box: around both stars, a margin of box_margin times the larger radius
        reach = max(r1, r2) * (1.0 + p.box_margin)
        lo = np.minimum(x1, x2) - reach
        hi = np.maximum(x1, x2) + reach
        self.box = (lo, hi)
        self.masses = (m1, m2)
        self.radii = (r1, r2)
        self.omega = omega
        self.counts = (n1, n2)
        return part
