r"""The Sedov--Taylor blast wave in 1D, 2D and 3D (FleCSPH's ``sedov`` generator); see :class:`Sedov`."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from flecsph.core.component import Generator, Params
from flecsph.core.particles import Particles
from flecsph.plugins.generators.lattice import (
    adiabatic_index,
    estimate_ball_count,
    estimate_box_count,
    fill_box,
    smoothing_lengths,
    sphere,
)

__all__ = ["Sedov", "SedovParams"]


class SedovParams(Params):
    lattice_nx: int = Field(
        32, ge=2, le=100_000,
        description="particles along box_length (or the sphere's diameter); spacing s = length / lattice_nx",
    )
    lattice_type: Literal[0, 1, 2] = Field(
        0, description="0: cubic; 1: triangular (2D) / HCP (3D); 2: triangular (2D) / FCC (3D)"
    )
    domain_type: Literal[0, 1] = Field(0, description="0: box; 1: sphere (circle in 2D) of radius sphere_radius")
    box_length: float = Field(1.0, ge=1e-30, le=1e30, description="extent along x (length); 1e-30 to 1e30")
    box_width: float = Field(1.0, ge=1e-30, le=1e30, description="extent along y, 2D and 3D (length); 1e-30 to 1e30")
    box_height: float = Field(1.0, ge=1e-30, le=1e30, description="extent along z, 3D (length); 1e-30 to 1e30")
    sphere_radius: float = Field(0.5, ge=1e-30, le=1e30, description="radius of the domain when domain_type = 1 (length); 1e-30 to 1e30")
    rho_initial: float = Field(1.0, gt=0, description="density of the medium")
    pressure_initial: float = Field(
        1e-5, gt=0, description="pressure of the (cold) medium; small against the blast's"
    )
    sedov_blast_energy: float = Field(1.0, gt=0, description="total internal energy injected, E (energy)")
    sedov_blast_radius: float = Field(
        2.0, gt=0, le=1000,
        description="radius of the injection region in units of the particle spacing s",
    )
    blast_profile: Literal["uniform", "kernel"] = Field(
        "uniform",
        description="uniform: equal specific energy in the blast region; kernel: weights f(r / r_blast) "
                    "of the selected kernel",
    )
    lattice_perturbation_amplitude: float = Field(
        0.0, ge=0, lt=0.5, description="random jitter of the lattice, in units of the spacing"
    )
    seed: int = Field(0, ge=0, description="seed of the jitter (numpy default_rng)")


class Sedov(Generator):
    r"""The Sedov--Taylor blast wave in 1D, 2D and 3D (FleCSPH's ``sedov`` generator).

    A uniform, cold medium (``rho_initial``, ``pressure_initial``) at rest fills a
    box ``[-box_length/2, box_length/2) x [-box_width/2, ...) x [-box_height/2,
    ...)`` (``domain_type = 0``) or a ball of radius ``sphere_radius``
    (``domain_type = 1``), both centred on the origin.  The energy
    ``E = sedov_blast_energy`` is deposited as internal energy in the particles
    within ``r_b = sedov_blast_radius * s`` of the origin (``s`` the lattice
    spacing), FleCSPH's point-like explosion.  The blast then follows the
    self-similar solution (Sedov 1959; Taylor 1950)::

        r_shock(t) = xi_0 (E t**2 / rho_0)**(1 / (D + 2))

    Energy deposition (``blast_profile``), with ``u_0 = P_0 / ((gamma - 1) rho_0)``
    the background and ``w_i`` a weight per blast particle::

        u_i = u_0 + E w_i / sum_j m_j w_j

    - ``uniform``: ``w_i = 1``: the same specific energy for every blast particle
      (FleCSPH adds ``E / N_blast`` to u of each; with equal masses that is ours
      up to the factor m, so ours injects exactly E);
    - ``kernel``: ``w_i = f(r_i / r_b)``, the selected kernel's shape, so the
      deposit is smooth and centrally peaked instead of a top hat (the usual
      SPH practice of spreading the blast over about one smoothing length:
      set ``sedov_blast_radius`` to about ``h / s``).

    Either way the injected internal energy ``sum_i m_i (u_i - u_0)`` equals E
    to round-off.  At least one particle must lie within ``r_b``; with the
    default cell-centred lattice and an even ``lattice_nx`` the centre is a cell
    corner, the ``2**D`` nearest particles at ``sqrt(D)/2 s``.

    Spacing: ``s = box_length / lattice_nx`` (box) or ``2 sphere_radius /
    lattice_nx`` (ball); FleCSPH uses ``... / (lattice_nx - 1)`` for a lattice
    that touches both faces, ours is cell-centred.  Masses: ``m = rho_initial /
    n(s)`` with ``n(s)`` the lattice's exact number density (lattice module), so
    the density is exactly ``rho_initial`` throughout and, in a box, the total
    mass is ``rho_initial * volume``; in a ball the total mass is
    ``rho_initial * N / n(s)``, which differs from ``rho_initial`` times the
    ball's volume by the surface particles (order ``s / R``).
    """

    name = "sedov"
    summary = "Sedov-Taylor blast wave: energy E in the particles within sedov_blast_radius of the centre"
    citation = (
        "Sedov L.I., Similarity and Dimensional Methods in Mechanics (1959); "
        "Taylor G.I., Proc. R. Soc. A 201, 159 (1950); FleCSPH app/id_generators/sedov"
    )
    Params = SedovParams
    size_options = ("lattice_nx", "box_width", "box_height", "box_length", "sphere_radius")

    def estimate_particles(self, config) -> int:
        """``n(s)`` times the box's (or ball's) volume, ``s = length / lattice_nx``."""
        p = self.params
        dim = config.dimension
        if p.domain_type == 1:
            return estimate_ball_count(dim, p.sphere_radius, 2.0 * p.sphere_radius / p.lattice_nx,
                                       p.lattice_type)
        extent = [p.box_length, p.box_width, p.box_height][:dim]
        return estimate_box_count(extent, p.box_length / p.lattice_nx, p.lattice_type)

    def _lattice(self, config):
        p = self.params
        dim = config.dimension
        jitter = dict(jitter=p.lattice_perturbation_amplitude, seed=p.seed)
        if p.domain_type == 1:
            spacing = 2.0 * p.sphere_radius / p.lattice_nx
            return sphere(np.zeros(dim), p.sphere_radius, spacing, p.lattice_type, **jitter)
        extent = np.array([p.box_length, p.box_width, p.box_height][:dim])
        spacing = p.box_length / p.lattice_nx
        periodic = [config.boundary.periodic_x, config.boundary.periodic_y, config.boundary.periodic_z][:dim]
        return fill_box(-extent / 2, extent / 2, spacing, p.lattice_type, periodic=periodic, **jitter)

    def blast_weights(self, config, r: np.ndarray, r_blast: float) -> np.ndarray:
        """Weights ``w_i`` of the deposit at radii ``r`` (zero outside ``r_blast``)."""
        inside = r < r_blast
        if self.params.blast_profile == "uniform":
            return inside.astype(float)
        kernel = config.component("kernel")
        args = kernel.args()
        shape = type(kernel).shape
        return np.array([shape(q, args) if q < 1.0 else 0.0 for q in r / r_blast])

    def generate(self, config) -> Particles:
        p = self.params
        dim = config.dimension
        gamma = adiabatic_index(config, "sedov")
        lat = self._lattice(config)
        part = Particles(lat.n, dim)
        part.x = lat.x
        # box: N / volume; ball: the lattice's n(s) (module docstring)
        part.m = np.full(lat.n, p.rho_initial / lat.number_density)
        part.rho = np.full(lat.n, p.rho_initial)
        u0 = p.pressure_initial / ((gamma - 1.0) * p.rho_initial)
        r = np.sqrt(np.sum(lat.x**2, axis=1))
        r_blast = p.sedov_blast_radius * lat.spacing
        w = self.blast_weights(config, r, r_blast)
        norm = float(np.sum(part.m * w))
        if norm <= 0.0:
            raise ValueError(
                f"sedov: no particle within sedov_blast_radius = {p.sedov_blast_radius} spacings "
                f"({r_blast:.4g}) of the centre; the nearest is at {r.min():.4g}: raise sedov_blast_radius"
            )
        part.u = u0 + p.sedov_blast_energy * w / norm
        part.P = (gamma - 1.0) * part.rho * part.u
        part.h = smoothing_lengths(config, part.m, part.rho)
        self.box = (lat.lo.copy(), lat.hi.copy())
        self.blast_radius = r_blast
        self.background_u = u0
        return part

    def exact(self, config, x, t):
        """Sedov-Taylor (``flecsph.analytic.sedov``) about the origin, all particles."""
        import numpy as np

        from flecsph.analytic.norms import sedov_at

        p = self.params
        gamma = config.component("eos").params.gamma
        solution = sedov_at(x, t, p.sedov_blast_energy, p.rho_initial, gamma)
        return solution, np.ones(len(x), dtype=bool)
