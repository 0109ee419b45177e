"""The SPH loops: density (and h), and the hydrodynamic forces, composed per selection.

The loops are generated (see :mod:`flecsph.core.compose`) for one dimension, one
set of periodic axes and one selection of kernel, EOS, viscosity and
formulation, so that numba sees and inlines every physics function, and a
scene pays only for what it selects: no viscosity code when viscosity is
``none``, no minimum-image arithmetic on non-periodic axes, ``D`` scalar
coordinates per pair (no 3D work in 1D).  Lines of the templates marked with
``$`` are written once per axis with ``$`` replaced by the axis number.

All loops are gathers over precomputed neighbour lists (CSR; the list of ``a``
holds every ``b`` with ``|r_ab| < max(h_a, h_b)`` and ``a`` itself), parallel
over particles; each iteration writes only its own particle.  Pair terms are
evaluated with the same floating-point operations for ``(a, b)`` and
``(b, a)``, so that the pair forces are exactly antisymmetric and total
momentum is conserved to round-off.

Smoothing lengths (paper eq. 8): ``h = eta * C * (m / rho)^(1/D)`` with ``C`` the
kernel width.  With ``grad_h`` (Springel & Hernquist 2002; Price 2012, sec.
3.1) the density is a gather with the particle's own h, ``rho_a = sum_b m_b
W(r_ab, h_a)``, and h and rho are iterated to self-consistency by
Newton-Raphson; the forces carry the correction factors
``Omega_a = 1 + h_a / (D rho_a) sum_b m_b dW/dh(r_ab, h_a)``.  Without it (FleCSPH),
``rho_a = sum_b m_b W(r_ab, h_ab)`` with ``h_ab = (h_a + h_b)/2`` (eq. 6) and h
follows eq. 8 once per step.
"""

from __future__ import annotations

import re

import numpy as np

from flecsph.core.compose import generate_module

__all__ = ["SPHLoops", "compose_loops"]


def _expand(template: str, dim: int, periodic: tuple) -> str:
    """Repeat ``$`` lines per axis; emit ``%PERIODIC$`` blocks only for periodic axes.

    Consecutive ``%PERIODIC$`` lines form one block (an if/elif), repeated
    whole for each periodic axis.
    """
    out = []
    lines = template.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if "%PERIODIC$" in line:
            block = []
            while i < len(lines) and "%PERIODIC$" in lines[i]:
                block.append(lines[i].replace("%PERIODIC$", ""))
                i += 1
            for d in range(dim):
                if periodic[d]:
                    out.extend(b.replace("$", str(d)) for b in block)
            continue
        if "$" in line:
            out.extend(line.replace("$", str(d)) for d in range(dim))
        else:
            out.append(line)
        i += 1
    return "\n".join(out)


# The separation of a pair, to its minimum image on periodic axes, and its
# square; the same operations for (a, b) and (b, a), so dx_ab = -dx_ba exactly.
_PAIR = """dx$ = x[a, $] - x[b, $]
%PERIODIC$if dx$ > 0.5 * box[$]:
%PERIODIC$    dx$ -= box[$]
%PERIODIC$elif dx$ < -0.5 * box[$]:
%PERIODIC$    dx$ += box[$]
r2 = 0.0
r2 += dx$ * dx$"""


def _insert_pairs(body: str) -> str:
    out = []
    for line in body.splitlines():
        if line.strip() in ("%PAIR%", "%PAIRPK%"):
            indent = line[: len(line) - len(line.lstrip())]
            pair = _PAIR if line.strip() == "%PAIR%" else _PAIR.replace("x[b, $]", "pk[b, $]")
            out.extend(indent + p for p in pair.splitlines())
        else:
            out.append(line)
    return "\n".join(out)


# The force loop reads its neighbour's values from one packed row per particle,
# ``pk[b] = (x, v, then the scalars below)``, 2D + 10 doubles (128 bytes, two cache
# lines, in 3D), instead of from 14 arrays: the neighbours of a particle come in runs
# of a few consecutive particles (a leaf), so each array's cache line was mostly
# fetched for one or two values.  Measured at 1e5 in 3D, 57 listed neighbours, one
# thread: the loads alone (the loop with trivial arithmetic) took 0.11 of the
# loop's 0.19 s.  The packing is part of the loop's first (per-particle) pass.
_PACKED = ("h", "m", "pt", "c", "rho", "alpha", "hinv", "gfac", "P", "u")


def _pack_neighbour_loads(body: str, dim: int) -> str:
    """The force loop's ``name[b]`` loads as ``pk[b, column]``, and the packing lines."""
    for k, name in enumerate(_PACKED):
        body = re.sub(rf"\b{name}\[b\]", f"pk[b, {2 * dim + k}]", body)
    body = re.sub(r"\bv\[b, \$\]", "pk[b, D + $]", body)
    pack = "\n".join(f"        pk[a, {2 * dim + k}] = {name}[a]" for k, name in enumerate(_PACKED))
    return body.replace("%PACK%", pack)


_HEADER = '''
import math
import numpy as np
import numba
from numba import prange

from flecsph.core import jit as _jit  # noqa: F401  (cache in the flecsph cache folder, compile lock)
from {mod0} import {cls0} as _kernel
from {mod1} import {cls1} as _eos
from {mod2} import {cls2} as _visc
from {mod3} import {cls3} as _form
from flecsph.core.compose import jittable as _jittable
_shape = numba.njit(inline="always")(_jittable(_kernel.shape))
_dshape = numba.njit(inline="always")(_jittable(_kernel.dshape))
_pressure = numba.njit(inline="always")(_jittable(_eos.pressure))
_sound = numba.njit(inline="always")(_jittable(_eos.sound_speed))
_pi_ab = numba.njit(inline="always")(_jittable(_visc.pi_ab))
_pterm = numba.njit(inline="always")(_jittable(_form.pressure_term))
D = %DIM%
'''

# Density with the particle's own h (grad-h), h iterated per particle by
# Newton-Raphson on g(h) = rho_sum(h) - m (eta C / h)^D (Price 2012, sec. 3.1):
# rho_a depends only on h_a (a gather), so each particle converges on its own.
_DENSITY_GATHER = '''
@numba.njit(cache=True, parallel=%PARALLEL%)
def density_gather(x, m, h, hsearch, off, nbr, box, sigma, kargs, etac, tol, maxit,
                   rho, omega, iters):
    n = x.shape[0]
    for a in prange(n):
        ha = h[a]
        it = 0
        itmax = maxit
        lin = math.sqrt(tol)
        while True:
            hinv = 1.0 / ha
            ha2 = ha * ha
            s = 0.0
            ds = 0.0
            for j in range(off[a], off[a + 1]):
                b = nbr[j]
                %PAIR%
                if r2 < ha2:
                    q = math.sqrt(r2) * hinv
                    f = _shape(q, kargs)
                    s += m[b] * f
                    ds -= m[b] * (D * f + q * _dshape(q, kargs))
            hd = sigma * hinv ** D
            dens = s * hd
            drho = ds * hd * hinv
            if it >= itmax:
                break
            target = m[a] * (etac * hinv) ** D
            g = dens - target
            gp = drho + D * target * hinv
            if gp > 0.0:
                hnew = ha - g / gp
            else:
                # rho_sum - target rises through its root; where its slope is not
                # positive (noise, few neighbours) step towards the root by sign
                hnew = 1.2 * ha if g < 0.0 else 0.8 * ha
            # damp: h changes by at most 20 per cent per iteration
            if hnew > 1.2 * ha:
                hnew = 1.2 * ha
            elif hnew < 0.8 * ha:
                hnew = 0.8 * ha
            if hnew > hsearch[a]:
                hnew = hsearch[a]
            it += 1
            if abs(hnew - ha) <= tol * ha:
                # converged: keep this h with the sums made with it (rho, Omega
                # exactly consistent; eq. 8 met to tol) rather than pay one more pass
                break
            if abs(hnew - ha) <= lin * ha:
                # one Newton step from converged: take it and move rho along its
                # tangent, rho(h + dh) = rho + drho/dh dh + O(dh^2), an error below
                # tol since dh <= sqrt(tol) h; saves the confirming pass
                dens += drho * (hnew - ha)
                ha = hnew
                break
            ha = hnew
        h[a] = ha
        rho[a] = dens
        omega[a] = 1.0 + ha * drho / (D * dens)
        iters[a] = it
'''

# Density with the symmetrised h_ab (FleCSPH, eq. 6).
_DENSITY_SYMMETRIC = '''
@numba.njit(cache=True, parallel=%PARALLEL%)
def density_symmetric(x, m, h, off, nbr, box, sigma, kargs, rho):
    n = x.shape[0]
    for a in prange(n):
        s = 0.0
        for j in range(off[a], off[a + 1]):
            b = nbr[j]
            hab = 0.5 * (h[a] + h[b])
            %PAIR%
            if r2 < hab * hab:
                hinv = 1.0 / hab
                s += m[b] * sigma * hinv ** D * _shape(math.sqrt(r2) * hinv, kargs)
        rho[a] = s
'''

_EOS_LOOP = '''
@numba.njit(cache=True, parallel=%PARALLEL%)
def eos(rho, u, eargs, P, c):
    for a in prange(rho.shape[0]):
        P[a] = _pressure(rho[a], u[a], eargs)
        c[a] = _sound(rho[a], u[a], eargs)
'''

# Forces: eqs. (4), (5) (internal energy) or (7) (total energy), with grad-h.
_FORCES = '''
@numba.njit(cache=True, parallel=%PARALLEL%)
def forces(x, v, u, m, h, rho, P, c, omega, alpha, off, nbr, box, sigma, kargs, vargs, fargs,
           cond, acc, dudt, vsig, divv, hinv, gfac, pt, pk):
    n = x.shape[0]
    # per-particle factors once, not per pair: 1/h, sigma / h^(D+1), P/(Omega rho^2);
    # and every neighbour-side value packed in one row per particle (see _PACKED)
    for a in prange(n):
        hinv[a] = 1.0 / h[a]
        gfac[a] = sigma * hinv[a] ** (D + 1)
        pt[a] = _pterm(P[a], rho[a], omega[a], fargs)
        pk[a, $] = x[a, $]
        pk[a, D + $] = v[a, $]
%PACK%
    for a in prange(n):
        ha = h[a]
        pa = pt[a]
        acc$ = 0.0
        du = 0.0
        dv = 0.0
        vmax = c[a]
        for j in range(off[a], off[a + 1]):
            b = nbr[j]
            if b == a:
                continue
            %PAIRPK%
            hb = h[b]
            if r2 >= ha * ha and r2 >= hb * hb:
                continue
            r = math.sqrt(r2)
            if r == 0.0:
                continue
%GRADIENTS%
            pb = pt[b]
            dv$ = v[a, $] - v[b, $]
            vr = 0.0
            vr += dv$ * dx$
            w = vr / r
            cab = c[a] + c[b]
            sig = cab - 3.0 * w if w < 0.0 else cab
            if sig > vmax:
                vmax = sig
            dwbar = 0.5 * (dwa + dwb)
%VISCOSITY%
            dv += m[b] * vr * dwa / r
            # antisymmetric in (a, b): the same operations give the same magnitude
            s = (pa * dwa + pb * dwb + pi * dwbar) / r
            acc$ -= m[b] * s * dx$
%ENERGY%
%CONDUCTIVITY%
        acc[a, $] = acc$
        dudt[a] = du
        vsig[a] = vmax
        # div v_a = -1/(Omega_a rho_a) sum_b m_b v_ab . grad_a W (Price 2012 eq. 79),
        # used to predict h for the next step
        divv[a] = -dv / (omega[a] * rho[a])
'''

_GRAD_H = '''            if r2 < ha * ha:
                dwa = gfac[a] * _dshape(r * hinv[a], kargs)
            else:
                dwa = 0.0
            if r2 < hb * hb:
                dwb = gfac[b] * _dshape(r * hinv[b], kargs)
            else:
                dwb = 0.0'''

_GRAD_SYMMETRIC = '''            hab = 0.5 * (ha + hb)
            if r2 < hab * hab:
                hinv = 1.0 / hab
                dwa = sigma * hinv ** (D + 1) * _dshape(r * hinv, kargs)
            else:
                dwa = 0.0
            dwb = dwa'''

_VISC_ON = '''            pi = _pi_ab(vr, r2, 0.5 * (ha + hb), 0.5 * (rho[a] + rho[b]), 0.5 * cab,
                        0.5 * (alpha[a] + alpha[b]), vargs)'''
_VISC_OFF = '''            pi = 0.0'''

# internal energy, eq. (4) (with grad-h: Price 2012 eq. 35)
_ENERGY_INTERNAL = '''            du += m[b] * (pa * dwa + 0.5 * pi * dwbar) / r * vr'''
# total energy, eq. (7)
_ENERGY_TOTAL = '''            vbx = 0.0
            vbx += v[b, $] * dx$
            vax = 0.0
            vax += v[a, $] * dx$
            du -= m[b] * (pa * dwa * vbx + pb * dwb * vax + 0.5 * pi * dwbar * (vax + vbx)) / r'''


# Artificial conductivity (Price 2008, eq. 28; signal speed eq. 30 for hydro):
#   du_a/dt += sum_b m_b alpha_u v_sig^u (u_a - u_b) / rho_ab * dW_ab/dr,
#   v_sig^u = sqrt(|P_a - P_b| / rho_ab)
# antisymmetric in (a, b), so it only moves energy between particles.
_CONDUCTIVITY_ON = '''            rbar = 0.5 * (rho[a] + rho[b])
            du += m[b] * cond * math.sqrt(abs(P[a] - P[b]) / rbar) * (u[a] - u[b]) / rbar * dwbar'''

# Per-particle velocity divergence and curl (gather with h_a, grad-h corrected):
#   div v_a = -1/(Omega_a rho_a) sum_b m_b v_ab . grad_a W(h_a)
# (Price 2012, eq. 79), and |curl v_a| likewise; used by viscosity switches.
_GRADIENTS_LOOP = '''
@numba.njit(cache=True, parallel=%PARALLEL%)
def velocity_gradients(x, v, m, h, rho, omega, off, nbr, box, sigma, kargs, div, curl):
    n = x.shape[0]
    for a in prange(n):
        ha = h[a]
        hinv = 1.0 / ha
        d = 0.0
        cz = 0.0
        cx = 0.0
        cy = 0.0
        for j in range(off[a], off[a + 1]):
            b = nbr[j]
            if b == a:
                continue
            %PAIR%
            if r2 >= ha * ha or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            dw = sigma * hinv ** (D + 1) * _dshape(r * hinv, kargs) / r
            dv$ = v[a, $] - v[b, $]
            vr = 0.0
            vr += dv$ * dx$
            d -= m[b] * vr * dw
%CURL%
        norm = 1.0 / (omega[a] * rho[a])
        div[a] = d * norm
        curl[a] = math.sqrt(cx * cx + cy * cy + cz * cz) * norm
'''
_CURL = {1: "",
         2: "            cz -= m[b] * (dv0 * dx1 - dv1 * dx0) * dw",
         3: "            cx -= m[b] * (dv1 * dx2 - dv2 * dx1) * dw\n"
            "            cy -= m[b] * (dv2 * dx0 - dv0 * dx2) * dw\n"
            "            cz -= m[b] * (dv0 * dx1 - dv1 * dx0) * dw"}

_SWITCH_LOOP = '''
_update_alpha = numba.njit(inline="always")(_jittable(_visc.update_alpha))


@numba.njit(cache=True, parallel=%PARALLEL%)
def update_alpha(alpha, div, ddiv, curl, length, c, vsig, dt, vargs):
    for a in prange(alpha.shape[0]):
        alpha[a] = _update_alpha(alpha[a], div[a], ddiv[a], curl[a], length[a], c[a], vsig[a],
                                 dt, vargs)
'''


class SPHLoops:
    """The compiled loops of one selection, with the constants they need."""

    def __init__(self, module, kernel, eos, viscosity, formulation, dim, grad_h):
        self.module = module
        self.kernel, self.eos, self.viscosity, self.formulation = kernel, eos, viscosity, formulation
        self.dim = dim
        self.grad_h = grad_h
        self.sigma = float(kernel.normalisation(dim))
        self.kargs = tuple(float(a) for a in kernel.args())
        self.eargs = tuple(float(a) for a in eos.args())
        self.vargs = tuple(float(a) for a in viscosity.args())
        self.fargs = tuple(float(a) for a in formulation.args())
        self.conductivity = float(getattr(formulation.params, "conductivity", 0.0))
        self._scratch = None

    def density_gather(self, x, m, h, hsearch, off, nbr, box, etac, tol, maxit, rho, omega, iters):
        """rho, Omega and (if maxit > 0) self-consistent h, in place."""
        self.module.density_gather(x, m, h, hsearch, off, nbr, box, self.sigma, self.kargs,
                                   float(etac), float(tol), int(maxit), rho, omega, iters)

    def density_symmetric(self, x, m, h, off, nbr, box, rho):
        self.module.density_symmetric(x, m, h, off, nbr, box, self.sigma, self.kargs, rho)

    def eos_update(self, rho, u, P, c):
        self.module.eos(rho, u, self.eargs, P, c)

    def forces(self, x, v, u, m, h, rho, P, c, omega, alpha, off, nbr, box, acc, dudt, vsig, divv):
        n = x.shape[0]
        if self._scratch is None or self._scratch[0].shape[0] != n:
            # kept between calls: the first write to fresh pages is slow here (see
            # core/traversal.py); the packed rows start on a 64-byte boundary
            width = 2 * self.dim + len(_PACKED)
            flat = np.empty(n * width + 8)
            skip = (-flat.ctypes.data % 64) // 8
            packed = flat[skip:skip + n * width].reshape(n, width)
            self._scratch = (np.empty(n), np.empty(n), np.empty(n), packed)
        self.module.forces(x, v, u, m, h, rho, P, c, omega, alpha, off, nbr, box, self.sigma,
                           self.kargs, self.vargs, self.fargs, self.conductivity, acc, dudt, vsig,
                           divv, *self._scratch)

    def velocity_gradients(self, x, v, m, h, rho, omega, off, nbr, box, div, curl):
        self.module.velocity_gradients(x, v, m, h, rho, omega, off, nbr, box, self.sigma,
                                       self.kargs, div, curl)

    def update_alpha(self, alpha, div, ddiv, curl, length, c, vsig, dt):
        self.module.update_alpha(alpha, div, ddiv, curl, length, c, vsig, float(dt), self.vargs)


def compose_loops(kernel, eos, viscosity, formulation, dim: int, periodic, parallel: bool = True,
                  grad_h: bool = True, energy: str = "internal") -> SPHLoops:
    """Generate (or find in the cache) and import the loops for this selection."""
    periodic = tuple(bool(p) for p in periodic)
    gradients = _GRAD_H if grad_h else _GRAD_SYMMETRIC
    visc = _VISC_ON if viscosity.active else _VISC_OFF
    if energy not in ("internal", "total"):
        raise ValueError(f"energy must be 'internal' or 'total', not {energy!r}")
    energy_src = _ENERGY_INTERNAL if energy == "internal" else _ENERGY_TOTAL
    forces = _FORCES.replace("%GRADIENTS%", gradients).replace("%VISCOSITY%", visc)
    forces = forces.replace("%ENERGY%", energy_src)
    conduct = float(getattr(formulation.params, "conductivity", 0.0)) > 0.0
    forces = forces.replace("%CONDUCTIVITY%", _CONDUCTIVITY_ON if conduct else "")
    forces = _pack_neighbour_loads(forces, dim)
    body = _HEADER + (_DENSITY_GATHER if grad_h else _DENSITY_SYMMETRIC) + _EOS_LOOP + forces
    switch = viscosity.active and viscosity.switch
    if switch:  # compiled only for a viscosity with a per-particle switch
        body += _GRADIENTS_LOOP.replace("%CURL%", _CURL[dim]) + _SWITCH_LOOP
    body = body.replace("%DIM%", str(dim)).replace("%PARALLEL%", str(bool(parallel)))
    source = _expand(_insert_pairs(body), dim, periodic)
    tag = f"sph{dim}d"
    module = generate_module(source, [type(kernel), type(eos), type(viscosity), type(formulation)],
                             tag, parallel=parallel)
    return SPHLoops(module, kernel, eos, viscosity, formulation, dim, grad_h)
