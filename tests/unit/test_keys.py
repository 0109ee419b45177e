"""Space-filling-curve keys (core/keys.py) against their defining properties and a
slow pure-Python Morton reference."""

import numpy as np
import pytest

from flecsph.core import keys

DIMS = (1, 2, 3)
CURVES = keys.CURVES


def morton_reference(cell, D, L):
    """Bit-by-bit interleave in Python integers, axis 0 lowest, plus the sentinel."""
    k = 0
    for j in range(L):
        for d in range(D):
            k |= ((int(cell[d]) >> j) & 1) << (D * j + d)
    return k | (1 << (D * L))


def test_max_level():
    assert [keys.max_level(d) for d in DIMS] == [63, 31, 21]
    with pytest.raises(ValueError, match="dimension"):
        keys.max_level(4)


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("curve", CURVES)
def test_keys_have_the_sentinel_at_the_finest_level(D, curve):
    x = np.random.default_rng(0).random((65, D))
    k = keys.compute_keys(x, 0.0, 1.0, curve)
    assert k.dtype == np.uint64 and k.shape == (65,)
    L = keys.max_level(D)
    assert (keys.key_level(k, D) == L).all()
    assert ((k >> np.uint64(D * L)) == 1).all()


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("curve", CURVES)
@pytest.mark.parametrize("n", [1, 2, 3, 17, 64, 65])
def test_decode_of_encode_is_within_one_cell(D, curve, n):
    rng = np.random.default_rng(n)
    lo = np.array([-3.0, 2.5, 10.0][:D])
    extent = 7.0
    x = lo + extent * rng.random((n, D))
    x[0] = lo  # the lower corner
    k = keys.compute_keys(x, lo, extent, curve)
    centre = keys.decode(k, D, lo, extent, curve)
    cell = extent * 2.0 ** -keys.max_level(D)
    # half a cell, plus the rounding of x itself (one ulp of the coordinates)
    tol = 0.5 * cell + 4 * np.spacing(np.abs(x).max() + extent)
    assert np.abs(centre - x).max() <= tol
    cell_lo, cell_hi = keys.cell_bounds(k, D, lo, extent, curve)
    assert (cell_lo <= x).all() and (x <= cell_hi + 4 * np.spacing(extent)).all()


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("curve", CURVES)
def test_points_on_and_outside_the_upper_face_are_clamped(D, curve):
    L = keys.max_level(D)
    x = np.array([[1.0] * D, [1.5] * D, [-0.5] * D])
    k = keys.compute_keys(x, 0.0, 1.0, curve)
    cells, level = keys.decode_cells(k, D, curve)
    top = (1 << L) - 1
    assert (cells[0] == top).all() and (cells[1] == top).all() and (cells[2] == 0).all()
    assert (level == L).all()


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("curve", CURVES)
def test_encode_cells_and_decode_cells_are_inverse(D, curve):
    L = keys.max_level(D)
    rng = np.random.default_rng(1)
    cells = rng.integers(0, 2 ** min(L, 62), size=(200, D), dtype=np.uint64)
    cells[0] = 0
    cells[1] = (1 << L) - 1  # the largest coordinate
    k = keys.encode_cells(cells, curve)
    back, level = keys.decode_cells(k, D, curve)
    np.testing.assert_array_equal(back, cells)
    assert len(np.unique(k)) == len(np.unique(cells, axis=0))


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("curve", CURVES)
def test_fast_keys_equal_the_generic_transform(D, curve):
    """compute_keys (register code) against encode_cells (array code)."""
    L = keys.max_level(D)
    x = np.random.default_rng(2).random((300, D))
    cells = np.floor(x * 2.0**L).astype(np.uint64)
    np.testing.assert_array_equal(keys.compute_keys(x, 0.0, 1.0, curve),
                                  keys.encode_cells(cells, curve))


@pytest.mark.parametrize("D", DIMS)
def test_morton_against_bitwise_reference(D):
    L = keys.max_level(D)
    rng = np.random.default_rng(3)
    cells = rng.integers(0, 2 ** min(L, 62), size=(50, D), dtype=np.uint64)
    k = keys.encode_cells(cells, "morton")
    assert [int(v) for v in k] == [morton_reference(c, D, L) for c in cells]


def test_one_dimension_curves_are_the_coordinate():
    cells = np.array([[0], [1], [12345], [2**63 - 1]], dtype=np.uint64)
    sentinel = np.uint64(1) << np.uint64(63)
    for curve in CURVES:
        np.testing.assert_array_equal(keys.encode_cells(cells, curve), cells[:, 0] | sentinel)


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("curve", CURVES)
def test_keys_are_nested_prefixes(D, curve):
    """The top D*l bits of a key name the level-l cell holding the point, whichever
    curve: cells are contiguous key ranges (the tree relies on it)."""
    L = keys.max_level(D)
    x = np.random.default_rng(4).random((100, D))
    k = keys.compute_keys(x, 0.0, 1.0, curve)
    fine = np.floor(x * 2.0**L).astype(np.uint64)
    for level in (0, 1, 2, 5, L - 1):
        coarse = k >> np.uint64(D * (L - level))
        cells, lev = keys.decode_cells(coarse, D, curve)
        assert (lev == level).all()
        np.testing.assert_array_equal(cells, fine >> np.uint64(L - level))


@pytest.mark.parametrize("D", DIMS)
@pytest.mark.parametrize("curve", CURVES)
def test_order_along_the_curve(D, curve):
    """Every cell of a level appears once along the curve, which starts at the origin;
    sorting points by key orders them by their cells' positions along the curve."""
    level = {1: 6, 2: 4, 3: 3}[D]
    n = 2 ** (D * level)
    sentinel = np.uint64(1) << np.uint64(D * level)
    curve_keys = np.arange(n, dtype=np.uint64) | sentinel
    cells, _ = keys.decode_cells(curve_keys, D, curve)
    assert len(np.unique(cells, axis=0)) == n
    assert (cells[0] == 0).all()
    # points: their level-`level` keys sort as their cells' ranks along the curve
    rank = {tuple(c): i for i, c in enumerate(cells.tolist())}
    x = np.random.default_rng(5).random((200, D))
    k = keys.compute_keys(x, 0.0, 1.0, curve)
    L = keys.max_level(D)
    ranks = np.array([rank[tuple(c)] for c in
                      np.floor(x * 2.0**level).astype(np.int64).tolist()])
    order = np.argsort(k, kind="stable")
    assert (np.diff(ranks[order]) >= 0).all()
    np.testing.assert_array_equal(k >> np.uint64(D * (L - level)),
                                  curve_keys[ranks])


@pytest.mark.parametrize("D", (2, 3))
def test_hilbert_neighbours_on_the_curve_are_adjacent_cells(D):
    """Consecutive Hilbert keys differ by one cell step in exactly one axis: every
    step of a whole coarse level, and random steps at the finest level."""
    level = {2: 5, 3: 4}[D]
    n = 2 ** (D * level)
    level_keys = np.arange(n, dtype=np.uint64) | (np.uint64(1) << np.uint64(D * level))
    cells, _ = keys.decode_cells(level_keys, D, "hilbert")
    step = np.abs(np.diff(cells.astype(np.int64), axis=0))
    assert (step.sum(axis=1) == 1).all()

    L = keys.max_level(D)
    rng = np.random.default_rng(6)
    idx = rng.integers(0, 2 ** (D * L) - 1, size=2000, dtype=np.uint64)
    idx[:3] = [0, 2 ** (D * L) - 2, 2 ** (D * L - 1) - 1]  # ends, and the middle
    sentinel = np.uint64(1) << np.uint64(D * L)
    a, _ = keys.decode_cells(idx | sentinel, D, "hilbert")
    b, _ = keys.decode_cells((idx + np.uint64(1)) | sentinel, D, "hilbert")
    diff = np.abs(a.astype(np.float64) - b.astype(np.float64))  # exact below 2**53
    assert ((diff == 1).sum(axis=1) == 1).all() and ((diff == 0).sum(axis=1) == D - 1).all()


@pytest.mark.parametrize("D", DIMS)
def test_morton_is_not_adjacent_but_hilbert_is(D):
    """A check that the adjacency test can fail: Morton jumps across the domain."""
    level = 3
    n = 2 ** (D * level)
    k = np.arange(n, dtype=np.uint64) | (np.uint64(1) << np.uint64(D * level))
    cells, _ = keys.decode_cells(k, D, "morton")
    step = np.abs(np.diff(cells.astype(np.int64), axis=0)).sum(axis=1)
    assert (step.max() > 1) == (D > 1)


@pytest.mark.parametrize("D", DIMS)
def test_parent_and_child_key_arithmetic(D):
    k = keys.compute_keys(np.random.default_rng(7).random((20, D)), 0.0, 1.0)
    parent = keys.parent_key(k, D)
    assert (keys.key_level(parent, D) == keys.max_level(D) - 1).all()
    for i in range(2**D):
        child = keys.child_key(parent, i, D)
        np.testing.assert_array_equal(keys.parent_key(child, D), parent)
    digit = k & np.uint64(2**D - 1)
    np.testing.assert_array_equal(keys.child_key(parent, digit, D), k)
    assert keys.key_level(np.uint64(1), D)[0] == 0


def test_errors_are_clear():
    x = np.zeros((5, 3))
    x[3, 1] = np.nan
    with pytest.raises(ValueError, match="particle at index 3"):
        keys.compute_keys(x, 0.0, 1.0)
    with pytest.raises(ValueError, match="unknown space-filling curve"):
        keys.compute_keys(np.zeros((2, 2)), 0.0, 1.0, "peano")
    with pytest.raises(ValueError, match="shape"):
        keys.compute_keys(np.zeros((2, 4)), 0.0, 1.0)
    with pytest.raises(ValueError, match="extent"):
        keys.compute_keys(np.zeros((2, 2)), 0.0, 0.0)
    with pytest.raises(ValueError, match="key 0"):
        keys.key_level(np.zeros(1, dtype=np.uint64), 2)


def test_empty_input():
    assert keys.compute_keys(np.empty((0, 2)), 0.0, 1.0).shape == (0,)
