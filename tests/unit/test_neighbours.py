"""Neighbour lists by group walk (core/traversal.py) against the O(N^2) search.

The criterion is |r_ab| < max(h_a, h_b), minimum image on periodic axes, self
included.  Lists must equal the brute-force ones exactly, as sets per row: pruning
is proven safe in floating point (box bounds use the pair test's own operations),
so there is no tolerance, and lattice inputs with pairs exactly at r = h test the
strict inequality on both sides.
"""

import numba
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flecsph.core.traversal import find_groups, neighbour_lists, neighbour_lists_direct
from flecsph.core.tree import build_tree

DIMS = (1, 2, 3)


def rows(offsets, indices):
    return [np.sort(indices[offsets[i]:offsets[i + 1]]) for i in range(len(offsets) - 1)]


def assert_same_lists(got, want):
    go, gi = got
    wo, wi = want
    assert go.dtype == np.int64 and go.shape == wo.shape
    assert go[0] == 0 and go[-1] == len(gi)
    for i, (a, b) in enumerate(zip(rows(go, gi), rows(wo, wi))):
        np.testing.assert_array_equal(a, b, err_msg=f"row {i}")


def check(pos, h, **kw):
    """Search with the given options; compare with the reference; return the lists."""
    search_kw = {k: v for k, v in kw.items() if k in ("ncrit", "nsub", "numbering", "sort_rows")}
    build_kw = {k: v for k, v in kw.items() if k not in search_kw}
    ref_kw = {k: v for k, v in build_kw.items() if k in ("periodic", "box")}
    got = neighbour_lists(pos, h, **search_kw, **build_kw)
    want = neighbour_lists_direct(pos, h, **ref_kw)
    assert_same_lists(got, want)
    return got


def unit_box(D):
    return (np.zeros(D), np.ones(D))


def uniform(n, D, seed, hmin=0.05, hmax=0.2):
    rng = np.random.default_rng(seed)
    return rng.random((n, D)), rng.uniform(hmin, hmax, n) * (0.4 if D == 1 else 1.0)


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("periodic", ["none", "all", "first"])
@pytest.mark.parametrize("curve", ["morton", "hilbert"])
def test_uniform_variable_h(D, periodic, curve):
    pos, h = uniform(300, D, seed=D)
    per = {"none": False, "all": True, "first": (True,) + (False,) * (D - 1)}[periodic]
    kw = dict(periodic=per, box=unit_box(D)) if periodic != "none" else {}
    check(pos, h, curve=curve, bucket_size=4, ncrit=16, **kw)


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("bucket,ncrit,nsub", [(1, 1, 1), (2, 3, 2), (8, 4, 16), (16, 64, 32),
                                               (64, 8, 4), (4, 32, 1)])
def test_any_bucket_and_group_size(D, bucket, ncrit, nsub):
    pos, h = uniform(200, D, seed=10 + D)
    check(pos, h, bucket_size=bucket, ncrit=ncrit, nsub=nsub)
    check(pos, h, bucket_size=bucket, ncrit=ncrit, nsub=nsub, periodic=True, box=unit_box(D))


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("n", [1, 2, 3, 17, 64, 65])
def test_awkward_sizes(D, n):
    pos, h = uniform(n, D, seed=n)
    check(pos, h, bucket_size=2, ncrit=4)


@pytest.mark.parametrize("D", DIMS)
def test_clustered_data_spanning_1e6_in_density(D):
    """A clump 1e6 times denser than the background, h following the density."""
    rng = np.random.default_rng(20)
    side = 1e-6 ** (1.0 / D)
    background = rng.random((200, D))
    clump = 0.3 + side * rng.random((200, D))
    pos = np.vstack([background, clump])
    h = np.concatenate([np.full(200, 2.5 * 200 ** (-1.0 / D)),
                        np.full(200, 2.5 * side * 200 ** (-1.0 / D))])
    offsets, _ = check(pos, h, bucket_size=4, ncrit=16)
    assert np.diff(offsets)[200:].mean() > 5  # the clump has neighbours of its own
    check(pos, h, bucket_size=4, ncrit=16, periodic=True, box=unit_box(D))


@pytest.mark.parametrize("D", DIMS)
def test_coincident_particles(D):
    rng = np.random.default_rng(30)
    pos = np.vstack([np.full((80, D), 0.5), rng.random((60, D)), np.full((5, D), 0.9)])
    h = rng.uniform(0.01, 0.2, len(pos))
    offsets, indices = check(pos, h, bucket_size=4, ncrit=8)
    # the 80 coincident particles all list each other
    for i in range(80):
        assert set(range(80)) <= set(indices[offsets[i]:offsets[i + 1]].tolist())
    check(pos, h, bucket_size=4, ncrit=8, periodic=True, box=unit_box(D))


def test_all_particles_at_one_point_and_a_single_particle():
    for D in DIMS:
        pos = np.full((40, D), 3.0)
        offsets, indices = check(pos, np.full(40, 1e-9), ncrit=8)
        assert (np.diff(offsets) == 40).all()
        offsets, indices = check(np.zeros((1, D)), np.ones(1))
        assert offsets.tolist() == [0, 1] and indices.tolist() == [0]


def test_particles_on_a_line_in_3d():
    rng = np.random.default_rng(40)
    pos = np.zeros((300, 3))
    pos[:, 1] = rng.random(300)
    check(pos, np.full(300, 0.02), bucket_size=4, ncrit=16)
    pos[:, 2] = 0.5 * pos[:, 1]  # a diagonal line
    check(pos, np.full(300, 0.02), bucket_size=4, ncrit=16)


@pytest.mark.parametrize("D", DIMS)
def test_lattice_with_pairs_exactly_at_h(D):
    """Lattice spacing dx with h = 2 dx: pairs at exactly r = h are not neighbours,
    r just below are; across the periodic boundary as well."""
    n = {1: 40, 2: 12, 3: 6}[D]
    g = (np.arange(n) + 0.5) / n
    pos = np.stack(np.meshgrid(*([g] * D), indexing="ij"), axis=-1).reshape(-1, D)
    for factor in (1.0, 2.0, 1.5):
        h = np.full(len(pos), factor / n)
        check(pos, h, bucket_size=2, ncrit=8)
        check(pos, h, bucket_size=2, ncrit=8, periodic=True, box=unit_box(D))


@pytest.mark.parametrize("D", DIMS)
def test_particles_on_the_periodic_box_edge(D):
    rng = np.random.default_rng(50)
    pos = rng.random((120, D))
    pos[:20, 0] = 0.0
    pos[20:40, 0] = np.nextafter(1.0, 0.0)
    pos[40:45] = 0.0  # the corner
    h = rng.uniform(0.05, 0.3, len(pos)) * (0.5 if D == 1 else 1.0)
    got = check(pos, h, periodic=True, box=unit_box(D), bucket_size=4, ncrit=8)
    # particles at x = 0 and x = 1 - eps meet across the boundary
    row = set(got[1][got[0][0]:got[0][1]].tolist())
    assert row & set(range(20, 40))


def test_particles_outside_a_periodic_box_are_wrapped():
    rng = np.random.default_rng(60)
    pos = rng.random((150, 2))
    h = np.full(150, 0.15)
    shifted = pos + np.array([3.0, -2.0])  # whole periods away
    box = (np.zeros(2), np.ones(2))
    a = neighbour_lists(pos, h, periodic=True, box=box)
    b = neighbour_lists(shifted, h, periodic=True, box=box)
    assert_same_lists(b, a)


def test_self_is_listed_and_lists_are_symmetric():
    pos, h = uniform(400, 3, seed=70, hmin=0.02, hmax=0.3)
    offsets, indices = neighbour_lists(pos, h)
    pairs = set()
    for i in range(len(pos)):
        row = indices[offsets[i]:offsets[i + 1]]
        assert i in row
        assert len(np.unique(row)) == len(row)
        pairs.update((i, int(j)) for j in row)
    assert all((j, i) in pairs for i, j in pairs)


def test_tree_numbering_sorted_rows_and_dtypes():
    pos, h = uniform(500, 2, seed=80)
    tree = build_tree(pos, None, h, bucket_size=4)
    o1, i1 = neighbour_lists(tree, ncrit=16)
    o2, i2 = neighbour_lists(tree, ncrit=16, sort_rows=True)
    o3, i3 = neighbour_lists(tree, ncrit=16, numbering="tree")
    assert i1.dtype == np.int32 and o1.dtype == np.int64
    np.testing.assert_array_equal(o1, o2)
    for i in range(len(pos)):
        row = i2[o2[i]:o2[i + 1]]
        assert (np.diff(row) > 0).all()
        np.testing.assert_array_equal(np.sort(i1[o1[i]:o1[i + 1]]), row)
    # tree numbering: row s is the sorted particle s, ascending, indices sorted too
    order = tree.order
    for s in range(len(pos)):
        row = i3[o3[s]:o3[s + 1]]
        assert (np.diff(row) > 0).all()
        np.testing.assert_array_equal(np.sort(order[row]), i2[o2[order[s]]:o2[order[s] + 1]])


def test_groups_cover_every_particle_once():
    for D in DIMS:
        pos, h = uniform(700, D, seed=90)
        tree = build_tree(pos, None, h, bucket_size=4)
        for ncrit in (1, 5, 32, 1000):
            first, count, lo, hi, hmax = find_groups(tree, ncrit)
            assert (np.diff(first) == count[:-1]).all() and first[0] == 0
            assert count.sum() == len(pos)
            assert (count <= max(ncrit, 4)).all()
            for g in range(len(first)):
                p = tree.pos[first[g]:first[g] + count[g]]
                np.testing.assert_array_equal(lo[g], p.min(axis=0))
                np.testing.assert_array_equal(hi[g], p.max(axis=0))
                assert hmax[g] == tree.h[first[g]:first[g] + count[g]].max()


@pytest.mark.parametrize("periodic", [False, True])
def test_serial_and_parallel_passes_give_identical_lists(periodic, monkeypatch):
    import flecsph.core.traversal as traversal

    pos, h = uniform(3000, 3, seed=100, hmin=0.03, hmax=0.1)
    tree = build_tree(pos, None, h, bucket_size=8, periodic=periodic, box=unit_box(3))
    old = numba.get_num_threads()
    out = []
    try:
        for threshold, nt in ((10**9, 1), (1, 1), (1, numba.config.NUMBA_NUM_THREADS)):
            monkeypatch.setattr(traversal, "PARALLEL_MIN_PARTICLES", threshold)
            numba.set_num_threads(nt)
            out.append(neighbour_lists(tree, ncrit=32))
    finally:
        numba.set_num_threads(old)
    for other in out[1:]:
        np.testing.assert_array_equal(out[0][0], other[0])
        np.testing.assert_array_equal(out[0][1], other[1])
    assert_same_lists(out[0], neighbour_lists_direct(pos, h, periodic=periodic, box=unit_box(3)))


def test_invalid_inputs():
    pos, h = uniform(20, 3, seed=0)
    bad = pos.copy()
    bad[13] = np.nan
    with pytest.raises(ValueError, match="particle at index 13"):
        neighbour_lists(bad, h)
    h0 = h.copy()
    h0[5] = 0.0
    with pytest.raises(ValueError, match="particle at index 5"):
        neighbour_lists(pos, h0)
    with pytest.raises(ValueError, match="half the periodic box"):
        neighbour_lists(pos, np.full(20, 0.6), periodic=True, box=unit_box(3))
    with pytest.raises(ValueError, match="ncrit"):
        neighbour_lists(pos, h, ncrit=0)
    with pytest.raises(ValueError, match="nsub"):
        neighbour_lists(pos, h, nsub=0)
    with pytest.raises(ValueError, match="numbering"):
        neighbour_lists(pos, h, numbering="sorted")
    with pytest.raises(TypeError):
        neighbour_lists(pos)
    with pytest.raises(TypeError):
        neighbour_lists(build_tree(pos, None, h), h)


def test_empty_input():
    offsets, indices = neighbour_lists(np.empty((0, 3)), np.empty(0))
    assert offsets.tolist() == [0] and indices.size == 0


# ---------------------------------------------------------------------------
# hypothesis: random small cases, including duplicated points and periodic subsets
# ---------------------------------------------------------------------------

@st.composite
def cases(draw):
    D = draw(st.integers(1, 3))
    n = draw(st.integers(1, 60))
    coord = st.floats(0.0, 1.0, allow_nan=False, exclude_max=True)
    distinct = draw(st.lists(st.tuples(*[coord] * D), min_size=1, max_size=n))
    # repeat some points to make coincident particles
    picks = draw(st.lists(st.integers(0, len(distinct) - 1), min_size=n, max_size=n))
    pos = np.array([distinct[i] for i in picks], dtype=np.float64).reshape(n, D)
    periodic = tuple(draw(st.lists(st.booleans(), min_size=D, max_size=D)))
    hcap = 0.5 if any(periodic) else 1.0
    h = np.array(draw(st.lists(st.floats(1e-3, hcap), min_size=n, max_size=n)))
    bucket = draw(st.integers(1, 8))
    ncrit = draw(st.integers(1, 16))
    nsub = draw(st.integers(1, 16))
    curve = draw(st.sampled_from(["morton", "hilbert"]))
    return pos, h, periodic, bucket, ncrit, nsub, curve


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_hypothesis_against_brute_force(case):
    pos, h, periodic, bucket, ncrit, nsub, curve = case
    D = pos.shape[1]
    kw = dict(periodic=periodic, box=unit_box(D)) if any(periodic) else {}
    check(pos, h, bucket_size=bucket, ncrit=ncrit, nsub=nsub, curve=curve, **kw)


def to_original_numbering(tree, offsets, indices):
    """Tree-numbered CSR lists in the caller's numbering (rows ascending)."""
    order = tree.order
    rows_ = [None] * len(order)
    for s in range(len(order)):
        rows_[order[s]] = np.sort(order[indices[offsets[s]:offsets[s + 1]]])
    out_off = np.zeros(len(order) + 1, dtype=np.int64)
    out_off[1:] = np.cumsum([len(r) for r in rows_])
    return out_off, np.concatenate(rows_)


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("periodic", ["none", "all", "first"])
def test_tree_numbering_single_pass_in_many_blocks(D, periodic, monkeypatch):
    """The tree numbering's single pass (blocks of groups, per-group slots, then
    compaction) against the reference, with blocks of a few groups, serial and
    parallel, and bit-for-bit the same arrays on any number of threads."""
    import flecsph.core.traversal as traversal

    per = {"none": False, "all": True, "first": [True] + [False] * (D - 1)}[periodic]
    n = 1500
    pos, h = uniform(n, D, seed=110, hmin=0.02, hmax=0.08)
    h *= {1: 0.05, 2: 1.0, 3: 2.5}[D]  # ~10 neighbours
    tree = build_tree(pos, None, h, bucket_size=4, periodic=per, box=unit_box(D))
    want = neighbour_lists_direct(pos, h, periodic=per, box=unit_box(D))
    old = numba.get_num_threads()
    out = []
    try:
        for block in (1, 3000, 10**9):
            monkeypatch.setattr(traversal, "_POOL_PAIRS", block)
            for threshold, nt in ((10**9, 1), (1, 1), (1, numba.config.NUMBA_NUM_THREADS)):
                monkeypatch.setattr(traversal, "PARALLEL_MIN_PARTICLES", threshold)
                numba.set_num_threads(nt)
                out.append(neighbour_lists(tree, ncrit=16, nsub=8, numbering="tree"))
    finally:
        numba.set_num_threads(old)
    for other in out[1:]:
        np.testing.assert_array_equal(out[0][0], other[0])
        np.testing.assert_array_equal(out[0][1], other[1])
    o, i = out[0]
    assert i.dtype == np.int32
    for s in range(n):
        assert (np.diff(i[o[s]:o[s + 1]]) > 0).all()
    assert_same_lists(to_original_numbering(tree, o, i), want)


@pytest.mark.parametrize("numbering,sort_rows", [("tree", False), ("original", False),
                                                 ("original", True)])
def test_chunks_that_run_out_of_room_continue(numbering, sort_rows, monkeypatch):
    """The one search pass in many chunks whose parts of the pool are far too small
    (every chunk stops at a group and continues, over many rounds) gives the same
    arrays as one roomy chunk, serial and parallel; and an earlier result is not
    touched by later searches (the pool is reused between calls)."""
    import flecsph.core.traversal as traversal

    pos, h = uniform(3000, 3, seed=120, hmin=0.03, hmax=0.1)
    tree = build_tree(pos, None, h, bucket_size=4, periodic=True, box=unit_box(3))
    want = neighbour_lists_direct(pos, h, periodic=True, box=unit_box(3))
    old = numba.get_num_threads()
    out = []
    try:
        for chunk, pairs, hint, threshold, nt in (
                (10**9, 1 << 28, 64.0, 10**9, 1),  # serial, one chunk, one round
                (40, 1 << 28, 64.0, 1, numba.config.NUMBA_NUM_THREADS),  # 75 chunks
                (40, 1, 1.0, 1, numba.config.NUMBA_NUM_THREADS),  # room for 1 pair each
                (1, 5000, 0.0, 1, 1)):  # a chunk per group
            monkeypatch.setattr(traversal, "_CHUNK_PARTICLES", chunk)
            monkeypatch.setattr(traversal, "_POOL_PAIRS", pairs)
            monkeypatch.setattr(traversal, "_PAIRS_HINT", [hint])
            monkeypatch.setattr(traversal, "PARALLEL_MIN_PARTICLES", threshold)
            numba.set_num_threads(nt)
            out.append(neighbour_lists(tree, ncrit=16, nsub=8, numbering=numbering,
                                       sort_rows=sort_rows))
    finally:
        numba.set_num_threads(old)
    for other in out[1:]:
        np.testing.assert_array_equal(out[0][0], other[0])
        np.testing.assert_array_equal(out[0][1], other[1])
    got = to_original_numbering(tree, *out[0]) if numbering == "tree" else out[0]
    assert_same_lists(got, want)
    if sort_rows or numbering == "tree":
        o, i = out[0]
        assert all((np.diff(i[o[s]:o[s + 1]]) > 0).all() for s in range(len(pos)))
