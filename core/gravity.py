"""Self-gravity by the fast multipole method on the hashed tree (3D).

The method is Dehnen's symmetric, mutual FMM (Dehnen 2000, ApJ 536, L39; 2002, JCP
179, 27; 2014, ComAC 1, 1) on the tree of ``core/tree.py``, the dual-tree walk of the
paper (Loiseau et al. 2020, Fig. 2) taken beyond its monopole.

Potential and field
-------------------
With ``phi(x) = -G sum_b m_b g(x - x_b)`` (``g = 1/r`` or its softened form) the
particle ``a`` feels ``acc_a = -grad phi(x_a)`` and ``pot_a = phi(x_a)`` (no self
term); ``potential_energy = 1/2 sum_a m_a pot_a``.

Expansions (Cartesian Taylor series, multi-index notation, ``x^a / a!``)
---------------------------------------------------------------------------
Every node ``B`` carries the multipole moments about its centre of mass ``z_B``,
``M_b = sum_{j in B} m_j (x_j - z_B)^b / b!`` for ``|b| <= order`` (the dipole
vanishes about the com).  For an accepted cell pair ``A, B`` with ``R = z_A - z_B``
and ``D_g = d^g (1/r)(R)`` (McMurchie-Davidson recursion), the field tensors
(local expansion coefficients, ``phi(z_A + s) = -G sum_a C_a s^a / a!``) are

    C^A_a += sum_b (-1)^|b| M^B_b D_{a+b}(R),     C^B_a += (-1)^|a| sum_b M^A_b D_{a+b}(R)

computed once per pair (mutual: one ``D`` for both sides), over the terms with
``|a| + |b| <= p = order + 1`` and ``|b| <= order``.  ``order = 1`` is the monopole
(with the linear tidal term across the sink: force error O(theta^2), like a
Barnes-Hut monopole), ``order = 2`` adds the quadrupole (O(theta^3)), ``order = 3``
the octupole (O(theta^4)).  The truncation is symmetric in ``(a, b)`` and every
expansion is about a centre of mass, so the total force of ``B`` on ``A`` is exactly
minus that of ``A`` on ``B`` (Dehnen 2002, sec. 3.2): linear momentum is conserved to
round-off.  L2L shifts ``C`` exactly (a polynomial re-centred) from parents to
children, top-down over ``level_offsets``; L2P evaluates the polynomial and its
gradient at each particle of a leaf.  Moments are built bottom-up (M2M) inside this
module from the tree's particles and ``node_com``.

Walk and multipole acceptance criterion
---------------------------------------
From the pair (root, root): a cell paired with itself is split into all pairs of
its children (or summed directly if it is a leaf or holds at most ``ncrit`` particles); a pair
``A != B`` is accepted
(M2L) when the paper's geometric criterion holds,

    r_A + r_B < theta |z_A - z_B|,

with ``r`` the tree's ``node_radius`` (an upper bound of the distance from the com
to any particle of the node), and, with kernel softening, also
``|z_A - z_B| - r_A - r_B >= max(hmax_A, hmax_B)`` (every particle pair is then at
least one support radius apart, so multipoles never need softening).  Otherwise, if
both are leaves (or hold at most ``ncrit`` particles) the pair is summed particle by
particle (P2P, mutual), else the larger cell (by radius) is split.  ``theta = 0``
accepts nothing: every interaction is P2P and the result is the exact sum.

Softening
---------
``"none"``: point masses (coincident particles exert no force on each other).
``"kernel"``: the gravity of a smoothed particle whose density is the SPH kernel
``W(r, h)`` (``h`` its support radius): force ``-G m M(q) / r^2``, with
``M(q) = int_0^q 4 pi s^2 sigma f(s) ds`` the enclosed mass fraction, and potential
``-G m psi(q) / h``, ``psi(q) = M(q)/q + int_q^1 4 pi s sigma f(s) ds``; both are
Newtonian for ``r >= h``.  They are tabulated once per kernel with numpy (Gauss-
Legendre per table interval, 2000 intervals) from the kernel's ``shape`` and
``normalisation(3)``, and interpolated by cubic Hermite with the exact derivatives,
so any kernel plugin works with no change here.  A pair uses the mean of the two
softened interactions (Price & Monaghan 2007, MNRAS 374, 1347, eq. 9-10), which keeps
it antisymmetric.

Parallelism
-----------
The walk evaluates each interaction as it finds it (no interaction lists: at ~50
pairs per particle they would cost hundreds of MB at N = 1e6).  The pair (root, root)
is first expanded breadth-first into at least 64 x threads seed pairs; the seeds are
dealt round-robin into 2 chunks per thread, and each chunk walks its seeds in
``prange`` into private accumulators (node field tensors; particle accelerations and
potentials), which are then summed in chunk order: the result is deterministic for a
given thread count.  L2L runs per level, L2P per leaf, both in parallel on large trees.
Below ``PARALLEL_MIN_PARTICLES`` the serial twins run.

Where the time goes
-------------------
Measured at N = 1e5 (Plummer, bucket 16, ncrit 32, 1 thread, CPU time on a loaded Zen
machine with AVX2): at theta 0.5 a particle takes ~1000 P2P particle pairs and 25 M2L,
at theta 0.7 275 and 10.  P2P was ~55% of the time, the walk's decisions ~25% (3.6
million at theta 0.5, 66 ns each, mostly cache misses over five node arrays), M2L
~15% (75 / 107 / 207 ns at order 1 / 2 / 3), moments, L2L and L2P 2-4%.  Hence: the
P2P rows are branch free and vectorised (``_p2p_row``: 9.8 -> 7.7 ns per particle
pair), and the walk reads one packed 64-byte row per node (``_walk_nodes``); together
-27% (order 2, theta 0.5: 1.85 -> 1.35 s; theta 0.7: 0.65 -> 0.47 s).  The vectorised
row is bound by the double ``sqrt`` and ``div`` (4.7 ns per interaction at any row
length here); a float32 ``rsqrt`` with Newton steps reaches 2.9 ns on rows of 64+
sources but not on the walk's rows of ~13 (5 ns), so it is not used.

Public API
----------
``gravity(tree, *, theta=0.5, order=2, softening="none", kernel=None, G=1.0,
parallel=True, ncrit=None) -> GravityResult``, in the tree's sorted order.
``gravity_particles(pos, mass, h=None, *, bucket_size=16, **options) -> GravityResult``
builds the tree and returns the results in the caller's order.
``gravity_direct(pos, mass, h=None, *, softening="none", kernel=None, G=1.0,
targets=None, parallel=True) -> GravityResult`` the exact O(N^2) sum (pair-by-pair,
same softening), optionally only at the particles ``targets``.
``softening_table(kernel) -> SofteningTable`` the kernel's tabulated ``M(q)/q^3`` and
``psi(q)``.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import numba
import numpy as np
from numba import njit, prange

from flecsph.core import jit as _jit  # noqa: F401  (cache in the flecsph cache folder, compile lock)

__all__ = ["GravityResult", "SofteningTable", "gravity", "gravity_particles",
           "gravity_direct", "softening_table", "PARALLEL_MIN_PARTICLES"]

# Smallest N evaluated in parallel: a parallel region costs tens of microseconds on
# an idle machine and up to a scheduler slice on a loaded one; below ~1e4 particles
# the whole evaluation takes a few ms.
PARALLEL_MIN_PARTICLES = 8192
# Intervals of the softening tables (cubic Hermite with exact derivatives: the
# interpolation error is far below 1e-10 for every built-in kernel).
TABLE_INTERVALS = 2000
ORDERS = (0, 1, 2, 3)
# Cells of at most NCRIT particles are summed directly rather than split: at N = 1e5
# (Plummer, 2 threads, bucket 16) ncrit 16 -> 32 took order 3 at theta 0.7 from 1.24
# to 0.87 s with a smaller error (more exact P2P, half the M2L); 64 was 2-3x slower.
# Re-measured with the vectorised P2P (1 thread, order 2, theta 0.7): 32 0.58 s, 64 0.86 s.
NCRIT = 32


# ---------------------------------------------------------------------------
# multi-index tables (plain Python, once per order)
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class _Tables:
    order: int
    P: int                    # highest derivative order: order + 1
    nC: int                   # multi-indices with |a| <= P
    nM: int                   # multi-indices with |b| <= order
    nG: int                   # multi-indices with |a| <= P - 1
    deg: np.ndarray           # (nC,) |a|
    rec_dir: np.ndarray       # (nC,) axis d of the recursion a = (a - e_d) + e_d
    rec_p1: np.ndarray        # (nC,) index of a - e_d
    rec_p2: np.ndarray        # (nC,) index of a - 2 e_d, or -1
    rec_c: np.ndarray         # (nC,) a_d - 1 (float)
    rec_inv: np.ndarray       # (nC,) 1 / a_d (float)
    m2l: np.ndarray           # (k, 3) int: a, b, a + b
    m2l_sign: np.ndarray      # (k, 2) float: (-1)^|b|, (-1)^|a|
    l2l: np.ndarray           # (k, 3) int: target a, source a + b, factor b (|a+b| <= P)
    m2m: np.ndarray           # (k, 3) int: target a + b, source a, factor b (|a+b| <= order)
    grad: np.ndarray          # (nG, 3) int: index of a + e_i


@functools.lru_cache(maxsize=None)
def _tables(order: int) -> _Tables:
    P = order + 1
    midx = [(i, j, deg - i - j) for deg in range(P + 1) for i in range(deg, -1, -1)
            for j in range(deg - i, -1, -1)]
    index = {m: k for k, m in enumerate(midx)}
    nC = len(midx)
    deg = np.array([sum(m) for m in midx], dtype=np.int64)
    nM = int(np.sum(deg <= order))
    nG = int(np.sum(deg <= P - 1))
    rec_dir = np.zeros(nC, dtype=np.int64)
    rec_p1 = np.zeros(nC, dtype=np.int64)
    rec_p2 = np.full(nC, -1, dtype=np.int64)
    rec_c = np.zeros(nC)
    rec_inv = np.ones(nC)
    for k, m in enumerate(midx):
        if k == 0:
            continue
        d = next(i for i in range(3) if m[i] > 0)
        e = list(m)
        e[d] -= 1
        rec_dir[k] = d
        rec_p1[k] = index[tuple(e)]
        if m[d] >= 2:
            e[d] -= 1
            rec_p2[k] = index[tuple(e)]
        rec_c[k] = m[d] - 1
        rec_inv[k] = 1.0 / m[d]

    def add(a, b):
        return tuple(x + y for x, y in zip(a, b))

    m2l, sign, l2l, m2m = [], [], [], []
    for a in midx:
        for b in midx:
            g = add(a, b)
            if sum(g) > P:
                continue
            l2l.append((index[a], index[g], index[b]))
            if sum(g) <= order:
                m2m.append((index[g], index[a], index[b]))
            if sum(b) <= order and sum(b) != 1:  # the dipole vanishes about the com
                m2l.append((index[a], index[b], index[g]))
                sign.append(((-1.0) ** sum(b), (-1.0) ** sum(a)))
    grad = np.zeros((nG, 3), dtype=np.int64)
    for k in range(nG):
        for i in range(3):
            e = list(midx[k])
            e[i] += 1
            grad[k, i] = index[tuple(e)]
    as_int = lambda x: np.array(x, dtype=np.int64).reshape(-1, 3)  # noqa: E731
    return _Tables(order=order, P=P, nC=nC, nM=nM, nG=nG, deg=deg, rec_dir=rec_dir,
                   rec_p1=rec_p1, rec_p2=rec_p2, rec_c=rec_c, rec_inv=rec_inv,
                   m2l=as_int(m2l), m2l_sign=np.array(sign).reshape(-1, 2), l2l=as_int(l2l),
                   m2m=as_int(m2m), grad=grad)


def _generate_m2l_source(order: int) -> str:
    """Source of ``_m2l_pair_<order>``: ``_derivatives`` and the ``m2l`` table of
    ``_tables(order)`` unrolled.  The functions in this file are its output (a test
    checks that they still are); regenerate them with this after changing a table."""
    tb = _tables(order)
    P = tb.P
    L = ['@njit(cache=True)',
         f'def _m2l_pair_{order}(A, B, com, mom, C):',
         f'    """One mutual M2L, order {order} (generated from ``_tables({order})``)."""',
         '    x = com[A, 0] - com[B, 0]',
         '    y = com[A, 1] - com[B, 1]',
         '    z = com[A, 2] - com[B, 2]',
         '    ir2 = 1.0 / (x * x + y * y + z * z)',
         '    w0_0 = np.sqrt(ir2)']
    for n in range(1, P + 1):
        L.append(f'    w{n}_0 = {-(2 * n - 1)}.0 * w{n - 1}_0 * ir2')
    for k in range(1, tb.nC):
        d, p1, p2, c = tb.rec_dir[k], tb.rec_p1[k], tb.rec_p2[k], tb.rec_c[k]
        for n in range(0, P - tb.deg[k] + 1):
            e = f'{"xyz"[d]} * w{n + 1}_{p1}'
            if p2 >= 0:
                e += f' + {c:.1f} * w{n + 1}_{p2}' if c != 1 else f' + w{n + 1}_{p2}'
            L.append(f'    w{n}_{k} = {e}')
    for b in sorted(set(int(b) for b in tb.m2l[:, 1])):
        L.append(f'    ma{b} = mom[A, {b}]')
        L.append(f'    mb{b} = mom[B, {b}]')

    def join(terms):
        s = " ".join(terms)
        return s[2:] if s.startswith("+ ") else "-" + s[2:]

    for a in range(tb.nC):
        ta, tb_ = [], []
        for e in range(tb.m2l.shape[0]):
            if tb.m2l[e, 0] != a:
                continue
            b, g = tb.m2l[e, 1], tb.m2l[e, 2]
            sa, sb = tb.m2l_sign[e]
            ta.append(("+" if sa > 0 else "-") + f" mb{b} * w0_{g}")
            tb_.append(("+" if sb > 0 else "-") + f" ma{b} * w0_{g}")
        L.append(f'    C[A, {a}] += {join(ta)}')
        L.append(f'    C[B, {a}] += {join(tb_)}')
    return "\n".join(L) + "\n"


# ---------------------------------------------------------------------------
# softening tables
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class SofteningTable:
    """Cubic-Hermite tables on ``q = k / n``, ``k = 0..n``: ``table[k] = (F, dF/dq,
    psi, dpsi/dq)`` with ``F(q) = M(q) / q^3`` (the softened ``1/r^3`` times ``h^3``) and
    ``psi(q)`` (the softened ``1/r`` times ``h``); ``mass[k] = M(q_k)``."""

    name: str
    table: np.ndarray
    mass: np.ndarray


def _resolve_kernel(kernel):
    if kernel is None:
        raise ValueError('softening="kernel" needs the run\'s kernel: gravity(..., kernel=...)')
    if isinstance(kernel, str):
        from .registry import get_registry

        kernel = get_registry().get("kernel", kernel)
    if isinstance(kernel, type):
        kernel = kernel()
    if not (hasattr(kernel, "shape") and hasattr(kernel, "normalisation")):
        raise ValueError(f"kernel must be a flecsph Kernel (instance, class or name), not {kernel!r}")
    return kernel


def softening_table(kernel, intervals: int = TABLE_INTERVALS) -> SofteningTable:
    """Tabulate the enclosed mass and the potential of the 3D kernel ``kernel``."""
    kernel = _resolve_kernel(kernel)
    args = tuple(kernel.args()) if hasattr(kernel, "args") else ()
    key = (type(kernel), args, int(intervals))
    return _softening_table_cached(key, kernel)


_TABLE_CACHE: dict = {}


def _softening_table_cached(key, kernel):
    if key in _TABLE_CACHE:
        return _TABLE_CACHE[key]
    n = key[2]
    args = key[1]
    sigma = float(kernel.normalisation(3))
    shape = kernel.shape
    x, w = np.polynomial.legendre.leggauss(8)
    q = np.linspace(0.0, 1.0, n + 1)
    # nodes of every interval, (n, 8)
    a, b = q[:-1, None], q[1:, None]
    s = 0.5 * (b - a) * x[None, :] + 0.5 * (a + b)
    ww = 0.5 * (b - a) * w[None, :]
    f = np.vectorize(lambda v: float(shape(float(v), args)))(s)
    dm = (4.0 * np.pi * sigma * ww * s * s * f).sum(axis=1)      # mass per interval
    dp = (4.0 * np.pi * sigma * ww * s * f).sum(axis=1)          # int 4 pi s rho ds
    M = np.concatenate(([0.0], np.cumsum(dm)))
    outer = np.concatenate((np.cumsum(dp[::-1])[::-1], [0.0]))  # int_q^1
    fq = np.array([float(shape(float(v), args)) for v in q])
    F = np.empty(n + 1)
    dF = np.empty(n + 1)
    F[1:] = M[1:] / q[1:] ** 3
    F[0] = 4.0 * np.pi * sigma * fq[0] / 3.0
    dF[1:] = 4.0 * np.pi * sigma * fq[1:] / q[1:] - 3.0 * F[1:] / q[1:]
    d0 = float(kernel.dshape(0.0, args)) if hasattr(kernel, "dshape") else 0.0
    dF[0] = np.pi * sigma * d0
    psi = np.empty(n + 1)
    psi[1:] = M[1:] / q[1:] + outer[1:]
    psi[0] = outer[0]
    dpsi = -q * F
    table = np.ascontiguousarray(np.stack([F, dF, psi, dpsi], axis=1))
    out = SofteningTable(name=getattr(kernel, "name", type(kernel).__name__), table=table,
                         mass=M)
    _TABLE_CACHE[key] = out
    return out


_NO_TABLE = np.zeros((2, 4))


# ---------------------------------------------------------------------------
# numba: softened pair interaction
# ---------------------------------------------------------------------------

@njit(cache=True, inline="always")
def _hermite(tab, q, col):
    n = tab.shape[0] - 1
    x = q * n
    k = min(int(x), n - 1)
    t = x - k
    t2 = t * t
    t3 = t2 * t
    h00 = 2.0 * t3 - 3.0 * t2 + 1.0
    h10 = t3 - 2.0 * t2 + t
    h01 = -2.0 * t3 + 3.0 * t2
    h11 = t3 - t2
    dq = 1.0 / n
    return (h00 * tab[k, col] + h10 * dq * tab[k, col + 1] + h01 * tab[k + 1, col]
            + h11 * dq * tab[k + 1, col + 1])


@njit(cache=True, inline="always")
def _soft_one(r, h, tab):
    """(softened 1/r^3, softened 1/r) of one particle of support h at distance r."""
    if r >= h:
        ir = 1.0 / r
        return ir * ir * ir, ir
    q = r / h
    ih = 1.0 / h
    return _hermite(tab, q, 0) * ih * ih * ih, _hermite(tab, q, 2) * ih


@njit(cache=True, inline="always")
def _pair(r2, ha, hb, soft, tab):
    """(F, psi) of a pair: force on a is -m_b F dx, potential -m_b psi (G = 1)."""
    if soft:
        r = np.sqrt(r2)
        hm = max(ha, hb)
        if r >= hm:
            ir = 1.0 / r
            return ir * ir * ir, ir
        fa, pa = _soft_one(r, ha, tab)
        fb, pb = _soft_one(r, hb, tab)
        return 0.5 * (fa + fb), 0.5 * (pa + pb)
    if r2 == 0.0:
        return 0.0, 0.0
    ir = 1.0 / np.sqrt(r2)
    return ir * ir * ir, ir


# ---------------------------------------------------------------------------
# numba: direct summation
# ---------------------------------------------------------------------------

@njit(cache=True)
def _direct_one(i, pos, mass, h, soft, tab, acc, pot, row):
    xi = pos[i, 0]
    yi = pos[i, 1]
    zi = pos[i, 2]
    hi = h[i]
    ax = 0.0
    ay = 0.0
    az = 0.0
    p = 0.0
    for j in range(pos.shape[0]):
        if j == i:
            continue
        dx = xi - pos[j, 0]
        dy = yi - pos[j, 1]
        dz = zi - pos[j, 2]
        F, psi = _pair(dx * dx + dy * dy + dz * dz, hi, h[j], soft, tab)
        mf = mass[j] * F
        ax -= mf * dx
        ay -= mf * dy
        az -= mf * dz
        p -= mass[j] * psi
    acc[row, 0] = ax
    acc[row, 1] = ay
    acc[row, 2] = az
    pot[row] = p


@njit(cache=True)
def _direct_serial(pos, mass, h, targets, soft, tab, acc, pot):
    for t in range(targets.shape[0]):
        _direct_one(targets[t], pos, mass, h, soft, tab, acc, pot, t)


@njit(cache=True, parallel=True)
def _direct_parallel(pos, mass, h, targets, soft, tab, acc, pot):
    for tt in prange(targets.shape[0]):
        t = np.int64(tt)
        _direct_one(targets[t], pos, mass, h, soft, tab, acc, pot, t)


# ---------------------------------------------------------------------------
# numba: expansions
# ---------------------------------------------------------------------------

@njit(cache=True, inline="always")
def _monomials(x, y, z, n, rec_dir, rec_p1, rec_inv, out):
    """out[k] = s^a_k / a_k! for the first n multi-indices (s = (x, y, z))."""
    out[0] = 1.0
    for k in range(1, n):
        d = rec_dir[k]
        v = x if d == 0 else (y if d == 1 else z)
        out[k] = out[rec_p1[k]] * v * rec_inv[k]


@njit(cache=True, inline="always")
def _derivatives(x, y, z, P, nC, deg, rec_dir, rec_p1, rec_p2, rec_c, W, D):
    """D[k] = d^a_k (1/r) at (x, y, z), by the McMurchie-Davidson recursion
    R^n_{a+e_d} = R_d R^{n+1}_a + a_d R^{n+1}_{a-e_d}, R^n_0 = (-1)^n (2n-1)!! / r^(2n+1)."""
    r2 = x * x + y * y + z * z
    ir2 = 1.0 / r2
    g = np.sqrt(ir2)
    W[0, 0] = g
    for n in range(1, P + 1):
        g = -(2 * n - 1) * g * ir2
        W[n, 0] = g
    for k in range(1, nC):
        d = rec_dir[k]
        v = x if d == 0 else (y if d == 1 else z)
        p1 = rec_p1[k]
        p2 = rec_p2[k]
        c = rec_c[k]
        for n in range(0, P - deg[k] + 1):
            val = v * W[n + 1, p1]
            if p2 >= 0:
                val += c * W[n + 1, p2]
            W[n, k] = val
    for k in range(nC):
        D[k] = W[0, k]


@njit(cache=True)
def _moment_node(n, pos, mass, first, count, child_first, child_count, com, mom, nM,
                 rec_dir, rec_p1, rec_inv, m2m):
    """M_b of node n about its com: from its particles (leaf) or its children."""
    pw = np.empty(nM)
    for k in range(nM):
        mom[n, k] = 0.0
    cx = com[n, 0]
    cy = com[n, 1]
    cz = com[n, 2]
    if child_count[n] == 0:
        for p in range(first[n], first[n] + count[n]):
            _monomials(pos[p, 0] - cx, pos[p, 1] - cy, pos[p, 2] - cz, nM, rec_dir, rec_p1,
                       rec_inv, pw)
            m = mass[p]
            for k in range(nM):
                mom[n, k] += m * pw[k]
    else:
        for c in range(child_first[n], child_first[n] + child_count[n]):
            _monomials(com[c, 0] - cx, com[c, 1] - cy, com[c, 2] - cz, nM, rec_dir, rec_p1,
                       rec_inv, pw)
            for e in range(m2m.shape[0]):
                mom[n, m2m[e, 0]] += mom[c, m2m[e, 1]] * pw[m2m[e, 2]]


@njit(cache=True, parallel=True)
def _moments_level_parallel(a, b, pos, mass, first, count, child_first, child_count, com,
                            mom, nM, rec_dir, rec_p1, rec_inv, m2m):
    for nn in prange(a, b):
        _moment_node(np.int64(nn), pos, mass, first, count, child_first, child_count, com,
                     mom, nM, rec_dir, rec_p1, rec_inv, m2m)


@njit(cache=True)
def _moments(pos, mass, first, count, child_first, child_count, com, level_offsets, nM,
             rec_dir, rec_p1, rec_inv, m2m, parallel_min):
    nn = first.shape[0]
    mom = np.zeros((nn, nM))
    for lev in range(level_offsets.shape[0] - 2, -1, -1):
        a = level_offsets[lev]
        b = level_offsets[lev + 1]
        if b - a >= parallel_min:
            _moments_level_parallel(a, b, pos, mass, first, count, child_first, child_count,
                                    com, mom, nM, rec_dir, rec_p1, rec_inv, m2m)
        else:
            for n in range(a, b):
                _moment_node(n, pos, mass, first, count, child_first, child_count, com, mom,
                             nM, rec_dir, rec_p1, rec_inv, m2m)
    return mom


# ---------------------------------------------------------------------------
# numba: the dual-tree walk
# ---------------------------------------------------------------------------

# ---------------------------------------------------------------------------
# numba: interaction evaluation
# ---------------------------------------------------------------------------

# The M2L kernels below are generated (straight-line code, one per order) from the
# tables of ``_tables(order)`` by unrolling ``_derivatives`` and the ``m2l`` table:
# 0.5 us per pair for the table-driven loop at order 2 against ~0.1 us unrolled.

@njit(cache=True)
def _m2l_pair_0(A, B, com, mom, C):
    """One mutual M2L, order 0 (generated from ``_tables(0)``)."""
    x = com[A, 0] - com[B, 0]
    y = com[A, 1] - com[B, 1]
    z = com[A, 2] - com[B, 2]
    ir2 = 1.0 / (x * x + y * y + z * z)
    w0_0 = np.sqrt(ir2)
    w1_0 = -1.0 * w0_0 * ir2
    w0_1 = x * w1_0
    w0_2 = y * w1_0
    w0_3 = z * w1_0
    ma0 = mom[A, 0]
    mb0 = mom[B, 0]
    C[A, 0] += mb0 * w0_0
    C[B, 0] += ma0 * w0_0
    C[A, 1] += mb0 * w0_1
    C[B, 1] += -ma0 * w0_1
    C[A, 2] += mb0 * w0_2
    C[B, 2] += -ma0 * w0_2
    C[A, 3] += mb0 * w0_3
    C[B, 3] += -ma0 * w0_3


@njit(cache=True)
def _m2l_pair_1(A, B, com, mom, C):
    """One mutual M2L, order 1 (generated from ``_tables(1)``)."""
    x = com[A, 0] - com[B, 0]
    y = com[A, 1] - com[B, 1]
    z = com[A, 2] - com[B, 2]
    ir2 = 1.0 / (x * x + y * y + z * z)
    w0_0 = np.sqrt(ir2)
    w1_0 = -1.0 * w0_0 * ir2
    w2_0 = -3.0 * w1_0 * ir2
    w0_1 = x * w1_0
    w1_1 = x * w2_0
    w0_2 = y * w1_0
    w1_2 = y * w2_0
    w0_3 = z * w1_0
    w1_3 = z * w2_0
    w0_4 = x * w1_1 + w1_0
    w0_5 = x * w1_2
    w0_6 = x * w1_3
    w0_7 = y * w1_2 + w1_0
    w0_8 = y * w1_3
    w0_9 = z * w1_3 + w1_0
    ma0 = mom[A, 0]
    mb0 = mom[B, 0]
    C[A, 0] += mb0 * w0_0
    C[B, 0] += ma0 * w0_0
    C[A, 1] += mb0 * w0_1
    C[B, 1] += -ma0 * w0_1
    C[A, 2] += mb0 * w0_2
    C[B, 2] += -ma0 * w0_2
    C[A, 3] += mb0 * w0_3
    C[B, 3] += -ma0 * w0_3
    C[A, 4] += mb0 * w0_4
    C[B, 4] += ma0 * w0_4
    C[A, 5] += mb0 * w0_5
    C[B, 5] += ma0 * w0_5
    C[A, 6] += mb0 * w0_6
    C[B, 6] += ma0 * w0_6
    C[A, 7] += mb0 * w0_7
    C[B, 7] += ma0 * w0_7
    C[A, 8] += mb0 * w0_8
    C[B, 8] += ma0 * w0_8
    C[A, 9] += mb0 * w0_9
    C[B, 9] += ma0 * w0_9


@njit(cache=True)
def _m2l_pair_2(A, B, com, mom, C):
    """One mutual M2L, order 2 (generated from ``_tables(2)``)."""
    x = com[A, 0] - com[B, 0]
    y = com[A, 1] - com[B, 1]
    z = com[A, 2] - com[B, 2]
    ir2 = 1.0 / (x * x + y * y + z * z)
    w0_0 = np.sqrt(ir2)
    w1_0 = -1.0 * w0_0 * ir2
    w2_0 = -3.0 * w1_0 * ir2
    w3_0 = -5.0 * w2_0 * ir2
    w0_1 = x * w1_0
    w1_1 = x * w2_0
    w2_1 = x * w3_0
    w0_2 = y * w1_0
    w1_2 = y * w2_0
    w2_2 = y * w3_0
    w0_3 = z * w1_0
    w1_3 = z * w2_0
    w2_3 = z * w3_0
    w0_4 = x * w1_1 + w1_0
    w1_4 = x * w2_1 + w2_0
    w0_5 = x * w1_2
    w1_5 = x * w2_2
    w0_6 = x * w1_3
    w1_6 = x * w2_3
    w0_7 = y * w1_2 + w1_0
    w1_7 = y * w2_2 + w2_0
    w0_8 = y * w1_3
    w1_8 = y * w2_3
    w0_9 = z * w1_3 + w1_0
    w1_9 = z * w2_3 + w2_0
    w0_10 = x * w1_4 + 2.0 * w1_1
    w0_11 = x * w1_5 + w1_2
    w0_12 = x * w1_6 + w1_3
    w0_13 = x * w1_7
    w0_14 = x * w1_8
    w0_15 = x * w1_9
    w0_16 = y * w1_7 + 2.0 * w1_2
    w0_17 = y * w1_8 + w1_3
    w0_18 = y * w1_9
    w0_19 = z * w1_9 + 2.0 * w1_3
    ma0 = mom[A, 0]
    mb0 = mom[B, 0]
    ma4 = mom[A, 4]
    mb4 = mom[B, 4]
    ma5 = mom[A, 5]
    mb5 = mom[B, 5]
    ma6 = mom[A, 6]
    mb6 = mom[B, 6]
    ma7 = mom[A, 7]
    mb7 = mom[B, 7]
    ma8 = mom[A, 8]
    mb8 = mom[B, 8]
    ma9 = mom[A, 9]
    mb9 = mom[B, 9]
    C[A, 0] += mb0 * w0_0 + mb4 * w0_4 + mb5 * w0_5 + mb6 * w0_6 + mb7 * w0_7 + mb8 * w0_8 + mb9 * w0_9
    C[B, 0] += ma0 * w0_0 + ma4 * w0_4 + ma5 * w0_5 + ma6 * w0_6 + ma7 * w0_7 + ma8 * w0_8 + ma9 * w0_9
    C[A, 1] += mb0 * w0_1 + mb4 * w0_10 + mb5 * w0_11 + mb6 * w0_12 + mb7 * w0_13 + mb8 * w0_14 + mb9 * w0_15
    C[B, 1] += -ma0 * w0_1 - ma4 * w0_10 - ma5 * w0_11 - ma6 * w0_12 - ma7 * w0_13 - ma8 * w0_14 - ma9 * w0_15
    C[A, 2] += mb0 * w0_2 + mb4 * w0_11 + mb5 * w0_13 + mb6 * w0_14 + mb7 * w0_16 + mb8 * w0_17 + mb9 * w0_18
    C[B, 2] += -ma0 * w0_2 - ma4 * w0_11 - ma5 * w0_13 - ma6 * w0_14 - ma7 * w0_16 - ma8 * w0_17 - ma9 * w0_18
    C[A, 3] += mb0 * w0_3 + mb4 * w0_12 + mb5 * w0_14 + mb6 * w0_15 + mb7 * w0_17 + mb8 * w0_18 + mb9 * w0_19
    C[B, 3] += -ma0 * w0_3 - ma4 * w0_12 - ma5 * w0_14 - ma6 * w0_15 - ma7 * w0_17 - ma8 * w0_18 - ma9 * w0_19
    C[A, 4] += mb0 * w0_4
    C[B, 4] += ma0 * w0_4
    C[A, 5] += mb0 * w0_5
    C[B, 5] += ma0 * w0_5
    C[A, 6] += mb0 * w0_6
    C[B, 6] += ma0 * w0_6
    C[A, 7] += mb0 * w0_7
    C[B, 7] += ma0 * w0_7
    C[A, 8] += mb0 * w0_8
    C[B, 8] += ma0 * w0_8
    C[A, 9] += mb0 * w0_9
    C[B, 9] += ma0 * w0_9
    C[A, 10] += mb0 * w0_10
    C[B, 10] += -ma0 * w0_10
    C[A, 11] += mb0 * w0_11
    C[B, 11] += -ma0 * w0_11
    C[A, 12] += mb0 * w0_12
    C[B, 12] += -ma0 * w0_12
    C[A, 13] += mb0 * w0_13
    C[B, 13] += -ma0 * w0_13
    C[A, 14] += mb0 * w0_14
    C[B, 14] += -ma0 * w0_14
    C[A, 15] += mb0 * w0_15
    C[B, 15] += -ma0 * w0_15
    C[A, 16] += mb0 * w0_16
    C[B, 16] += -ma0 * w0_16
    C[A, 17] += mb0 * w0_17
    C[B, 17] += -ma0 * w0_17
    C[A, 18] += mb0 * w0_18
    C[B, 18] += -ma0 * w0_18
    C[A, 19] += mb0 * w0_19
    C[B, 19] += -ma0 * w0_19


@njit(cache=True)
def _m2l_pair_3(A, B, com, mom, C):
    """One mutual M2L, order 3 (generated from ``_tables(3)``)."""
    x = com[A, 0] - com[B, 0]
    y = com[A, 1] - com[B, 1]
    z = com[A, 2] - com[B, 2]
    ir2 = 1.0 / (x * x + y * y + z * z)
    w0_0 = np.sqrt(ir2)
    w1_0 = -1.0 * w0_0 * ir2
    w2_0 = -3.0 * w1_0 * ir2
    w3_0 = -5.0 * w2_0 * ir2
    w4_0 = -7.0 * w3_0 * ir2
    w0_1 = x * w1_0
    w1_1 = x * w2_0
    w2_1 = x * w3_0
    w3_1 = x * w4_0
    w0_2 = y * w1_0
    w1_2 = y * w2_0
    w2_2 = y * w3_0
    w3_2 = y * w4_0
    w0_3 = z * w1_0
    w1_3 = z * w2_0
    w2_3 = z * w3_0
    w3_3 = z * w4_0
    w0_4 = x * w1_1 + w1_0
    w1_4 = x * w2_1 + w2_0
    w2_4 = x * w3_1 + w3_0
    w0_5 = x * w1_2
    w1_5 = x * w2_2
    w2_5 = x * w3_2
    w0_6 = x * w1_3
    w1_6 = x * w2_3
    w2_6 = x * w3_3
    w0_7 = y * w1_2 + w1_0
    w1_7 = y * w2_2 + w2_0
    w2_7 = y * w3_2 + w3_0
    w0_8 = y * w1_3
    w1_8 = y * w2_3
    w2_8 = y * w3_3
    w0_9 = z * w1_3 + w1_0
    w1_9 = z * w2_3 + w2_0
    w2_9 = z * w3_3 + w3_0
    w0_10 = x * w1_4 + 2.0 * w1_1
    w1_10 = x * w2_4 + 2.0 * w2_1
    w0_11 = x * w1_5 + w1_2
    w1_11 = x * w2_5 + w2_2
    w0_12 = x * w1_6 + w1_3
    w1_12 = x * w2_6 + w2_3
    w0_13 = x * w1_7
    w1_13 = x * w2_7
    w0_14 = x * w1_8
    w1_14 = x * w2_8
    w0_15 = x * w1_9
    w1_15 = x * w2_9
    w0_16 = y * w1_7 + 2.0 * w1_2
    w1_16 = y * w2_7 + 2.0 * w2_2
    w0_17 = y * w1_8 + w1_3
    w1_17 = y * w2_8 + w2_3
    w0_18 = y * w1_9
    w1_18 = y * w2_9
    w0_19 = z * w1_9 + 2.0 * w1_3
    w1_19 = z * w2_9 + 2.0 * w2_3
    w0_20 = x * w1_10 + 3.0 * w1_4
    w0_21 = x * w1_11 + 2.0 * w1_5
    w0_22 = x * w1_12 + 2.0 * w1_6
    w0_23 = x * w1_13 + w1_7
    w0_24 = x * w1_14 + w1_8
    w0_25 = x * w1_15 + w1_9
    w0_26 = x * w1_16
    w0_27 = x * w1_17
    w0_28 = x * w1_18
    w0_29 = x * w1_19
    w0_30 = y * w1_16 + 3.0 * w1_7
    w0_31 = y * w1_17 + 2.0 * w1_8
    w0_32 = y * w1_18 + w1_9
    w0_33 = y * w1_19
    w0_34 = z * w1_19 + 3.0 * w1_9
    ma0 = mom[A, 0]
    mb0 = mom[B, 0]
    ma4 = mom[A, 4]
    mb4 = mom[B, 4]
    ma5 = mom[A, 5]
    mb5 = mom[B, 5]
    ma6 = mom[A, 6]
    mb6 = mom[B, 6]
    ma7 = mom[A, 7]
    mb7 = mom[B, 7]
    ma8 = mom[A, 8]
    mb8 = mom[B, 8]
    ma9 = mom[A, 9]
    mb9 = mom[B, 9]
    ma10 = mom[A, 10]
    mb10 = mom[B, 10]
    ma11 = mom[A, 11]
    mb11 = mom[B, 11]
    ma12 = mom[A, 12]
    mb12 = mom[B, 12]
    ma13 = mom[A, 13]
    mb13 = mom[B, 13]
    ma14 = mom[A, 14]
    mb14 = mom[B, 14]
    ma15 = mom[A, 15]
    mb15 = mom[B, 15]
    ma16 = mom[A, 16]
    mb16 = mom[B, 16]
    ma17 = mom[A, 17]
    mb17 = mom[B, 17]
    ma18 = mom[A, 18]
    mb18 = mom[B, 18]
    ma19 = mom[A, 19]
    mb19 = mom[B, 19]
    C[A, 0] += mb0 * w0_0 + mb4 * w0_4 + mb5 * w0_5 + mb6 * w0_6 + mb7 * w0_7 + mb8 * w0_8 + mb9 * w0_9 - mb10 * w0_10 - mb11 * w0_11 - mb12 * w0_12 - mb13 * w0_13 - mb14 * w0_14 - mb15 * w0_15 - mb16 * w0_16 - mb17 * w0_17 - mb18 * w0_18 - mb19 * w0_19
    C[B, 0] += ma0 * w0_0 + ma4 * w0_4 + ma5 * w0_5 + ma6 * w0_6 + ma7 * w0_7 + ma8 * w0_8 + ma9 * w0_9 + ma10 * w0_10 + ma11 * w0_11 + ma12 * w0_12 + ma13 * w0_13 + ma14 * w0_14 + ma15 * w0_15 + ma16 * w0_16 + ma17 * w0_17 + ma18 * w0_18 + ma19 * w0_19
    C[A, 1] += mb0 * w0_1 + mb4 * w0_10 + mb5 * w0_11 + mb6 * w0_12 + mb7 * w0_13 + mb8 * w0_14 + mb9 * w0_15 - mb10 * w0_20 - mb11 * w0_21 - mb12 * w0_22 - mb13 * w0_23 - mb14 * w0_24 - mb15 * w0_25 - mb16 * w0_26 - mb17 * w0_27 - mb18 * w0_28 - mb19 * w0_29
    C[B, 1] += -ma0 * w0_1 - ma4 * w0_10 - ma5 * w0_11 - ma6 * w0_12 - ma7 * w0_13 - ma8 * w0_14 - ma9 * w0_15 - ma10 * w0_20 - ma11 * w0_21 - ma12 * w0_22 - ma13 * w0_23 - ma14 * w0_24 - ma15 * w0_25 - ma16 * w0_26 - ma17 * w0_27 - ma18 * w0_28 - ma19 * w0_29
    C[A, 2] += mb0 * w0_2 + mb4 * w0_11 + mb5 * w0_13 + mb6 * w0_14 + mb7 * w0_16 + mb8 * w0_17 + mb9 * w0_18 - mb10 * w0_21 - mb11 * w0_23 - mb12 * w0_24 - mb13 * w0_26 - mb14 * w0_27 - mb15 * w0_28 - mb16 * w0_30 - mb17 * w0_31 - mb18 * w0_32 - mb19 * w0_33
    C[B, 2] += -ma0 * w0_2 - ma4 * w0_11 - ma5 * w0_13 - ma6 * w0_14 - ma7 * w0_16 - ma8 * w0_17 - ma9 * w0_18 - ma10 * w0_21 - ma11 * w0_23 - ma12 * w0_24 - ma13 * w0_26 - ma14 * w0_27 - ma15 * w0_28 - ma16 * w0_30 - ma17 * w0_31 - ma18 * w0_32 - ma19 * w0_33
    C[A, 3] += mb0 * w0_3 + mb4 * w0_12 + mb5 * w0_14 + mb6 * w0_15 + mb7 * w0_17 + mb8 * w0_18 + mb9 * w0_19 - mb10 * w0_22 - mb11 * w0_24 - mb12 * w0_25 - mb13 * w0_27 - mb14 * w0_28 - mb15 * w0_29 - mb16 * w0_31 - mb17 * w0_32 - mb18 * w0_33 - mb19 * w0_34
    C[B, 3] += -ma0 * w0_3 - ma4 * w0_12 - ma5 * w0_14 - ma6 * w0_15 - ma7 * w0_17 - ma8 * w0_18 - ma9 * w0_19 - ma10 * w0_22 - ma11 * w0_24 - ma12 * w0_25 - ma13 * w0_27 - ma14 * w0_28 - ma15 * w0_29 - ma16 * w0_31 - ma17 * w0_32 - ma18 * w0_33 - ma19 * w0_34
    C[A, 4] += mb0 * w0_4 + mb4 * w0_20 + mb5 * w0_21 + mb6 * w0_22 + mb7 * w0_23 + mb8 * w0_24 + mb9 * w0_25
    C[B, 4] += ma0 * w0_4 + ma4 * w0_20 + ma5 * w0_21 + ma6 * w0_22 + ma7 * w0_23 + ma8 * w0_24 + ma9 * w0_25
    C[A, 5] += mb0 * w0_5 + mb4 * w0_21 + mb5 * w0_23 + mb6 * w0_24 + mb7 * w0_26 + mb8 * w0_27 + mb9 * w0_28
    C[B, 5] += ma0 * w0_5 + ma4 * w0_21 + ma5 * w0_23 + ma6 * w0_24 + ma7 * w0_26 + ma8 * w0_27 + ma9 * w0_28
    C[A, 6] += mb0 * w0_6 + mb4 * w0_22 + mb5 * w0_24 + mb6 * w0_25 + mb7 * w0_27 + mb8 * w0_28 + mb9 * w0_29
    C[B, 6] += ma0 * w0_6 + ma4 * w0_22 + ma5 * w0_24 + ma6 * w0_25 + ma7 * w0_27 + ma8 * w0_28 + ma9 * w0_29
    C[A, 7] += mb0 * w0_7 + mb4 * w0_23 + mb5 * w0_26 + mb6 * w0_27 + mb7 * w0_30 + mb8 * w0_31 + mb9 * w0_32
    C[B, 7] += ma0 * w0_7 + ma4 * w0_23 + ma5 * w0_26 + ma6 * w0_27 + ma7 * w0_30 + ma8 * w0_31 + ma9 * w0_32
    C[A, 8] += mb0 * w0_8 + mb4 * w0_24 + mb5 * w0_27 + mb6 * w0_28 + mb7 * w0_31 + mb8 * w0_32 + mb9 * w0_33
    C[B, 8] += ma0 * w0_8 + ma4 * w0_24 + ma5 * w0_27 + ma6 * w0_28 + ma7 * w0_31 + ma8 * w0_32 + ma9 * w0_33
    C[A, 9] += mb0 * w0_9 + mb4 * w0_25 + mb5 * w0_28 + mb6 * w0_29 + mb7 * w0_32 + mb8 * w0_33 + mb9 * w0_34
    C[B, 9] += ma0 * w0_9 + ma4 * w0_25 + ma5 * w0_28 + ma6 * w0_29 + ma7 * w0_32 + ma8 * w0_33 + ma9 * w0_34
    C[A, 10] += mb0 * w0_10
    C[B, 10] += -ma0 * w0_10
    C[A, 11] += mb0 * w0_11
    C[B, 11] += -ma0 * w0_11
    C[A, 12] += mb0 * w0_12
    C[B, 12] += -ma0 * w0_12
    C[A, 13] += mb0 * w0_13
    C[B, 13] += -ma0 * w0_13
    C[A, 14] += mb0 * w0_14
    C[B, 14] += -ma0 * w0_14
    C[A, 15] += mb0 * w0_15
    C[B, 15] += -ma0 * w0_15
    C[A, 16] += mb0 * w0_16
    C[B, 16] += -ma0 * w0_16
    C[A, 17] += mb0 * w0_17
    C[B, 17] += -ma0 * w0_17
    C[A, 18] += mb0 * w0_18
    C[B, 18] += -ma0 * w0_18
    C[A, 19] += mb0 * w0_19
    C[B, 19] += -ma0 * w0_19
    C[A, 20] += mb0 * w0_20
    C[B, 20] += ma0 * w0_20
    C[A, 21] += mb0 * w0_21
    C[B, 21] += ma0 * w0_21
    C[A, 22] += mb0 * w0_22
    C[B, 22] += ma0 * w0_22
    C[A, 23] += mb0 * w0_23
    C[B, 23] += ma0 * w0_23
    C[A, 24] += mb0 * w0_24
    C[B, 24] += ma0 * w0_24
    C[A, 25] += mb0 * w0_25
    C[B, 25] += ma0 * w0_25
    C[A, 26] += mb0 * w0_26
    C[B, 26] += ma0 * w0_26
    C[A, 27] += mb0 * w0_27
    C[B, 27] += ma0 * w0_27
    C[A, 28] += mb0 * w0_28
    C[B, 28] += ma0 * w0_28
    C[A, 29] += mb0 * w0_29
    C[B, 29] += ma0 * w0_29
    C[A, 30] += mb0 * w0_30
    C[B, 30] += ma0 * w0_30
    C[A, 31] += mb0 * w0_31
    C[B, 31] += ma0 * w0_31
    C[A, 32] += mb0 * w0_32
    C[B, 32] += ma0 * w0_32
    C[A, 33] += mb0 * w0_33
    C[B, 33] += ma0 * w0_33
    C[A, 34] += mb0 * w0_34
    C[B, 34] += ma0 * w0_34


@njit(cache=True)
def _m2l_pair(A, B, com, mom, order, C):
    if order == 0:
        _m2l_pair_0(A, B, com, mom, C)
    elif order == 1:
        _m2l_pair_1(A, B, com, mom, C)
    elif order == 2:
        _m2l_pair_2(A, B, com, mom, C)
    else:
        _m2l_pair_3(A, B, com, mom, C)


@njit(cache=True)
def _p2p_soft(fa, ea, fb, eb, same, pos, mass, h, tab, acc, pot):
    """Direct sum of a cell pair with kernel softening (scalar loop)."""
    for i in range(fa, ea):
        xi = pos[i, 0]
        yi = pos[i, 1]
        zi = pos[i, 2]
        mi = mass[i]
        hi_ = h[i]
        ax = 0.0
        ay = 0.0
        az = 0.0
        p = 0.0
        for j in range(i + 1 if same else fb, eb):
            dx = xi - pos[j, 0]
            dy = yi - pos[j, 1]
            dz = zi - pos[j, 2]
            F, psi = _pair(dx * dx + dy * dy + dz * dz, hi_, h[j], True, tab)
            mjF = mass[j] * F
            miF = mi * F
            ax -= mjF * dx
            ay -= mjF * dy
            az -= mjF * dz
            p -= mass[j] * psi
            acc[j, 0] += miF * dx
            acc[j, 1] += miF * dy
            acc[j, 2] += miF * dz
            pot[j] -= mi * psi
        acc[i, 0] += ax
        acc[i, 1] += ay
        acc[i, 2] += az
        pot[i] += p


# fastmath for the Newtonian P2P rows only: reassociation (the row sums are
# reductions), contraction (FMA), no signed zeros and reciprocal allowed.  With
# ``error_model="numpy"`` the division has no zero-divisor check: that check (a
# branch per pair) was what kept the loop scalar (10 ns per pair; vectorised, AVX2
# on this Zen machine: see ``_p2p_pair``).  ``r2 = 0`` gives inf, masked by a select.
_P2P_FASTMATH = {"reassoc", "contract", "nsz", "arcp"}


@njit(cache=True, fastmath=_P2P_FASTMATH, error_model="numpy", inline="always")
def _p2p_row(xi, yi, zi, n, bx, by, bz, bm):
    """Field at (xi, yi, zi) of the n sources in the scratch rows (branch free; no
    source may sit at the point)."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    p = 0.0
    for j in range(n):
        dx = bx[j] - xi
        dy = by[j] - yi
        dz = bz[j] - zi
        ir = 1.0 / np.sqrt(dx * dx + dy * dy + dz * dz)
        mir = bm[j] * ir
        mir3 = mir * ir * ir
        ax += mir3 * dx
        ay += mir3 * dy
        az += mir3 * dz
        p -= mir
    return ax, ay, az, p


@njit(cache=True, fastmath=_P2P_FASTMATH, error_model="numpy", inline="always")
def _p2p_row_masked(xi, yi, zi, n, bx, by, bz, bm):
    """``_p2p_row`` where sources at the point (itself, coincident twins) give 0."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    p = 0.0
    for j in range(n):
        dx = bx[j] - xi
        dy = by[j] - yi
        dz = bz[j] - zi
        r2 = dx * dx + dy * dy + dz * dz
        ir = 1.0 / np.sqrt(r2)
        ir = ir if r2 > 0.0 else 0.0
        mir = bm[j] * ir
        mir3 = mir * ir * ir
        ax += mir3 * dx
        ay += mir3 * dy
        az += mir3 * dz
        p -= mir
    return ax, ay, az, p


@njit(cache=True, fastmath=_P2P_FASTMATH, error_model="numpy")
def _p2p_newton(X, Y, first, count, pos, mass, acc, pot, bx, by, bz, bm):
    """acc, pot of X's particles += the Newtonian field of Y's (X == Y: of the other
    particles of X), Y gathered into contiguous scratch, one vectorised row per
    particle of X."""
    fy = first[Y]
    ny = count[Y]
    for j in range(ny):
        bx[j] = pos[fy + j, 0]
        by[j] = pos[fy + j, 1]
        bz[j] = pos[fy + j, 2]
        bm[j] = mass[fy + j]
    fx = first[X]
    for i in range(fx, fx + count[X]):
        if X == Y:
            ax, ay, az, p = _p2p_row_masked(pos[i, 0], pos[i, 1], pos[i, 2], ny, bx, by, bz, bm)
        else:
            ax, ay, az, p = _p2p_row(pos[i, 0], pos[i, 1], pos[i, 2], ny, bx, by, bz, bm)
        acc[i, 0] += ax
        acc[i, 1] += ay
        acc[i, 2] += az
        pot[i] += p


@njit(cache=True)
def _p2p_pair(A, B, first, count, node_lo, node_hi, node_hmax, pos, mass, h, soft, tab,
              acc, pot, bx, by, bz, bm):
    """Direct sum of the cell pair (A, B), mutual (A == B: the pairs inside A).

    A pair whose boxes are at least max(h) apart (always, without softening) is
    Newtonian: each side's particles take the field of the other side's, gathered
    into contiguous scratch, in branch-free rows that vectorise.  Each particle pair
    is then evaluated twice (once per direction, the same ``r2`` and ``1/r``, so the
    pair's forces still cancel to round-off), which is faster than one mutual
    scalar loop: 7.7 against 9.8 ns per particle pair at N = 1e5 (Plummer, leaves of
    13 particles on average, 1 thread; the mutual loop with scatter stores to the
    second side did not vectorise profitably, 11 ns)."""
    if soft:
        same = A == B
        gap2 = 0.0
        for d in range(3):
            g = max(0.0, max(node_lo[A, d] - node_hi[B, d], node_lo[B, d] - node_hi[A, d]))
            gap2 += g * g
        hm = max(node_hmax[A], node_hmax[B])
        if same or gap2 < hm * hm:
            fa = first[A]
            fb = first[B]
            _p2p_soft(fa, fa + count[A], fb, fb + count[B], same, pos, mass, h, tab, acc,
                      pot)
            return
    _p2p_newton(A, B, first, count, pos, mass, acc, pot, bx, by, bz, bm)
    if A != B:
        _p2p_newton(B, A, first, count, pos, mass, acc, pot, bx, by, bz, bm)


# Columns of the walk's packed node rows (``_walk_nodes``): one 64-byte row per node,
# so that a decision touches one cache line per node instead of one per array (com,
# radius, hmax, counts, children: a decision cost 66 ns at N = 1e5, 1 thread, most of
# it cache misses).
_NX, _NY, _NZ, _NR, _NH, _NLEAF, _NCF, _NCC = range(8)


def _walk_nodes(tree, ncrit):
    """(n, 8) float rows: com, radius, hmax, walk leaf (1.0: no children or at most
    ``ncrit`` particles), first child, number of children (exact as floats)."""
    nodes = np.empty((tree.n_nodes, 8))
    nodes[:, 0:3] = tree.node_com
    nodes[:, _NR] = tree.node_radius
    nodes[:, _NH] = tree.node_hmax
    nodes[:, _NLEAF] = (tree.node_child_count == 0) | (tree.node_count <= ncrit)
    nodes[:, _NCF] = tree.node_child_first
    nodes[:, _NCC] = tree.node_child_count
    return nodes


@njit(cache=True, inline="always")
def _decide(A, B, nodes, theta2, soft):
    """The walk's decision for a pair: 0 accept (M2L), 1 direct sum (P2P), 2 split
    A into its children, 3 split B, 4 split a cell paired with itself."""
    leafA = nodes[A, _NLEAF] != 0.0
    if A == B:
        return 1 if leafA else 4
    dx = nodes[A, 0] - nodes[B, 0]
    dy = nodes[A, 1] - nodes[B, 1]
    dz = nodes[A, 2] - nodes[B, 2]
    d2 = dx * dx + dy * dy + dz * dz
    rA = nodes[A, _NR]
    rB = nodes[B, _NR]
    s = rA + rB
    accept = s * s < theta2 * d2
    if accept and soft:
        accept = np.sqrt(d2) - s >= max(nodes[A, _NH], nodes[B, _NH])
    if accept:
        return 0
    leafB = nodes[B, _NLEAF] != 0.0
    if leafA and leafB:
        return 1
    if leafB or (not leafA and rA >= rB):
        return 2
    return 3


@njit(cache=True)
def _seed_pairs(child_first, child_count, nodes, theta, soft, target):
    """Expand (root, root) breadth-first, splitting the pairs the walk would split,
    until there are at least ``target`` pairs (or none splits): the walk's seeds."""
    pairs = np.zeros((1, 2), dtype=np.int64)
    theta2 = theta * theta
    for _ in range(64):
        n = pairs.shape[0]
        if n >= target:
            break
        k = 0
        for q in range(n):
            c = _decide(pairs[q, 0], pairs[q, 1], nodes, theta2, soft)
            if c == 2:
                k += child_count[pairs[q, 0]]
            elif c == 3:
                k += child_count[pairs[q, 1]]
            elif c == 4:
                cc = child_count[pairs[q, 0]]
                k += cc * (cc + 1) // 2
            else:
                k += 1
        if k == n:
            break
        new = np.empty((k, 2), dtype=np.int64)
        k = 0
        for q in range(n):
            A = pairs[q, 0]
            B = pairs[q, 1]
            c = _decide(A, B, nodes, theta2, soft)
            if c == 2:
                for a in range(child_first[A], child_first[A] + child_count[A]):
                    new[k, 0] = a
                    new[k, 1] = B
                    k += 1
            elif c == 3:
                for b in range(child_first[B], child_first[B] + child_count[B]):
                    new[k, 0] = A
                    new[k, 1] = b
                    k += 1
            elif c == 4:
                cf = child_first[A]
                cc = child_count[A]
                for i in range(cc):
                    for j in range(i, cc):
                        new[k, 0] = cf + i
                        new[k, 1] = cf + j
                        k += 1
            else:
                new[k, 0] = A
                new[k, 1] = B
                k += 1
        pairs = new
    return pairs


@njit(cache=True)
def _walk_eval(seeds, lo, hi, nodes, first, count, node_lo, node_hi, hmax, mom, pos, mass,
               h, theta, soft, tab, order, depth, nmax, node_active, C, acc, pot, stats):
    """The dual-tree walk from the pairs ``seeds[lo:hi]``, evaluating each interaction
    as it is found: M2L into the field tensors ``C``, P2P into ``acc`` and ``pot``.
    A pair of two nodes without an active particle (``node_active`` 0) is skipped
    with all its descendants: the results of the active particles are those of the
    whole walk, operation for operation.
    ``stats`` gets the numbers of M2L pairs, P2P cell pairs and P2P particle pairs.
    ``nodes`` are the packed rows of ``_walk_nodes``; ``nmax`` the largest walk leaf.

    Fused walk and evaluation (no interaction lists): the pair's data is in cache
    when it is evaluated, and no list of ~50 pairs per particle is stored."""
    theta2 = theta * theta
    # a pair at tree depths (la, lb) is popped after at most 36 (a cell with itself)
    # or 8 pushes per level of la + lb
    stack = np.empty((36 * (2 * depth + 4), 2), dtype=np.int64)
    bx = np.empty(nmax)
    by = np.empty(nmax)
    bz = np.empty(nmax)
    bm = np.empty(nmax)
    n_m2l = 0
    n_p2p = 0
    n_pp = 0
    for sd in range(lo, hi):
        stack[0, 0] = seeds[sd, 0]
        stack[0, 1] = seeds[sd, 1]
        top = 1
        while top > 0:
            top -= 1
            A = stack[top, 0]
            B = stack[top, 1]
            if node_active[A] == 0 and node_active[B] == 0:
                continue
            c = _decide(A, B, nodes, theta2, soft)
            if c == 0:
                _m2l_pair(A, B, nodes, mom, order, C)
                n_m2l += 1
            elif c == 1:
                _p2p_pair(A, B, first, count, node_lo, node_hi, hmax, pos, mass, h, soft,
                          tab, acc, pot, bx, by, bz, bm)
                n_p2p += 1
                n_pp += count[A] * (count[A] - 1) // 2 if A == B else count[A] * count[B]
            elif c == 2:
                cf = np.int64(nodes[A, _NCF])
                for a in range(cf, cf + np.int64(nodes[A, _NCC])):
                    stack[top, 0] = a
                    stack[top, 1] = B
                    top += 1
            elif c == 3:
                cf = np.int64(nodes[B, _NCF])
                for b in range(cf, cf + np.int64(nodes[B, _NCC])):
                    stack[top, 0] = A
                    stack[top, 1] = b
                    top += 1
            else:
                cf = np.int64(nodes[A, _NCF])
                cc = np.int64(nodes[A, _NCC])
                for i in range(cc):
                    for j in range(i, cc):
                        stack[top, 0] = cf + i
                        stack[top, 1] = cf + j
                        top += 1
    stats[0] += n_m2l
    stats[1] += n_p2p
    stats[2] += n_pp


@njit(cache=True, parallel=True)
def _walk_eval_parallel(seeds, bounds, nodes, first, count, node_lo, node_hi, hmax, mom,
                        pos, mass, h, theta, soft, tab, order, depth, nmax, node_active, Cs,
                        accs, pots, stats):
    for tt in prange(bounds.shape[0] - 1):
        t = np.int64(tt)
        _walk_eval(seeds, bounds[t], bounds[t + 1], nodes, first, count, node_lo, node_hi,
                   hmax, mom, pos, mass, h, theta, soft, tab, order, depth, nmax, node_active,
                   Cs[t], accs[t], pots[t], stats[t])


@njit(cache=True, parallel=True)
def _reduce_parallel(parts, out):
    """out[i] = sum_t parts[t, i] (in t order) for 2D per-chunk rows."""
    for ii in prange(out.shape[0]):
        i = np.int64(ii)
        for k in range(out.shape[1]):
            s = 0.0
            for t in range(parts.shape[0]):
                s += parts[t, i, k]
            out[i, k] = s


@njit(cache=True)
def _l2l_node(n, parent, com, C, P, nC, rec_dir, rec_p1, rec_inv, l2l):
    p = parent[n]
    pw = np.empty(nC)
    _monomials(com[n, 0] - com[p, 0], com[n, 1] - com[p, 1], com[n, 2] - com[p, 2], nC,
               rec_dir, rec_p1, rec_inv, pw)
    for e in range(l2l.shape[0]):
        C[n, l2l[e, 0]] += C[p, l2l[e, 1]] * pw[l2l[e, 2]]


@njit(cache=True, parallel=True)
def _l2l_level_parallel(a, b, parent, com, C, P, nC, rec_dir, rec_p1, rec_inv, l2l):
    for nn in prange(a, b):
        _l2l_node(np.int64(nn), parent, com, C, P, nC, rec_dir, rec_p1, rec_inv, l2l)


@njit(cache=True)
def _l2l(parent, com, C, level_offsets, P, nC, rec_dir, rec_p1, rec_inv, l2l, parallel_min):
    for lev in range(1, level_offsets.shape[0] - 1):
        a = level_offsets[lev]
        b = level_offsets[lev + 1]
        if b - a >= parallel_min:
            _l2l_level_parallel(a, b, parent, com, C, P, nC, rec_dir, rec_p1, rec_inv, l2l)
        else:
            for n in range(a, b):
                _l2l_node(n, parent, com, C, P, nC, rec_dir, rec_p1, rec_inv, l2l)


@njit(cache=True)
def _l2p_leaf(n, first, count, pos, com, C, nC, nG, rec_dir, rec_p1, rec_inv, grad, acc,
              pot):
    pw = np.empty(nC)
    for i in range(first[n], first[n] + count[n]):
        _monomials(pos[i, 0] - com[n, 0], pos[i, 1] - com[n, 1], pos[i, 2] - com[n, 2], nC,
                   rec_dir, rec_p1, rec_inv, pw)
        p = 0.0
        for k in range(nC):
            p += C[n, k] * pw[k]
        ax = 0.0
        ay = 0.0
        az = 0.0
        for k in range(nG):
            w = pw[k]
            ax += C[n, grad[k, 0]] * w
            ay += C[n, grad[k, 1]] * w
            az += C[n, grad[k, 2]] * w
        # phi = -G sum C s^a/a!, acc = -grad phi (G applied by the caller)
        pot[i] -= p
        acc[i, 0] += ax
        acc[i, 1] += ay
        acc[i, 2] += az


@njit(cache=True, parallel=True)
def _l2p_parallel(leaves, first, count, pos, com, C, nC, nG, rec_dir, rec_p1, rec_inv, grad,
                  acc, pot):
    for jj in prange(leaves.shape[0]):
        _l2p_leaf(leaves[np.int64(jj)], first, count, pos, com, C, nC, nG, rec_dir, rec_p1,
                  rec_inv, grad, acc, pot)


@njit(cache=True)
def _l2p_serial(leaves, first, count, pos, com, C, nC, nG, rec_dir, rec_p1, rec_inv, grad,
                acc, pot):
    for j in range(leaves.shape[0]):
        _l2p_leaf(leaves[j], first, count, pos, com, C, nC, nG, rec_dir, rec_p1, rec_inv,
                  grad, acc, pot)


# ---------------------------------------------------------------------------
# orchestration
# ---------------------------------------------------------------------------

@dataclass
class GravityResult:
    """Accelerations ``acc`` (N, 3), potentials ``pot`` (N,) and the potential energy
    ``1/2 sum m pot``; ``n_cell_cell`` accepted cell pairs (M2L), ``n_p2p`` particle
    pairs summed directly (each once), ``n_p2p_cells`` cell pairs summed directly;
    ``timings`` in seconds per phase."""

    acc: np.ndarray
    pot: np.ndarray
    potential_energy: float
    n_cell_cell: int = 0
    n_p2p: int = 0
    n_p2p_cells: int = 0
    timings: dict = field(default_factory=dict)


def _check_softening(softening, kernel):
    if softening not in ("none", "kernel"):
        raise ValueError(f'softening must be "none" or "kernel", not {softening!r}')
    if softening == "kernel":
        return True, softening_table(kernel).table
    return False, _NO_TABLE


def gravity(tree, *, theta: float = 0.5, order: int = 2, softening: str = "none",
            kernel=None, G: float = 1.0, parallel: bool = True,
            ncrit: int | None = None, active=None) -> GravityResult:
    """Accelerations and potentials of the tree's particles (in the tree's sorted
    order) by the symmetric FMM; see the module docstring.

    ``active`` (a bool per particle, tree order): only these particles' results are
    wanted (a rank's own particles in a distributed run; later, the active
    particles of individual time steps).  The walk skips every pair of cells that
    holds none of them, and the active particles' results are those of the whole
    walk, bit for bit; the others' are partial (zeroed), and ``potential_energy``
    sums over the active particles only.

    ``theta`` >= 0 is the opening parameter of the MAC (0: exact sum); ``order`` 1
    (monopole), 2 (quadrupole) or 3 (octupole); ``softening`` "none" or "kernel"
    (then ``kernel`` is the run's Kernel, instance, class or registered name, and the
    tree's ``h`` the support radii); ``ncrit``: cells of at most this many particles
    are not split by the walk (summed directly; default ``NCRIT`` = 32).
    """
    if tree.dim != 3:
        raise ValueError(f"gravity is implemented in 3D only; this tree is {tree.dim}D")
    theta = float(theta)
    if not (math.isfinite(theta) and theta >= 0.0):
        raise ValueError(f"theta must be a finite number >= 0, not {theta}")
    if order not in ORDERS:
        raise ValueError(f"order must be one of {ORDERS} (0: monopole with a constant field per cell, as FleCSPH eq. 9; 1: monopole with its tidal term; 2: quadrupole; 3: octupole), "
                         f"not {order!r}")
    soft, tab = _check_softening(softening, kernel)
    ncrit = int(NCRIT if ncrit is None else ncrit)
    if ncrit < 1:
        raise ValueError(f"ncrit must be at least 1, not {ncrit}")
    N = tree.n_particles
    if N == 0:
        return GravityResult(np.zeros((0, 3)), np.zeros(0), 0.0)
    tb = _tables(order)
    T = numba.get_num_threads() if (parallel and N >= PARALLEL_MIN_PARTICLES) else 1
    pmin = 2000 if T > 1 else 1 << 62
    times = {}

    t0 = time.perf_counter()
    mom = _moments(tree.pos, tree.mass, tree.node_first, tree.node_count,
                   tree.node_child_first, tree.node_child_count, tree.node_com,
                   tree.level_offsets, tb.nM, tb.rec_dir, tb.rec_p1, tb.rec_inv, tb.m2m, pmin)
    t1 = time.perf_counter()
    times["moments"] = t1 - t0

    nn = tree.n_nodes
    # Seeds: enough top-level pairs for every chunk to get many; chunks take them
    # round-robin (neighbouring seeds cost alike), two chunks per thread so that a
    # slow chunk is absorbed, each with private accumulators summed in chunk order
    # (deterministic for a given thread count).
    nchunk = 2 * T if T > 1 else 1
    nodes = _walk_nodes(tree, ncrit)
    walk_leaf = nodes[:, _NLEAF] != 0.0
    nmax = int(tree.node_count[walk_leaf].max())
    seeds = _seed_pairs(tree.node_child_first, tree.node_child_count, nodes, theta, soft,
                        32 * nchunk if T > 1 else 1)
    seeds = np.ascontiguousarray(np.concatenate([seeds[k::nchunk] for k in range(nchunk)]))
    counts = np.array([(seeds.shape[0] - k + nchunk - 1) // nchunk for k in range(nchunk)])
    bounds = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    stats = np.zeros((nchunk, 3), dtype=np.int64)
    if active is None:
        node_active = np.ones(nn, dtype=np.uint8)
    else:
        active = np.asarray(active, dtype=bool)
        if active.shape != (N,):
            raise ValueError(f"active must hold one bool per particle ({N}), not shape {active.shape}")
        cum = np.concatenate(([0], np.cumsum(active, dtype=np.int64)))
        node_active = ((cum[tree.node_first + tree.node_count] - cum[tree.node_first]) > 0
                       ).astype(np.uint8)
    walk_args = (nodes, tree.node_first, tree.node_count, tree.node_lo, tree.node_hi,
                 tree.node_hmax, mom, tree.pos, tree.mass, tree.h, theta, soft, tab, order,
                 tree.depth, nmax, node_active)
    t2 = time.perf_counter()
    times["seeds"] = t2 - t1
    if T > 1:
        Cs = np.zeros((nchunk, nn, tb.nC))
        accs = np.zeros((nchunk, N, 3))
        pots = np.zeros((nchunk, N, 1))
        _walk_eval_parallel(seeds, bounds, *walk_args, Cs, accs, pots[:, :, 0], stats)
        t3 = time.perf_counter()
        C = np.empty((nn, tb.nC))
        _reduce_parallel(Cs, C)
        acc = np.empty((N, 3))
        _reduce_parallel(accs, acc)
        pot = np.empty((N, 1))
        _reduce_parallel(pots, pot)
        pot = pot[:, 0]
        del Cs, accs, pots
    else:
        C = np.zeros((nn, tb.nC))
        acc = np.zeros((N, 3))
        pot = np.zeros(N)
        _walk_eval(seeds, 0, seeds.shape[0], *walk_args, C, acc, pot, stats[0])
        t3 = time.perf_counter()
    nm, npp, n_p2p = (int(v) for v in stats.sum(axis=0))
    t4 = time.perf_counter()
    times["walk_eval"] = t3 - t2
    times["reduce"] = t4 - t3

    _l2l(tree.node_parent, tree.node_com, C, tree.level_offsets, tb.P, tb.nC, tb.rec_dir,
         tb.rec_p1, tb.rec_inv, tb.l2l, pmin)
    leaves = np.flatnonzero(tree.node_child_count == 0)
    l2p = _l2p_parallel if T > 1 else _l2p_serial
    l2p(leaves, tree.node_first, tree.node_count, tree.pos, tree.node_com, C, tb.nC, tb.nG,
        tb.rec_dir, tb.rec_p1, tb.rec_inv, tb.grad, acc, pot)
    if G != 1.0:
        acc *= G
        pot *= G
    t5 = time.perf_counter()
    times["l2l_l2p"] = t5 - t4
    times["total"] = t5 - t0
    if active is not None:
        acc[~active] = 0.0
        pot[~active] = 0.0
    energy = 0.5 * float(np.dot(tree.mass, pot))
    return GravityResult(acc=acc, pot=pot, potential_energy=energy, n_cell_cell=int(nm),
                         n_p2p=n_p2p, n_p2p_cells=int(npp), timings=times)


def gravity_particles(pos, mass, h=None, *, bucket_size: int = 16, **options) -> GravityResult:
    """``gravity`` on a tree built here (``bucket_size``), results in the caller's
    particle order."""
    from .tree import build_tree

    pos = np.asarray(pos, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"gravity is implemented in 3D only: positions must be (N, 3), "
                         f"not {pos.shape}")
    t0 = time.perf_counter()
    tree = build_tree(pos, mass, h, bucket_size=bucket_size)
    t_build = time.perf_counter() - t0
    res = gravity(tree, **options)
    acc = np.empty_like(res.acc)
    pot = np.empty_like(res.pot)
    acc[tree.order] = res.acc
    pot[tree.order] = res.pot
    res.acc, res.pot = acc, pot
    res.timings["build"] = t_build
    return res


def gravity_direct(pos, mass, h=None, *, softening: str = "none", kernel=None,
                   G: float = 1.0, targets=None, parallel: bool = True) -> GravityResult:
    """The exact O(N^2) sum (particle ``i`` sums over all ``j != i``, same softening as
    ``gravity``), at all particles or only at the indices ``targets`` (then ``acc``
    and ``pot`` have one row per target and ``potential_energy`` is over the targets)."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"gravity is implemented in 3D only: positions must be (N, 3), "
                         f"not {pos.shape}")
    N = pos.shape[0]
    mass = np.ascontiguousarray(np.broadcast_to(np.asarray(mass, dtype=np.float64), (N,)))
    h = np.zeros(N) if h is None else np.asarray(h, dtype=np.float64)
    h = np.ascontiguousarray(np.broadcast_to(h, (N,)))
    soft, tab = _check_softening(softening, kernel)
    tg = np.arange(N, dtype=np.int64) if targets is None else np.ascontiguousarray(
        targets, dtype=np.int64)
    acc = np.empty((tg.shape[0], 3))
    pot = np.empty(tg.shape[0])
    fn = _direct_parallel if (parallel and N * tg.shape[0] >= 1 << 22) else _direct_serial
    fn(pos, mass, h, tg, soft, tab, acc, pot)
    acc *= G
    pot *= G
    return GravityResult(acc=acc, pot=pot, potential_energy=0.5 * float(np.dot(mass[tg], pot)))
