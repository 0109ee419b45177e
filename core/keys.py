"""Space-filling-curve keys in 1, 2 and 3 dimensions: Morton (Z-order) and Hilbert.

A key is a ``uint64`` holding ``D`` bits per tree level below a leading *sentinel*
bit, so the root key is ``1`` and, at every level,

    parent = key >> D            child i = (key << D) | i,   0 <= i < 2**D

which is what the hashed tree (``core/tree.py``, Warren & Salmon 1993) needs to find
parents and children in O(1).  The finest level is ``max_level(D)``: 63 levels in 1D,
31 in 2D and 21 in 3D (64, 63 and 64 bits with the sentinel).

Morton keys interleave the bits of the integer cell coordinates, axis 0 in the lowest
bit of each ``D``-bit digit.  Hilbert keys use Skilling's transpose algorithm
(J. Skilling, "Programming the Hilbert curve", AIP Conf. Proc. 707, 381, 2004); in 1D
both curves are the identity.  Both curves are nested: the top ``D*l`` bits below the
sentinel name the level-``l`` cell, so a node's key is the prefix shared by the keys
of its particles whichever curve is used.  (For Hilbert the child digit ``i`` is the
position along the curve, not a fixed octant.)

Public API
----------
``max_level(dim) -> int``
``compute_keys(pos, lo, extent, curve="morton") -> uint64 (N,)``
    finest-level keys of positions ``pos`` (N, D) in the cube ``[lo, lo + extent)^D``;
    points outside it are clamped to the nearest boundary cell.
``encode_cells(coords, curve="morton") -> uint64 (N,)``
    keys of integer finest-level cell coordinates ``coords`` (N, D).
``key_level(keys, dim) -> int64 (N,)``
    the tree level of each key (position of its sentinel bit).
``decode_cells(keys, dim, curve="morton") -> (coords uint64 (N, D), level int64 (N,))``
    integer cell coordinates of each key at its own level.
``decode(keys, dim, lo, extent, curve="morton") -> (N, D) float64``
    centres of the cells named by ``keys`` (any level).
``cell_bounds(keys, dim, lo, extent, curve="morton") -> (cell_lo, cell_hi)``
    the boxes of those cells.
``parent_key(keys, dim)``, ``child_key(keys, i, dim)`` — the key arithmetic.

All loops are numba (``cache=True``, ``parallel`` where they run over particles);
the wrappers here check their arguments and choose the loop.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from flecsph.core import jit as _jit  # noqa: F401  (cache in the flecsph cache folder, compile lock)
from flecsph.core.errors import ParticleError

__all__ = [
    "CURVES",
    "max_level",
    "compute_keys",
    "encode_cells",
    "key_level",
    "decode_cells",
    "decode",
    "cell_bounds",
    "parent_key",
    "child_key",
]

CURVES = ("morton", "hilbert")
_MAX_LEVEL = {1: 63, 2: 31, 3: 21}

# Smallest input for which the loops over particles run in parallel.
PARALLEL_MIN_PARTICLES = 20_000

def max_level(dim: int) -> int:
    """Number of tree levels below the root that a uint64 key holds in ``dim`` D."""
    try:
        return _MAX_LEVEL[int(dim)]
    except KeyError:
        raise ValueError(f"dimension must be 1, 2 or 3, not {dim!r}") from None


def _check_curve(curve: str) -> int:
    if curve not in CURVES:
        raise ValueError(f"unknown space-filling curve {curve!r}; choose one of {CURVES}")
    return CURVES.index(curve)


# ---------------------------------------------------------------------------
# bit manipulation (numba).  Every constant is a uint64: numba turns a mix of
# uint64 and int64 into float64.
# ---------------------------------------------------------------------------

@njit(cache=True)
def _spread2(x):
    """Insert one zero bit between the low 32 bits of ``x``."""
    x = x & np.uint64(0x00000000FFFFFFFF)
    x = (x | (x << np.uint64(16))) & np.uint64(0x0000FFFF0000FFFF)
    x = (x | (x << np.uint64(8))) & np.uint64(0x00FF00FF00FF00FF)
    x = (x | (x << np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    x = (x | (x << np.uint64(2))) & np.uint64(0x3333333333333333)
    x = (x | (x << np.uint64(1))) & np.uint64(0x5555555555555555)
    return x


@njit(cache=True)
def _compact2(x):
    x = x & np.uint64(0x5555555555555555)
    x = (x | (x >> np.uint64(1))) & np.uint64(0x3333333333333333)
    x = (x | (x >> np.uint64(2))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    x = (x | (x >> np.uint64(4))) & np.uint64(0x00FF00FF00FF00FF)
    x = (x | (x >> np.uint64(8))) & np.uint64(0x0000FFFF0000FFFF)
    x = (x | (x >> np.uint64(16))) & np.uint64(0x00000000FFFFFFFF)
    return x


@njit(cache=True)
def _spread3(x):
    """Insert two zero bits between the low 21 bits of ``x``."""
    x = x & np.uint64(0x1FFFFF)
    x = (x | (x << np.uint64(32))) & np.uint64(0x001F00000000FFFF)
    x = (x | (x << np.uint64(16))) & np.uint64(0x001F0000FF0000FF)
    x = (x | (x << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    x = (x | (x << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    x = (x | (x << np.uint64(2))) & np.uint64(0x1249249249249249)
    return x


@njit(cache=True)
def _compact3(x):
    x = x & np.uint64(0x1249249249249249)
    x = (x | (x >> np.uint64(2))) & np.uint64(0x10C30C30C30C30C3)
    x = (x | (x >> np.uint64(4))) & np.uint64(0x100F00F00F00F00F)
    x = (x | (x >> np.uint64(8))) & np.uint64(0x001F0000FF0000FF)
    x = (x | (x >> np.uint64(16))) & np.uint64(0x001F00000000FFFF)
    x = (x | (x >> np.uint64(32))) & np.uint64(0x1FFFFF)
    return x


@njit(cache=True)
def _interleave(c, D):
    """Morton interleave of the integer coordinates ``c[0..D-1]`` (axis 0 lowest)."""
    if D == 1:
        return c[0]
    if D == 2:
        return _spread2(c[0]) | (_spread2(c[1]) << np.uint64(1))
    return _spread3(c[0]) | (_spread3(c[1]) << np.uint64(1)) | (_spread3(c[2]) << np.uint64(2))


@njit(cache=True)
def _deinterleave(k, D, c):
    if D == 1:
        c[0] = k
    elif D == 2:
        c[0] = _compact2(k)
        c[1] = _compact2(k >> np.uint64(1))
    else:
        c[0] = _compact3(k)
        c[1] = _compact3(k >> np.uint64(1))
        c[2] = _compact3(k >> np.uint64(2))


@njit(cache=True)
def _hilbert_axes_to_index(X, D, bits):
    """Skilling (2004) AxesToTranspose, then pack the transpose into an index.

    ``X`` (D,) uint64 is overwritten.  Bit ``j`` of ``X[i]`` goes to bit
    ``D*j + (D-1-i)`` of the index, so ``X[0]`` is the most significant in each digit.
    """
    one = np.uint64(1)
    M = one << np.uint64(bits - 1)
    # inverse undo
    Q = M
    while Q > one:
        P = Q - one
        for i in range(D):
            if X[i] & Q:
                X[0] ^= P
            else:
                t = (X[0] ^ X[i]) & P
                X[0] ^= t
                X[i] ^= t
        Q >>= one
    # Gray encode
    for i in range(1, D):
        X[i] ^= X[i - 1]
    t = np.uint64(0)
    Q = M
    while Q > one:
        if X[D - 1] & Q:
            t ^= Q - one
        Q >>= one
    for i in range(D):
        X[i] ^= t
    # pack: the Morton interleave with the axes in reverse order
    k = np.uint64(0)
    for i in range(D):
        if D == 2:
            k |= _spread2(X[i]) << np.uint64(D - 1 - i)
        else:
            k |= _spread3(X[i]) << np.uint64(D - 1 - i)
    return k


@njit(cache=True)
def _hilbert_index_to_axes(k, D, bits, X):
    """Inverse of ``_hilbert_axes_to_index``: unpack, then Skilling's TransposeToAxes."""
    one = np.uint64(1)
    for i in range(D):
        if D == 2:
            X[i] = _compact2(k >> np.uint64(D - 1 - i))
        else:
            X[i] = _compact3(k >> np.uint64(D - 1 - i))
    N = np.uint64(2) << np.uint64(bits - 1)
    # Gray decode by H ^ (H/2)
    t = X[D - 1] >> one
    for i in range(D - 1, 0, -1):
        X[i] ^= X[i - 1]
    X[0] ^= t
    # undo excess work
    Q = np.uint64(2)
    while Q != N:
        P = Q - one
        for i in range(D - 1, -1, -1):
            if X[i] & Q:
                X[0] ^= P
            else:
                t = (X[0] ^ X[i]) & P
                X[0] ^= t
                X[i] ^= t
        Q <<= one


@njit(cache=True)
def _hilbert2(x0, x1, bits):
    """``_hilbert_axes_to_index`` for D = 2 with the axes in registers (the array
    version costs 3x more per key)."""
    one = np.uint64(1)
    M = one << np.uint64(bits - 1)
    Q = M
    while Q > one:
        P = Q - one
        if x0 & Q:
            x0 ^= P
        if x1 & Q:
            x0 ^= P
        else:
            t = (x0 ^ x1) & P
            x0 ^= t
            x1 ^= t
        Q >>= one
    x1 ^= x0
    t = np.uint64(0)
    Q = M
    while Q > one:
        if x1 & Q:
            t ^= Q - one
        Q >>= one
    x0 ^= t
    x1 ^= t
    return (_spread2(x0) << one) | _spread2(x1)


@njit(cache=True)
def _hilbert3(x0, x1, x2, bits):
    """``_hilbert_axes_to_index`` for D = 3 with the axes in registers."""
    one = np.uint64(1)
    M = one << np.uint64(bits - 1)
    Q = M
    while Q > one:
        P = Q - one
        if x0 & Q:
            x0 ^= P
        if x1 & Q:
            x0 ^= P
        else:
            t = (x0 ^ x1) & P
            x0 ^= t
            x1 ^= t
        if x2 & Q:
            x0 ^= P
        else:
            t = (x0 ^ x2) & P
            x0 ^= t
            x2 ^= t
        Q >>= one
    x1 ^= x0
    x2 ^= x1
    t = np.uint64(0)
    Q = M
    while Q > one:
        if x2 & Q:
            t ^= Q - one
        Q >>= one
    x0 ^= t
    x1 ^= t
    x2 ^= t
    return (_spread3(x0) << np.uint64(2)) | (_spread3(x1) << one) | _spread3(x2)


@njit(cache=True)
def _cell_coord(x, lo, inv_cell, ncell, top):
    """Integer cell of coordinate ``x``, clamped into ``[0, 2**L)``."""
    f = (x - lo) * inv_cell
    if f < 0.0:
        return np.uint64(0)
    if f >= ncell:
        return top - np.uint64(1)
    return np.uint64(f)


@njit(cache=True, inline="always")
def _key_of(pos, p, lo, inv_cell, ncell, top, L, hilbert, sentinel):
    """Finest-level key of particle ``p``; positions must be finite."""
    D = pos.shape[1]
    if D == 1:
        k = _cell_coord(pos[p, 0], lo[0], inv_cell, ncell, top)
    elif D == 2:
        c0 = _cell_coord(pos[p, 0], lo[0], inv_cell, ncell, top)
        c1 = _cell_coord(pos[p, 1], lo[1], inv_cell, ncell, top)
        if hilbert:
            k = _hilbert2(c0, c1, L)
        else:
            k = _spread2(c0) | (_spread2(c1) << np.uint64(1))
    else:
        c0 = _cell_coord(pos[p, 0], lo[0], inv_cell, ncell, top)
        c1 = _cell_coord(pos[p, 1], lo[1], inv_cell, ncell, top)
        c2 = _cell_coord(pos[p, 2], lo[2], inv_cell, ncell, top)
        if hilbert:
            k = _hilbert3(c0, c1, c2, L)
        else:
            k = _spread3(c0) | (_spread3(c1) << np.uint64(1)) | (_spread3(c2) << np.uint64(2))
    return k | sentinel


@njit(cache=True, parallel=True)
def _compute_keys_parallel(pos, lo, inv_cell, L, hilbert):
    N, D = pos.shape
    out = np.empty(N, dtype=np.uint64)
    top = np.uint64(1) << np.uint64(L)
    ncell = float(top)  # 2**L, exact in float64
    sentinel = np.uint64(1) << np.uint64(D * L)
    for p in prange(N):
        out[p] = _key_of(pos, p, lo, inv_cell, ncell, top, L, hilbert, sentinel)
    return out


@njit(cache=True)
def _compute_keys_serial(pos, lo, inv_cell, L, hilbert):
    N, D = pos.shape
    out = np.empty(N, dtype=np.uint64)
    top = np.uint64(1) << np.uint64(L)
    ncell = float(top)
    sentinel = np.uint64(1) << np.uint64(D * L)
    for p in range(N):
        out[p] = _key_of(pos, p, lo, inv_cell, ncell, top, L, hilbert, sentinel)
    return out


@njit(cache=True)
def _encode_cell(c, D, L, hilbert, scratch):
    """Finest-level key (with sentinel) of integer cell ``c`` (D,) uint64, by the
    generic (array) Skilling transform: the reference the fast paths are tested on."""
    if hilbert and D > 1:
        for d in range(D):
            scratch[d] = c[d]
        k = _hilbert_axes_to_index(scratch, D, L)
    else:
        k = _interleave(c, D)
    return k | (np.uint64(1) << np.uint64(D * L))


@njit(cache=True)
def _encode_cells_loop(coords, L, hilbert):
    N, D = coords.shape
    out = np.empty(N, dtype=np.uint64)
    scratch = np.empty(D, dtype=np.uint64)
    c = np.empty(D, dtype=np.uint64)
    for p in range(N):
        for d in range(D):
            c[d] = coords[p, d]
        out[p] = _encode_cell(c, D, L, hilbert, scratch)
    return out


@njit(cache=True)
def _level_of(k, D):
    """Level of key ``k``: (index of the highest set bit) / D."""
    b = 0
    while k > np.uint64(1):
        k >>= np.uint64(1)
        b += 1
    return b // D


@njit(cache=True)
def _key_level_loop(keys, D):
    out = np.empty(keys.shape[0], dtype=np.int64)
    for p in range(keys.shape[0]):
        out[p] = _level_of(keys[p], D)
    return out


@njit(cache=True)
def _decode_cells_loop(keys, D, L, hilbert):
    """Integer cell coordinates of each key at its own level."""
    N = keys.shape[0]
    coords = np.empty((N, D), dtype=np.uint64)
    level = np.empty(N, dtype=np.int64)
    X = np.empty(D, dtype=np.uint64)
    one = np.uint64(1)
    for p in range(N):
        k = keys[p]
        lev = _level_of(k, D)
        level[p] = lev
        body = k ^ (one << np.uint64(D * lev))  # strip the sentinel
        shift = np.uint64(L - lev)
        # A level-l key is the prefix of the finest keys in its cell: pad with zero
        # digits, decode at the finest level, and coarsen the coordinates.
        fine = body << (np.uint64(D) * shift) if lev < L else body
        if hilbert and D > 1:
            _hilbert_index_to_axes(fine, D, L, X)
        else:
            _deinterleave(fine, D, X)
        for d in range(D):
            coords[p, d] = X[d] >> shift if lev < L else X[d]
    return coords, level


# ---------------------------------------------------------------------------
# Python wrappers
# ---------------------------------------------------------------------------

def _as_positions(pos) -> np.ndarray:
    pos = np.asarray(pos, dtype=np.float64)
    if pos.ndim == 1:
        pos = pos[:, None]
    if pos.ndim != 2 or pos.shape[1] not in (1, 2, 3):
        raise ValueError(f"positions must have shape (N, D) with D = 1, 2 or 3, not {pos.shape}")
    return np.ascontiguousarray(pos)


def compute_keys(pos, lo, extent, curve: str = "morton") -> np.ndarray:
    """Finest-level keys of ``pos`` (N, D) in the cube ``[lo, lo + extent)^D``.

    The cube is split into ``2**max_level(D)`` cells per axis; a position on or past
    the upper face, or below ``lo``, goes to the nearest boundary cell.  Non-finite
    positions raise ``ValueError`` naming the first such particle.
    """
    pos = _as_positions(pos)
    N, D = pos.shape
    hilbert = _check_curve(curve) == 1
    lo = np.array(np.broadcast_to(np.asarray(lo, dtype=np.float64), (D,)))  # writable: one specialisation
    extent = float(extent)
    if not (np.isfinite(extent) and extent > 0.0):
        raise ValueError(f"extent must be positive and finite, not {extent}")
    check_finite_positions(pos)
    return _compute_keys_unchecked(pos, lo, extent, hilbert)


def _compute_keys_unchecked(pos, lo, extent, hilbert: bool) -> np.ndarray:
    N, D = pos.shape
    L = max_level(D)
    if N == 0:
        return np.empty(0, dtype=np.uint64)
    # A parallel region costs tens of microseconds to start on an idle machine and
    # up to a scheduler time slice (ms) on a loaded one: below PARALLEL_MIN_PARTICLES
    # the serial loop is faster.
    kernel = _compute_keys_parallel if N >= PARALLEL_MIN_PARTICLES else _compute_keys_serial
    return kernel(pos, lo, float(2.0**L) / extent, L, hilbert)


def check_finite_positions(pos) -> None:
    """Raise ``ValueError`` naming the first particle with a non-finite coordinate."""
    # isfinite(pos).all() is 10x faster than .all(axis=1); find the index only on failure
    if not np.isfinite(pos).all():
        i = int(np.flatnonzero(~np.isfinite(pos).all(axis=1))[0])
        raise ParticleError(f"particle at index {i} has a non-finite position {tuple(pos[i])}", i)


def encode_cells(coords, curve: str = "morton") -> np.ndarray:
    """Finest-level keys of integer cell coordinates ``coords`` (N, D), each < 2**L."""
    coords = np.asarray(coords)
    if coords.ndim == 1:
        coords = coords[:, None]
    D = coords.shape[1]
    L = max_level(D)
    hilbert = _check_curve(curve) == 1
    coords = np.ascontiguousarray(coords, dtype=np.uint64)
    if coords.size and coords.max() >= np.uint64(1) << np.uint64(L):
        raise ValueError(f"cell coordinates must be below 2**{L} in {D}D")
    return _encode_cells_loop(coords, L, hilbert)


def key_level(keys, dim: int) -> np.ndarray:
    """Tree level of each key (0 for the root key 1)."""
    max_level(dim)
    keys = np.ascontiguousarray(np.atleast_1d(keys), dtype=np.uint64)
    if (keys == 0).any():
        raise ValueError("key 0 has no sentinel bit and names no cell")
    return _key_level_loop(keys, int(dim))


def decode_cells(keys, dim: int, curve: str = "morton"):
    """Integer coordinates (N, D) uint64 of the cell each key names, and its level."""
    L = max_level(dim)
    hilbert = _check_curve(curve) == 1
    keys = np.ascontiguousarray(np.atleast_1d(keys), dtype=np.uint64)
    if (keys == 0).any():
        raise ValueError("key 0 has no sentinel bit and names no cell")
    return _decode_cells_loop(keys, int(dim), L, hilbert)


def cell_bounds(keys, dim: int, lo, extent, curve: str = "morton"):
    """Lower and upper corners (N, D) of the cells named by ``keys`` (any level)."""
    coords, level = decode_cells(keys, dim, curve)
    lo = np.broadcast_to(np.asarray(lo, dtype=np.float64), (dim,))
    size = float(extent) * np.ldexp(1.0, -level)[:, None]
    cell_lo = lo + coords.astype(np.float64) * size
    return cell_lo, cell_lo + size


def decode(keys, dim: int, lo, extent, curve: str = "morton") -> np.ndarray:
    """Centres (N, D) of the cells named by ``keys``: decode(compute_keys(x)) is
    within half a finest cell of ``x`` on each axis."""
    cell_lo, cell_hi = cell_bounds(keys, dim, lo, extent, curve)
    return 0.5 * (cell_lo + cell_hi)


def parent_key(keys, dim: int):
    """``key >> D``: the key of the parent cell (the root key 1 has none)."""
    max_level(dim)
    return np.asarray(keys, dtype=np.uint64) >> np.uint64(dim)


def child_key(keys, i, dim: int):
    """``(key << D) | i``: the key of child ``i`` (0 <= i < 2**D)."""
    max_level(dim)
    return (np.asarray(keys, dtype=np.uint64) << np.uint64(dim)) | np.asarray(i, dtype=np.uint64)
