"""The hashed tree (core/tree.py): node moments against direct sums over the node's
particles, hash-table lookups against the key arithmetic, degenerate inputs."""

import numba
import numpy as np
import pytest

from flecsph.core import keys
from flecsph.core.tree import build_tree, wrap_positions

DIMS = (1, 2, 3)
SIZES = (1, 2, 3, 17, 64, 65, 257)


def uniform(n, D, seed=0):
    rng = np.random.default_rng(seed)
    return rng.random((n, D)), rng.uniform(0.5, 2.0, n), rng.uniform(0.01, 0.1, n)


def check_tree(tree, pos, mass, h):
    """Every structural and moment property of a built tree, against direct sums."""
    N, D = pos.shape
    L = keys.max_level(D)
    # the permutation and the sorted copies
    assert sorted(tree.order.tolist()) == list(range(N))
    np.testing.assert_array_equal(tree.pos, pos[tree.order])
    np.testing.assert_array_equal(tree.mass, mass[tree.order])
    np.testing.assert_array_equal(tree.h, h[tree.order])
    assert np.all(tree.keys[1:] >= tree.keys[:-1])

    first, count = tree.node_first, tree.node_count
    assert tree.node_key[0] == 1 and first[0] == 0 and count[0] == N
    leaves = tree.leaves()
    # leaves partition the particles
    covered = np.zeros(N, dtype=np.int64)
    for n in leaves:
        covered[first[n]:first[n] + count[n]] += 1
    assert (covered == 1).all()
    # over-full leaves only at the deepest level
    full = leaves[count[leaves] > tree.bucket_size]
    assert (tree.node_level[full] == tree.max_level).all()
    for n in range(tree.n_nodes):
        lev = tree.node_level[n]
        f, c = first[n], count[n]
        assert c > 0 or N == 0
        # the node's key is the prefix of its particles' keys
        prefix = tree.keys[f:f + c] >> np.uint64(D * (L - lev))
        assert (prefix == tree.node_key[n]).all()
        assert keys.key_level(tree.node_key[n], D)[0] == lev
        # children partition the node
        cf, cc = tree.node_child_first[n], tree.node_child_count[n]
        if cc:
            kids = np.arange(cf, cf + cc)
            assert (tree.node_parent[kids] == n).all()
            assert count[kids].sum() == c and first[kids[0]] == f
            assert (first[kids[1:]] == first[kids[:-1]] + count[kids[:-1]]).all()
            assert (tree.node_level[kids] == lev + 1).all()
        # moments against direct sums over the node's particles
        p, m, hh = tree.pos[f:f + c], tree.mass[f:f + c], tree.h[f:f + c]
        M = m.sum()
        np.testing.assert_allclose(tree.node_mass[n], M, rtol=1e-13)
        com = (m[:, None] * p).sum(axis=0) / M
        # centre of mass: summed per child, so round-off of order N eps of the extent
        np.testing.assert_allclose(tree.node_com[n], com, rtol=0,
                                   atol=1e-13 * max(1.0, np.abs(p).max()))
        np.testing.assert_array_equal(tree.node_lo[n], p.min(axis=0))
        np.testing.assert_array_equal(tree.node_hi[n], p.max(axis=0))
        assert tree.node_hmax[n] == hh.max()
        rmax = np.sqrt(((p - tree.node_com[n]) ** 2).sum(axis=1)).max()
        com_n = tree.node_com[n]
        corner = np.sqrt((np.maximum(com_n - p.min(axis=0), p.max(axis=0) - com_n) ** 2).sum())
        assert rmax * (1 - 1e-12) <= tree.node_radius[n] <= corner * (1 + 1e-12)
        if cc == 0:
            np.testing.assert_allclose(tree.node_radius[n], rmax, rtol=1e-12, atol=1e-300)
    # level offsets: breadth-first order
    lo_ = tree.level_offsets
    for lev in range(len(lo_) - 1):
        assert (tree.node_level[lo_[lev]:lo_[lev + 1]] == lev).all()
    assert lo_[-1] == tree.n_nodes


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("curve", keys.CURVES)
@pytest.mark.parametrize("n", SIZES)
def test_tree_against_direct_sums(D, curve, n):
    pos, mass, h = uniform(n, D, seed=n)
    tree = build_tree(pos, mass, h, bucket_size=4, curve=curve)
    check_tree(tree, pos, mass, h)


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("bucket", (1, 3, 8, 100))
def test_bucket_size(D, bucket):
    pos, mass, h = uniform(300, D, seed=bucket)
    tree = build_tree(pos, mass, h, bucket_size=bucket)
    check_tree(tree, pos, mass, h)
    assert (tree.node_count[tree.leaves()] <= bucket).all()
    internal = tree.node_child_count > 0
    assert (tree.node_count[internal] > bucket).all()


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("curve", keys.CURVES)
def test_hash_table_agrees_with_key_arithmetic(D, curve):
    pos, mass, h = uniform(500, D, seed=D)
    tree = build_tree(pos, mass, h, bucket_size=2, curve=curve)
    size = tree.table_start.shape[0] - 1
    assert size & (size - 1) == 0 and size >= 2 * tree.n_nodes
    idx = tree.find_nodes(tree.node_key)
    np.testing.assert_array_equal(idx, np.arange(tree.n_nodes))
    for n in range(tree.n_nodes):
        key = int(tree.node_key[n])
        assert tree.find_node(key) == n
        p = tree.parent(key)
        assert p == tree.node_parent[n]
        if p >= 0:
            assert tree.node_key[p] == key >> D
        kids = tree.children(key)
        cf, cc = tree.node_child_first[n], tree.node_child_count[n]
        np.testing.assert_array_equal(kids, np.arange(cf, cf + cc))
        for c in kids:
            assert tree.node_key[c] >> np.uint64(D) == key
    # absent keys: children of leaves, and keys never made
    for n in tree.leaves()[:20]:
        for i in range(2**D):
            assert tree.find_node((int(tree.node_key[n]) << D) | i) == -1
    assert tree.parent(1) == -1
    assert tree.find_node(0) == -1


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("curve", keys.CURVES)
def test_node_cells_contain_their_particles(D, curve):
    pos, mass, h = uniform(400, D, seed=11)
    tree = build_tree(pos, mass, h, bucket_size=4, curve=curve)
    cell_lo, cell_hi = tree.cell_bounds()
    slack = 4 * np.spacing(1.0)
    assert (cell_lo <= tree.node_lo + slack).all()
    assert (tree.node_hi <= cell_hi + slack).all()


def test_coincident_particles_make_one_overfull_leaf_at_max_depth():
    for D in DIMS:
        pos = np.full((100, D), 0.25)
        pos = np.vstack([pos, np.random.default_rng(0).random((20, D))])
        mass, h = np.ones(120), np.full(120, 0.1)
        tree = build_tree(pos, mass, h, bucket_size=8)
        check_tree(tree, pos, mass, h)
        assert tree.depth == keys.max_level(D)
        big = tree.leaves()[tree.node_count[tree.leaves()] >= 100]
        assert len(big) == 1 and tree.node_level[big[0]] == keys.max_level(D)


def test_all_particles_at_one_point_and_a_single_particle():
    for D in DIMS:
        for n in (1, 50):
            pos = np.full((n, D), -7.5)
            tree = build_tree(pos, np.ones(n), np.ones(n))
            check_tree(tree, pos, np.ones(n), np.ones(n))
            if n == 1:
                assert tree.n_nodes == 1


def test_empty_tree():
    tree = build_tree(np.empty((0, 3)))
    assert tree.n_nodes == 1 and tree.node_count[0] == 0 and tree.node_mass[0] == 0
    assert tree.find_node(1) == 0 and len(tree.children(1)) == 0


def test_line_in_3d_and_clustered_data():
    rng = np.random.default_rng(2)
    line = np.zeros((300, 3))
    line[:, 0] = rng.random(300)
    m, h = np.ones(300), np.full(300, 0.01)
    check_tree(build_tree(line, m, h, bucket_size=4), line, m, h)
    # two clumps with a density contrast of 1e6
    clustered = np.vstack([rng.random((150, 3)), 0.5 + 1e-2 * rng.random((150, 3))])
    check_tree(build_tree(clustered, m, h, bucket_size=4), clustered, m, h)


def test_max_level_caps_the_depth():
    pos, mass, h = uniform(500, 3)
    tree = build_tree(pos, mass, h, bucket_size=1, max_level=2)
    assert tree.depth == 2
    check_tree(tree, pos, mass, h)
    with pytest.raises(ValueError, match="max_level"):
        build_tree(pos, mass, h, max_level=22)


def test_given_box_and_periodic_wrap():
    rng = np.random.default_rng(3)
    pos = rng.random((200, 2)) * 4.0 - 1.0   # in [-1, 3)^2
    box = ([0.0, 0.0], [2.0, 1.0])
    with pytest.raises(ValueError, match="box"):
        build_tree(pos, periodic=True)
    tree = build_tree(pos, box=box, periodic=(True, False))
    wrapped = wrap_positions(pos, np.array(box[0]), np.array(box[1]), (True, False))
    assert (wrapped[:, 0] >= 0).all() and (wrapped[:, 0] < 2).all()
    np.testing.assert_array_equal(wrapped[:, 1], pos[:, 1])
    np.testing.assert_array_equal(tree.pos, wrapped[tree.order])
    assert tree.extent == 2.0 and (tree.lo == 0).all()
    # positions inside the box are untouched, bit for bit
    inside = rng.random((50, 2))
    assert wrap_positions(inside, np.zeros(2), np.ones(2), (True, True)) is inside
    check_tree(build_tree(wrapped, box=box, periodic=(True, False)), wrapped,
               np.ones(200), np.zeros(200))


def test_particles_on_the_box_edge():
    """Particles on the upper faces of the given box go to the last cells."""
    g = np.linspace(0.0, 1.0, 9)
    pos = np.stack(np.meshgrid(g, g, g), axis=-1).reshape(-1, 3)
    tree = build_tree(pos, box=(0.0, 1.0), bucket_size=2)
    check_tree(tree, pos, np.ones(len(pos)), np.zeros(len(pos)))


def test_invalid_inputs_name_the_particle():
    from flecsph.core.errors import ParticleError

    pos = np.random.default_rng(0).random((10, 3))
    bad = pos.copy()
    bad[7, 2] = np.nan
    with pytest.raises(ParticleError, match="particle at index 7") as exc:
        build_tree(bad)
    assert exc.value.index == 7  # the caller maps it to the particle's id
    bad[7, 2] = np.inf
    with pytest.raises(ParticleError, match="particle at index 7"):
        build_tree(bad)
    m = np.ones(10)
    m[4] = np.nan
    with pytest.raises(ParticleError, match="particle at index 4") as exc:
        build_tree(pos, m)
    assert exc.value.index == 4
    h = np.ones(10)
    h[2] = -1.0
    with pytest.raises(ParticleError, match="particle at index 2") as exc:
        build_tree(pos, None, h)
    assert exc.value.index == 2
    with pytest.raises(ValueError, match="bucket_size"):
        build_tree(pos, bucket_size=0)
    with pytest.raises(ValueError, match="curve"):
        build_tree(pos, curve="z")
    with pytest.raises(ValueError, match="shape"):
        build_tree(np.zeros((3, 5)))


@pytest.mark.parametrize("curve", keys.CURVES)
def test_serial_and_parallel_loops_build_the_same_tree(curve, monkeypatch):
    """The serial loops (small inputs) and the parallel ones (large inputs), forced
    both ways on one input, bit for bit; the parallel ones on 1 and all threads."""
    import flecsph.core.tree as tree_module

    pos, mass, h = uniform(3000, 3, seed=5)
    trees = []
    old = numba.get_num_threads()
    try:
        for threshold, nt in ((10**9, 1), (1, 1), (1, numba.config.NUMBA_NUM_THREADS)):
            monkeypatch.setattr(keys, "PARALLEL_MIN_PARTICLES", threshold)
            monkeypatch.setattr(tree_module, "PARALLEL_MIN_NODES", threshold)
            numba.set_num_threads(nt)
            trees.append(build_tree(pos, mass, h, bucket_size=4, curve=curve))
    finally:
        numba.set_num_threads(old)
    for other in trees[1:]:
        for name in ("keys", "order", "pos", "node_key", "node_first", "node_count",
                     "node_child_first", "node_mass", "node_com", "node_lo", "node_hi",
                     "node_radius", "node_hmax", "table_start", "table_nodes"):
            np.testing.assert_array_equal(getattr(trees[0], name), getattr(other, name),
                                          err_msg=name)
