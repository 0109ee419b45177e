"""Tree traversals: the neighbour search by group walk.

Neighbours
----------
Particles ``a`` and ``b`` are neighbours when ``|r_ab| < max(h_a, h_b)`` (FleCSPH's
criterion; ``h`` is the kernel's support radius), evaluated as

    r2 = sum_d dx_d**2  <  max(h_a, h_b)**2,      dx_d = x_a,d - x_b,d

with ``dx_d`` taken to its minimum image on periodic axes (``dx > L/2`` -> ``dx - L``,
``dx < -L/2`` -> ``dx + L``).  No ghost copies are needed.  On a periodic axis
``max(h) <= L/2`` is required (else a particle could meet several images of another,
which a minimum-image list cannot express): a larger h raises ``ValueError``.

Every particle lists itself (``a == b``, ``r = 0 < h_a``): SPH density sums need the
self term.  The relation is symmetric, so ``b`` is in row ``a`` iff ``a`` is in row ``b``.

Algorithm: groups are the largest tree nodes holding at most ``ncrit`` particles (and
over-full leaves of coincident particles), with consecutive siblings merged while
they fit in ``ncrit`` (see ``find_groups``).  For each group (numba ``prange``) an
explicit stack walks the tree from the root; a node is kept only if the distance
between its bounding box and the group's (minimum image) is below
``max(group h_max, node h_max)``.  Each sub-group of the group (consecutive sibling
leaves, at most ``nsub`` particles) then keeps, of the leaves reached, those within
the same reach of its own box, gathers their particles into contiguous arrays, and
each of its particles tests all of them exactly.  The box
distance is a lower bound computed with the same
floating-point operations as the pair test, on the particles' own coordinates (the
boxes are the particles' min/max, and rounding is monotonic), so pruning never drops
a pair the exact test would keep.

One search pass serves both numberings: the groups are cut into chunks of
consecutive groups, searched in parallel (dynamic scheduling), each chunk writing
its rows one after the other into its own part of a pool sized from the pairs per
particle of the last search (a chunk that runs out of room stops at a group
boundary and continues in a further round); the rows are then copied to their CSR
places (``numbering="original"``: row ``tree.order[s]`` for sorted particle ``s``).
A sub-group none of whose candidate pairs can be more than half a periodic box
apart on an axis skips the minimum image there, bit for bit the same test.  At
N = 1e6 in 3D, 57 neighbours, one thread, this took the driver's periodic lattice
from 2.3-2.4 s (bounds per group, then per-group slots and compaction; two passes
for the original numbering) to 1.4 s; at 1e5 from 0.20 to 0.134 s.

Public API
----------
``neighbour_lists(tree_or_pos, h=None, *, ncrit=64, nsub=32, numbering="original",
sort_rows=False, **build_options) -> (offsets, indices)``
    ``offsets`` int64 (N + 1,); ``indices`` int32 (int64 from 2**31 particles): the
    neighbours of particle ``i`` are ``indices[offsets[i]:offsets[i + 1]]``.
    ``numbering="original"``: rows and indices are the caller's particle numbers;
    each row is in a deterministic order (the tree's key order of the neighbours),
    ascending only with ``sort_rows=True`` (which costs about as much as the fill
    pass itself at 50 neighbours).  ``numbering="tree"``: rows and indices are the
    tree's sorted numbering (``tree.order`` maps back), rows ascending for free; a
    driver that keeps its particles in key order wants this one.
    ``ncrit`` and ``nsub`` (particles per walk group and per candidate sub-group)
    only change the speed.
    ``tree_or_pos`` is a ``Tree`` (its ``h``, box and periodicity are used) or
    positions (N, D) with ``h`` (N,); then ``build_options`` (``bucket_size``,
    ``curve``, ``box``, ``periodic``, ``max_level``) go to ``tree.build_tree``.
``neighbour_lists_direct(pos, h, *, periodic=False, box=None) -> (offsets, indices)``
    the O(N^2) numpy reference, same criterion and arithmetic, rows ascending.
``find_groups(tree, ncrit) -> (first, count, lo, hi, hmax)`` the walk's groups.

The neighbour sets do not depend on ``ncrit``, ``bucket_size`` or the curve; for
one tree and one set of options the arrays are bit-for-bit the same on any number
of threads.
"""

from __future__ import annotations

import threading

import numpy as np
from numba import njit, prange, set_parallel_chunksize

from flecsph.core import jit as _jit  # noqa: F401  (cache in the flecsph cache folder, compile lock)
from flecsph.core.errors import ParticleError

from .tree import Tree, build_tree, wrap_positions, _normalise_box, _normalise_periodic

__all__ = ["neighbour_lists", "neighbour_lists_direct", "find_groups"]

# Smallest N searched in parallel (at ~2 us per particle, 4096 particles are ~8 ms).
PARALLEL_MIN_PARTICLES = 4096
# Particles per chunk of the parallel search (a chunk is the unit of dynamic
# scheduling: ~4 ms of work, so a thread descheduled on a busy machine delays the
# end by about that much).
_CHUNK_PARTICLES = 2048
# Most pairs the first round's pool holds (1 GB of int32); later rounds grow it.
_POOL_PAIRS = 1 << 28
# Pairs per particle of the last search: the first round sizes the pool from it
# (the output never depends on it, only how often a chunk runs out of room).
_PAIRS_HINT = [64.0]
# The pool is kept for the next call of the same thread (per thread: two threads may
# search at once).  Fresh memory is expensive here: the first write to a newly
# mapped page costs about 1 ns per byte on this machine (a VM that hands freed pages
# back to its host), 0.2-0.3 s per step for the pool at N = 1e6.
_SCRATCH = threading.local()


# ---------------------------------------------------------------------------
# numba loops
# ---------------------------------------------------------------------------

@njit(cache=True, inline="always")
def _axis_gap(dmin, dmax, periodic, length):
    """Lower bound of |dx| (after minimum image) for dx in [dmin, dmax].

    Written with max/min and no branches: the walk's box tests are unpredictable
    and the branchy form cost 3x more per test."""
    g = max(0.0, max(dmin, -dmax))
    if periodic:
        # the images dx - L and dx + L, bounded with the pair test's operations
        g = min(g, max(0.0, max(dmin - length, -(dmax - length))))
        g = min(g, max(0.0, max(dmin + length, -(dmax + length))))
    return g


@njit(cache=True, inline="always")
def _box_gap2(alo, ahi, blo, bhi, a, b, periodic, length):
    """Squared lower bound of the distance between boxes ``a`` of (alo, ahi) and
    ``b`` of (blo, bhi)."""
    s = 0.0
    for d in range(alo.shape[1]):
        g = _axis_gap(alo[a, d] - bhi[b, d], ahi[a, d] - blo[b, d], periodic[d], length[d])
        s += g * g
    return s


@njit(cache=True, inline="always")
def _box_gap2_sub(alo, ahi, blo, bhi, b, periodic, length):
    """``_box_gap2`` for a box ``(alo, ahi)`` given as two (D,) arrays."""
    s = 0.0
    for d in range(alo.shape[0]):
        g = _axis_gap(alo[d] - bhi[b, d], ahi[d] - blo[b, d], periodic[d], length[d])
        s += g * g
    return s


@njit(cache=True)
def _walk(g, group_lo, group_hi, group_hmax, node_lo, node_hi, node_hmax, child_first,
          child_count, periodic, length, stack, leaves):
    """Write into ``leaves`` the leaves that may hold neighbours of group ``g`` and
    return their number, or -1 if ``leaves`` is too small (the caller grows it and
    walks again).  Growing the array in here made the whole walk 5x slower: numba
    then reference-counts ``leaves`` on every loop iteration."""
    hg = group_hmax[g]
    cap = leaves.shape[0]
    nleaf = 0
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        n = stack[top]
        H = max(hg, node_hmax[n])
        if _box_gap2(group_lo, group_hi, node_lo, node_hi, g, n, periodic, length) >= H * H:
            continue
        if child_count[n] == 0:
            if nleaf == cap:
                return -1
            leaves[nleaf] = n
            nleaf += 1
        else:
            # pushed last child first, so children pop in key order and the
            # leaves (hence each row) come out in ascending sorted index
            for c in range(child_first[n] + child_count[n] - 1, child_first[n] - 1, -1):
                stack[top] = c
                top += 1
    return nleaf


@njit(cache=True)
def _scan(a, pos, h, cx, cy, cz, ch, ci, m, wrap, length, mask, out, o0):
    """Test particle ``a`` against the ``m`` gathered candidates and write the output
    indices ``ci`` of its neighbours into ``out[o0:]``; return their number.
    ``out`` needs room for ``m`` entries from ``o0`` (the compaction stores every
    candidate and advances past the kept ones).

    Measured choices (3D, 50 neighbours, one thread): one loop per dimension with
    the coordinates in scalars (a loop over axes is not unrolled when D is a
    run-time value: 2.9 against 1.75 ns per test); a test loop that only writes the
    comparison as a 0/1 mask, which vectorises, then a separate branch-free
    compaction of the mask straight into the output (1.4 ns per candidate against
    2.8 ns for testing and storing in one loop, and 2.3 ns for a branchy
    compaction; skipping blocks of 16 candidates without a neighbour was slower
    still).

    The minimum image enters as ``|dx| -> min(|dx|, L - |dx|)``: the same value up
    to sign as the selects ``dx - L if dx > L/2``, ``dx + L if dx < -L/2`` (both
    are one rounding of ``L - |dx|``, and rounding is monotonic, so the min picks
    the wrapped value exactly when the select would), in two vector operations per
    axis; an axis that needs no image gets ``L = inf``.  A run-time periodic flag
    in the loop (the former ``if periodic`` selects) kept it from vectorising: 2x
    slower per candidate on periodic boxes.  ``wrap[d]`` is false when no pair of
    this sub-group and its candidates can be more than ``L/2`` apart on axis ``d``
    (see ``_group_rows``): then ``min(|dx|, L - |dx|) = |dx|`` bit for bit, and a
    sub-group with no axis to wrap takes the plain loop (most sub-groups of a
    periodic box: 6 operations fewer per candidate in 3D).
    """
    D = pos.shape[1]
    ha = h[a]
    xa = pos[a, 0]
    anyw = False
    for d in range(D):
        anyw = anyw or wrap[d]
    l0 = length[0] if wrap[0] else np.inf
    if D == 3:
        ya = pos[a, 1]
        za = pos[a, 2]
        l1 = length[1] if wrap[1] else np.inf
        l2 = length[2] if wrap[2] else np.inf
        if not anyw:
            for j in range(m):
                hb = max(ha, ch[j])
                dx = xa - cx[j]
                dy = ya - cy[j]
                dz = za - cz[j]
                mask[j] = dx * dx + dy * dy + dz * dz < hb * hb
        else:
            for j in range(m):
                hb = max(ha, ch[j])
                dx = abs(xa - cx[j])
                dy = abs(ya - cy[j])
                dz = abs(za - cz[j])
                dx = min(dx, l0 - dx)
                dy = min(dy, l1 - dy)
                dz = min(dz, l2 - dz)
                mask[j] = dx * dx + dy * dy + dz * dz < hb * hb
    elif D == 2:
        ya = pos[a, 1]
        l1 = length[1] if wrap[1] else np.inf
        for j in range(m):
            hb = max(ha, ch[j])
            dx = abs(xa - cx[j])
            dy = abs(ya - cy[j])
            dx = min(dx, l0 - dx)
            dy = min(dy, l1 - dy)
            mask[j] = dx * dx + dy * dy < hb * hb
    else:
        for j in range(m):
            hb = max(ha, ch[j])
            dx = abs(xa - cx[j])
            dx = min(dx, l0 - dx)
            mask[j] = dx * dx < hb * hb
    o = 0
    for j in range(m):
        out[o0 + o] = ci[j]
        o += mask[j]
    return o


@njit(cache=True)
def _group_rows(g, group_first, group_count, group_lo, group_hi, group_hmax, pos, h,
                node_first, node_count, node_parent, node_lo, node_hi, node_hmax,
                child_first, child_count, periodic, length, stack_size, nsub, index_of,
                identity, sort_keys, pool, o, end, counts, src):
    """Write the rows of the particles of group ``g`` into ``pool`` from ``o`` on, one
    after the other: row of sorted particle ``a`` at ``src[a]``, length ``counts[a]``,
    entries ``index_of[b]`` (``b`` itself if ``identity``), ascending by output index
    if ``sort_keys``.  Returns the new end of the written part, or -1 when
    ``pool[o:end]`` may be too small (the caller gives the group more room and
    runs it again).  Scratch is allocated here, per group: each thread writes only
    its own group's rows and its own part of the pool."""
    D = pos.shape[1]
    stack = np.empty(stack_size, dtype=np.int64)
    leaves = np.empty(256, dtype=np.int64)
    nleaf = _walk(g, group_lo, group_hi, group_hmax, node_lo, node_hi, node_hmax,
                  child_first, child_count, periodic, length, stack, leaves)
    while nleaf < 0:
        leaves = np.empty(4 * leaves.shape[0], dtype=np.int64)
        nleaf = _walk(g, group_lo, group_hi, group_hmax, node_lo, node_hi, node_hmax,
                      child_first, child_count, periodic, length, stack, leaves)
    # The walk is per group (ncrit particles share it); the candidates are per
    # sub-group (consecutive sibling leaves, at most nsub particles): it keeps the
    # listed leaves its box can reach and gathers their particles into contiguous
    # arrays, which each of its particles then tests exactly (vectorised, no
    # branch).  Measured at 1e5 in 3D, 50 neighbours, one thread: a gather per
    # group tested 600 candidates per particle, per leaf 180 (leaves of ~3
    # particles: the box filter and gather then dominate) at 3.2 us per
    # particle, per sub-group of <= 32 at 2.4 us; a box test per particle and
    # leaf was 2x slower than any of these.
    m = 0
    for li in range(nleaf):
        m += node_count[leaves[li]]
    cb = np.empty(m if sort_keys else 0, dtype=np.int64)
    ci = np.empty(m, dtype=pool.dtype)
    cx = np.empty(m)
    cy = np.empty(m if D > 1 else 0)
    cz = np.empty(m if D > 2 else 0)
    ch = np.empty(m)
    mask = np.empty(m, dtype=np.uint8)
    buf = np.empty(m, dtype=pool.dtype)
    g0 = group_first[g]
    g1 = g0 + group_count[g]
    sub_lo = np.empty(D)
    sub_hi = np.empty(D)
    reach = np.empty(D)
    wrap = np.zeros(3, dtype=np.bool_)
    si = 0
    while si < nleaf:
        s = leaves[si]
        if node_first[s] < g0 or node_first[s] >= g1:
            si += 1
            continue  # not a leaf of this group
        # a sub-group: this leaf and the next sibling leaves while they fit in nsub
        a0 = node_first[s]
        na = node_count[s]
        hs = node_hmax[s]
        for d in range(D):
            sub_lo[d] = node_lo[s, d]
            sub_hi[d] = node_hi[s, d]
        sj = si + 1
        while sj < nleaf:
            t = leaves[sj]
            # (a sibling leaf past the group's end is the next group's: merging it
            # here searched its particles twice)
            if (node_first[t] != a0 + na or node_first[t] >= g1
                    or node_parent[t] != node_parent[s] or na + node_count[t] > nsub):
                break
            na += node_count[t]
            hs = max(hs, node_hmax[t])
            for d in range(D):
                sub_lo[d] = min(sub_lo[d], node_lo[t, d])
                sub_hi[d] = max(sub_hi[d], node_hi[t, d])
            sj += 1
        si = sj
        for d in range(D):
            reach[d] = 0.0
        ms = 0
        for li in range(nleaf):
            n = leaves[li]
            H = max(hs, node_hmax[n])
            if _box_gap2_sub(sub_lo, sub_hi, node_lo, node_hi, n, periodic, length) >= H * H:
                continue
            # the largest raw |x_a - x_b| this leaf can give on each axis: each
            # difference is at most its box bound, and rounding is monotonic
            for d in range(D):
                reach[d] = max(reach[d], max(sub_hi[d] - node_lo[n, d], node_hi[n, d] - sub_lo[d]))
            if sort_keys:
                # to sort by output index, pack it above the sorted index (N < 2**31)
                for b in range(node_first[n], node_first[n] + node_count[n]):
                    cb[ms] = (index_of[b] << 31) | b
                    ms += 1
            else:
                for b in range(node_first[n], node_first[n] + node_count[n]):
                    ci[ms] = b if identity else index_of[b]
                    cx[ms] = pos[b, 0]
                    if D > 1:
                        cy[ms] = pos[b, 1]
                    if D > 2:
                        cz[ms] = pos[b, 2]
                    ch[ms] = h[b]
                    ms += 1
        # no image needed on axis d when every raw |dx| <= reach <= L - reach: then
        # min(|dx|, L - |dx|) is |dx| itself (monotonic rounding again)
        for d in range(D):
            wrap[d] = periodic[d] and not (reach[d] <= length[d] - reach[d])
        if sort_keys:
            # Sorting the candidates once per sub-group makes every row come out
            # ascending: cheaper than sorting each row afterwards, and packing keeps
            # the gather below in cache (a lookup of b by output index missed it).
            cb[:ms].sort()
            for j in range(ms):
                b = cb[j] & 0x7FFFFFFF
                ci[j] = cb[j] >> 31
                cx[j] = pos[b, 0]
                if D > 1:
                    cy[j] = pos[b, 1]
                if D > 2:
                    cz[j] = pos[b, 2]
                ch[j] = h[b]
        for a in range(a0, a0 + na):
            if o + ms > end:
                return -1
            # through a per-group buffer: compacting straight into the pool made the
            # search 40-80% slower, by an amount that changed from process to process
            # (0.18-0.24 against 0.13 s at 1e5: a layout effect of the stores)
            c = _scan(a, pos, h, cx, cy, cz, ch, ci, np.int64(ms), wrap, length, mask, buf, 0)
            for k in range(c):
                pool[o + k] = buf[k]
            counts[a] = c
            src[a] = o
            o += c
    return o


@njit(cache=True, parallel=True)
def _rows_parallel(chunk_first, chunk_last, chunk_start, chunk_end, group_first, group_count,
                   group_lo, group_hi, group_hmax, pos, h, node_first, node_count,
                   node_parent, node_lo, node_hi, node_hmax, child_first, child_count,
                   periodic, length, stack_size, nsub, index_of, identity, sort_keys, pool,
                   counts, src, reached, used):
    """Chunk ``k`` (consecutive groups ``chunk_first[k]:chunk_last[k]``) writes its rows
    into ``pool[chunk_start[k]:chunk_end[k]]``; ``reached[k]`` is the first group it
    could not fit (``chunk_last[k]`` when done), ``used[k]`` the entries written."""
    for kk in prange(chunk_first.shape[0]):
        k = np.int64(kk)  # a prange index is uint64: one specialisation of the helper
        o = chunk_start[k]
        g = chunk_first[k]
        while g < chunk_last[k]:
            o2 = _group_rows(g, group_first, group_count, group_lo, group_hi, group_hmax, pos,
                             h, node_first, node_count, node_parent, node_lo, node_hi,
                             node_hmax, child_first, child_count, periodic, length, stack_size,
                             nsub, index_of, identity, sort_keys, pool, o, chunk_end[k],
                             counts, src)
            if o2 < 0:
                break
            o = o2
            g += 1
        reached[k] = g
        used[k] = o - chunk_start[k]


@njit(cache=True)
def _rows_serial(chunk_first, chunk_last, chunk_start, chunk_end, group_first, group_count,
                 group_lo, group_hi, group_hmax, pos, h, node_first, node_count, node_parent,
                 node_lo, node_hi, node_hmax, child_first, child_count, periodic, length,
                 stack_size, nsub, index_of, identity, sort_keys, pool, counts, src, reached,
                 used):
    for k in range(chunk_first.shape[0]):
        o = chunk_start[k]
        g = chunk_first[k]
        while g < chunk_last[k]:
            o2 = _group_rows(g, group_first, group_count, group_lo, group_hi, group_hmax, pos,
                             h, node_first, node_count, node_parent, node_lo, node_hi,
                             node_hmax, child_first, child_count, periodic, length, stack_size,
                             nsub, index_of, identity, sort_keys, pool, o, chunk_end[k],
                             counts, src)
            if o2 < 0:
                break
            o = o2
            g += 1
        reached[k] = g
        used[k] = o - chunk_start[k]


@njit(cache=True, parallel=True)
def _place_rows_parallel(src, counts, row_of, identity, offsets, pool, out):
    """Copy the row of sorted particle ``a`` from ``pool[src[a]:]`` to its place in the
    CSR array, row ``a`` (``identity``) or ``row_of[a]``."""
    for aa in prange(src.shape[0]):
        a = np.int64(aa)
        s = src[a]
        o = offsets[a] if identity else offsets[row_of[a]]
        for k in range(counts[a]):
            out[o + k] = pool[s + k]


@njit(cache=True)
def _place_rows_serial(src, counts, row_of, identity, offsets, pool, out):
    for a in range(src.shape[0]):
        s = src[a]
        o = offsets[a] if identity else offsets[row_of[a]]
        for k in range(counts[a]):
            out[o + k] = pool[s + k]



# ---------------------------------------------------------------------------
# Python wrappers
# ---------------------------------------------------------------------------

def find_groups(tree: Tree, ncrit: int):
    """Groups of at most ``ncrit`` particles for the walk, in key order.

    Start from the largest nodes with at most ``ncrit`` particles (and the leaves
    that hold more: coincident particles at the deepest level), then merge runs of
    consecutive siblings while the total stays within ``ncrit``.  The octree's
    node sizes jump by 8 per level, so nodes alone gave groups of 6 particles for
    ``ncrit = 32`` at N = 2e5 (and a walk per 6 particles); merged siblings stay
    inside their parent's cell and give groups of ncrit/2 to ncrit.

    Returns ``(first, count, lo, hi, hmax)``: each group's run of sorted particles,
    bounding box and largest h.  Every particle is in exactly one group.
    """
    count = tree.node_count
    small = (count <= ncrit) | (tree.node_child_count == 0)
    parent = tree.node_parent
    top = parent < 0
    parent_big = np.ones_like(small)
    parent_big[~top] = count[parent[~top]] > ncrit
    nodes = np.flatnonzero(small & parent_big & (count > 0))
    nodes = nodes[np.argsort(tree.node_first[nodes], kind="stable")]
    return _merge_groups(nodes, int(ncrit), tree.node_first, tree.node_count,
                         tree.node_parent, tree.node_lo, tree.node_hi, tree.node_hmax)


@njit(cache=True)
def _merge_groups(nodes, ncrit, node_first, node_count, node_parent, node_lo, node_hi,
                  node_hmax):
    m = nodes.shape[0]
    D = node_lo.shape[1]
    first = np.empty(m, dtype=np.int64)
    count = np.empty(m, dtype=np.int64)
    lo = np.empty((m, D))
    hi = np.empty((m, D))
    hmax = np.empty(m)
    ng = -1
    prev_parent = -2
    for i in range(m):
        n = nodes[i]
        p = node_parent[n]
        if ng >= 0 and p == prev_parent and p >= 0 and count[ng] + node_count[n] <= ncrit:
            count[ng] += node_count[n]
            hmax[ng] = max(hmax[ng], node_hmax[n])
            for d in range(D):
                lo[ng, d] = min(lo[ng, d], node_lo[n, d])
                hi[ng, d] = max(hi[ng, d], node_hi[n, d])
        else:
            ng += 1
            first[ng] = node_first[n]
            count[ng] = node_count[n]
            hmax[ng] = node_hmax[n]
            for d in range(D):
                lo[ng, d] = node_lo[n, d]
                hi[ng, d] = node_hi[n, d]
        prev_parent = p
    ng += 1
    return first[:ng].copy(), count[:ng].copy(), lo[:ng].copy(), hi[:ng].copy(), hmax[:ng].copy()


def _check_half_box(tree: Tree, hmax: float) -> None:
    for d, per in enumerate(tree.periodic):
        length = tree.box_hi[d] - tree.box_lo[d]
        if per and hmax > 0.5 * length:
            raise ValueError(
                f"h = {hmax} exceeds half the periodic box length {length} on axis {d}: "
                "a particle would meet several images of another")


def neighbour_lists(tree_or_pos, h=None, *, ncrit: int = 64, nsub: int = 32,
                    numbering: str = "original", sort_rows: bool = False, **build_options):
    """Neighbour lists (CSR ``offsets``, ``indices``) of all pairs with
    ``|r_ab| < max(h_a, h_b)``, self included; see the module docstring."""
    if isinstance(tree_or_pos, Tree):
        if h is not None or build_options:
            raise TypeError("with a Tree, h and build options come from the tree")
        tree = tree_or_pos
    else:
        if h is None:
            raise TypeError("neighbour_lists(pos, h): h is required with positions")
        tree = build_tree(tree_or_pos, None, h, **build_options)
    if numbering not in ("original", "tree"):
        raise ValueError(f"numbering must be 'original' or 'tree', not {numbering!r}")
    if tree.n_particles >= 2**31:
        raise ValueError("more than 2**31 particles: not supported by one tree")
    ncrit, nsub = int(ncrit), int(nsub)
    if ncrit < 1 or nsub < 1:
        raise ValueError(f"ncrit and nsub must be at least 1, not {ncrit} and {nsub}")
    N = tree.n_particles
    if N == 0:
        return np.zeros(1, dtype=np.int64), np.empty(0, dtype=np.int32)
    if not (tree.h > 0).all():
        bad = np.flatnonzero(~(tree.h > 0))
        s = bad[np.argmin(tree.order[bad])]  # the first in the caller's numbering
        raise ParticleError(f"particle at index {tree.order[s]} has h = {tree.h[s]}; "
                            "the neighbour search needs h > 0", tree.order[s])
    _check_half_box(tree, float(tree.h.max()))

    groups = find_groups(tree, ncrit)
    periodic = np.array(tree.periodic, dtype=np.bool_)
    length = np.ascontiguousarray(tree.box_hi - tree.box_lo, dtype=np.float64)
    stack_size = (1 << tree.dim) * (tree.depth + 1) + 1
    identity = numbering == "tree"
    if identity:
        sort_rows = False  # already ascending: leaves are visited in key order
    args = (*groups, tree.pos, tree.h, tree.node_first, tree.node_count, tree.node_parent,
            tree.node_lo, tree.node_hi, tree.node_hmax, tree.node_child_first,
            tree.node_child_count, periodic, length, stack_size, int(nsub), tree.order,
            identity, bool(sort_rows))
    # a parallel region costs up to a scheduler time slice to start on a busy machine
    parallel = N >= PARALLEL_MIN_PARTICLES
    # int32 indices below 2**31 particles: half the memory and bandwidth of int64
    # (first touch of the 400 MB of int64 lists at N = 1e6 cost 0.5 us per particle)
    index_dtype = np.int32 if N < 2**31 else np.int64
    counts, src, pool = _search_rows(groups[1], args, parallel, index_dtype)
    if identity:
        row_counts = counts
    else:
        row_counts = np.empty_like(counts)
        row_counts[tree.order] = counts
    offsets = np.zeros(N + 1, dtype=np.int64)
    np.cumsum(row_counts, out=offsets[1:])
    indices = np.empty(int(offsets[-1]), dtype=index_dtype)
    place = _place_rows_parallel if parallel else _place_rows_serial
    place(src, counts, tree.order, identity, offsets, pool, indices)
    _PAIRS_HINT[0] = offsets[-1] / N
    return offsets, indices


def _search_rows(group_count, args, parallel, index_dtype):
    """Every row, in one search pass, into a pool: returns ``(counts, src, pool)``,
    the row of sorted particle ``a`` being ``pool[src[a]:src[a] + counts[a]]``.

    The groups are cut into chunks of consecutive groups of about
    ``_CHUNK_PARTICLES`` particles, searched in parallel (dynamically scheduled:
    clustered data make groups cost very different amounts, and a descheduled
    thread on a busy machine leaves its work to the others), each writing its
    rows one after the other into its own part of the pool, sized from the
    pairs per particle of the last search.  A chunk whose part is too small stops
    at a group boundary and continues, in a second round, in a larger part of a
    larger pool (the first part is kept: no row is searched twice but the
    interrupted group's).  A count pass then a fill pass (the former original
    numbering) walked and tested every candidate twice; bounds per group (walk
    and box filter) then per-group slots (the former tree numbering) cost 1/6 of
    the search more than this, and a copy of the lists more."""
    N = args[5].shape[0]
    G = group_count.shape[0]
    rows = _rows_parallel if parallel else _rows_serial
    pre = np.zeros(G + 1, dtype=np.int64)  # particles before group g: pre[g]
    np.cumsum(group_count, out=pre[1:])
    nchunk = max(1, min(G, N // _CHUNK_PARTICLES)) if parallel else 1
    cut = np.searchsorted(pre[1:], (np.arange(1, nchunk) * N) // nchunk, side="right")
    first = np.unique(np.concatenate(([0], cut)))
    first = first[first < G]
    last = np.append(first[1:], G)
    todo = pre[last] - pre[first]  # particles per chunk
    per = min(1.25 * _PAIRS_HINT[0] + 8.0, _POOL_PAIRS / N)
    need = np.maximum(1, (todo * per).astype(np.int64))
    counts = np.empty(N, dtype=np.int64)
    src = np.empty(N, dtype=np.int64)
    pool = np.empty(0, dtype=index_dtype)
    spare = getattr(_SCRATCH, "pool", None)
    # Groups are chunk-sized work units; prange's default splits its range into one
    # static block per thread.  Set here and restored: the global setting slows every
    # later loop, and calling it inside the jitted function makes numba refuse to
    # cache it (a ctypes global).
    old_chunk = set_parallel_chunksize(1)
    try:
        while first.shape[0]:
            start = pool.shape[0] + np.concatenate(([0], np.cumsum(need[:-1])))
            end = start + need
            if spare is not None and spare.dtype == index_dtype and spare.shape[0] >= end[-1]:
                grown = spare  # last call's pool: its pages are mapped already
            else:
                grown = np.empty(int(end[-1]), dtype=index_dtype)
            spare = None
            grown[:pool.shape[0]] = pool
            pool = grown
            reached = np.empty_like(first)
            used = np.empty_like(first)
            rows(first, last, start, end, *args, pool, counts, src, reached, used)
            left = reached < last
            if not left.any():
                break
            # the unfinished chunks continue with twice the room, and at least their
            # own pairs per particle so far over their remaining particles
            done = pre[reached] - pre[first]
            rest = pre[last] - pre[reached]
            rate = np.where(done > 0, used / np.maximum(done, 1), 2.0 * per)
            need = np.maximum(2 * need, (1.25 * rate * rest).astype(np.int64) + 1)[left]
            first, last = reached[left], last[left]
    finally:
        set_parallel_chunksize(old_chunk)
    _SCRATCH.pool = pool
    return counts, src, pool


def neighbour_lists_direct(pos, h, *, periodic=False, box=None, chunk: int = 512):
    """O(N^2) numpy reference of ``neighbour_lists``: the same criterion, evaluated
    with the same floating-point operations, rows sorted, original numbering."""
    pos = np.asarray(pos, dtype=np.float64)
    if pos.ndim == 1:
        pos = pos[:, None]
    N, D = pos.shape
    h = np.broadcast_to(np.asarray(h, dtype=np.float64), (N,))
    periodic = _normalise_periodic(periodic, D)
    if any(periodic):
        if box is None:
            raise ValueError("periodic search needs box=(lo, hi)")
        lo, hi = _normalise_box(box, D)
        pos = wrap_positions(pos, lo, hi, periodic)
        length = hi - lo
    else:
        length = np.ones(D)
    rows = []
    for start in range(0, N, chunk):
        a = slice(start, min(N, start + chunk))
        r2 = np.zeros((a.stop - a.start, N))
        for d in range(D):
            dx = pos[a, d][:, None] - pos[None, :, d]
            if periodic[d]:
                half = 0.5 * length[d]
                dx = np.where(dx > half, dx - length[d], np.where(dx < -half, dx + length[d], dx))
            r2 += dx * dx
        hab = np.maximum(h[a][:, None], h[None, :])
        rows.extend(np.flatnonzero(row) for row in (r2 < hab * hab))
    offsets = np.zeros(N + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(r) for r in rows])
    indices = np.concatenate(rows).astype(np.int64) if rows else np.empty(0, dtype=np.int64)
    return offsets, indices
