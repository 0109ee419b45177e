"""Domain decomposition (core/domain.py) as pure functions, for any number of ranks
in one process (the mpiexec runs of the same code are in tests/mpi/)."""

from __future__ import annotations

import numpy as np
import pytest

from flecsph.core import domain
from flecsph.core.comm import SerialComm
from flecsph.core.keys import compute_keys

KEY_END = 2**64 - 1


def _simulated_splitters(parts, size):
    """find_splitters over ranks simulated as (keys, weights) parts."""
    prepared = []
    for keys, w in parts:
        order = np.argsort(keys, kind="stable")
        prepared.append((keys[order], np.concatenate([[0.0], np.cumsum(w[order])])))
    total = sum(c[-1] for _, c in prepared)

    def weight_below(candidates):
        return sum(domain.local_weight_below(k, c, candidates) for k, c in prepared)

    return domain.find_splitters(weight_below, total, size, KEY_END)


@pytest.mark.parametrize("size", [1, 2, 3, 4, 7, 16])
def test_splitters_balance_the_weight_and_ignore_where_particles_start(size):
    rng = np.random.default_rng(size)
    x = rng.random((5000, 3)) ** 2  # clustered towards the origin
    keys = compute_keys(x, 0.0, 1.0)
    w = rng.uniform(0.5, 2.0, keys.shape[0])  # work per particle
    parts = [(keys[i::size], w[i::size]) for i in range(size)]
    split = _simulated_splitters(parts, size)
    assert split.shape == (size - 1,)
    assert np.all(np.diff(split.astype(np.float64)) >= 0)
    owner = domain.owners(keys, split)
    per_rank = np.bincount(owner, weights=w, minlength=size)
    # each rank within one particle's weight of the ideal share
    assert np.max(np.abs(per_rank - w.sum() / size)) <= w.max() + 1e-9
    # the same cut however the particles were spread over the ranks before
    shuffled = rng.permutation(keys.shape[0])
    parts2 = [(keys[shuffled][i::size], w[shuffled][i::size]) for i in range(size)]
    np.testing.assert_array_equal(_simulated_splitters(parts2, size), split)


def test_particles_with_one_key_stay_on_one_rank():
    keys = np.array([5, 5, 5, 5, 9, 9, 9, 9], dtype=np.uint64)
    split = _simulated_splitters([(keys, np.ones(8))], 3)
    owner = domain.owners(keys, split)
    for k in (5, 9):
        assert len(set(owner[keys == k])) == 1


def _brute_needs(xa, ha, xb, hb, lengths):
    """Indices j of b within max(h_i, h_j) of some i of a (minimum image)."""
    d = xa[:, None, :] - xb[None, :, :]
    for ax, length in enumerate(lengths):
        if length is not None:
            d[..., ax] -= length * np.round(d[..., ax] / length)
    r = np.sqrt((d ** 2).sum(axis=-1))
    reach = np.maximum(ha[:, None], hb[None, :])
    return np.flatnonzero((r < reach).any(axis=0))


@pytest.mark.parametrize("dim,periodic", [(1, False), (2, False), (2, True), (3, False), (3, True)])
@pytest.mark.parametrize("size", [2, 4])
def test_halo_holds_every_neighbour_of_every_rank(dim, periodic, size):
    rng = np.random.default_rng(10 * dim + size)
    n = 1500
    x = rng.random((n, dim))
    # h varies smoothly in space, as SPH's does (2x across the box), with 10% noise
    h = 0.04 * (1.0 + x[:, 0]) * rng.uniform(0.9, 1.1, n) * (2.0 if dim == 1 else 1.0)
    keys = compute_keys(x, 0.0, 1.0)
    split = _simulated_splitters([(keys, np.ones(n))], size)
    owner = domain.owners(keys, split)
    lengths = [1.0 if periodic else None] * dim
    ranks = []
    for r in range(size):
        idx = np.flatnonzero(owner == r)
        idx = idx[np.argsort(keys[idx], kind="stable")]
        ranks.append((x[idx], h[idx]))
    summaries = [domain.chunk_boxes(xr, hr, 32) for xr, hr in ranks]
    sent = 0
    for a in range(size):
        for b in range(size):
            if a == b:
                continue
            xb, hb = ranks[b]
            send = domain.near_boxes(xb, hb, summaries[a], lengths)
            need = _brute_needs(ranks[a][0], ranks[a][1], xb, hb, lengths)
            missing = np.setdiff1d(need, send)
            assert missing.size == 0, f"rank {b} -> {a}: {missing.size} neighbours missing"
            # the receiver's refinement keeps exactly the neighbours
            box = (np.zeros(dim), np.ones(dim)) if periodic else None
            keep = domain.needed_mask(ranks[a][0], ranks[a][1], xb[send], hb[send],
                                      box=box, periodic=[periodic] * dim)
            np.testing.assert_array_equal(send[keep], need)
            sent += need.size
    assert sent > 0


def test_serial_comm_is_the_identity_and_migrate_keeps_everything():
    comm = SerialComm()
    a = np.arange(6.0).reshape(3, 2)
    assert comm.allreduce(2.5) == 2.5 and comm.allgather("x") == ["x"]
    np.testing.assert_array_equal(comm.alltoallv([a])[0], a)
    fields = {"x": a, "id": np.array([3, 1, 2])}
    out = domain.migrate(fields, np.zeros(3, dtype=np.int64), comm)
    np.testing.assert_array_equal(out["x"], a)
    plan = domain.HaloPlan.build(a, np.ones(3), comm)
    assert plan.received == 0 and plan.sent == 0 and plan.exchange(a).shape == (0, 2)
    assert plan.covers(np.ones(3)) and not plan.covers(np.full(3, 1.5))


def test_threads_per_rank_never_oversubscribes(monkeypatch):
    import os

    from flecsph.core.comm import threads_per_rank

    class Node:
        def ranks_on_node(self):
            return 4

    monkeypatch.setattr(os, "cpu_count", lambda: 8)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(8)))
    assert threads_per_rank(Node()) == 2
    assert threads_per_rank(SerialComm()) == 8
    assert threads_per_rank(Node(), requested=3) == 3
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0})  # bound by the launcher
    assert threads_per_rank(Node()) == 1
