"""Run under mpiexec by tests/mpi/test_domain_mpi.py: decompose, migrate, halo, check.

Every rank draws the same global particle set (seeded), starts with a slice of
it that ignores space, and after decomposition checks its owned particles and
halo against a brute-force neighbour search of the whole set.  Rank 0 writes
the findings as JSON to argv[1].
"""

import json
import sys

import numpy as np

from flecsph.core import domain
from flecsph.core.comm import MPIComm, world
from flecsph.core.keys import compute_keys


def case(comm, dim, periodic, n=2000, seed=1):
    rng = np.random.default_rng(seed)
    x_all = rng.random((n, dim)) ** 1.5  # clustered: equal volumes are not equal counts
    h_all = 0.05 * (1.0 + x_all[:, 0]) * rng.uniform(0.9, 1.1, n)
    if dim == 1:
        h_all *= 0.2
    ids_all = np.arange(n, dtype=np.int64)
    mine = slice(comm.rank, n, comm.size)
    x, h, ids = x_all[mine], h_all[mine], ids_all[mine]
    keys = compute_keys(x, 0.0, 1.0)
    split = domain.decompose(keys, None, comm, 2**64 - 1)
    out = domain.migrate({"x": x, "h": h, "id": ids, "key": keys}, domain.owners(keys, split), comm)
    order = np.argsort(out["key"], kind="stable")
    x, h, ids = out["x"][order], out["h"][order], out["id"][order]
    box = (np.zeros(dim), np.ones(dim))
    plan = domain.HaloPlan.build(x, h, comm, box=box, periodic=[periodic] * dim)
    halo_ids = plan.exchange(ids)
    halo_x = plan.exchange(x)
    # brute force over the whole set
    d = x[:, None, :] - x_all[None, :, :]
    if periodic:
        d -= np.round(d)
    r = np.sqrt((d ** 2).sum(axis=-1))
    near = (r < np.maximum(h[:, None], h_all[None, :])).any(axis=0)
    need = set(ids_all[near].tolist()) - set(ids.tolist())
    owned_all = np.concatenate(comm.allgather(ids))
    total = comm.allreduce(float(np.sum(h * np.sin(x[:, 0]))), "sum")
    totals = comm.allgather(total)
    return {
        "dim": dim, "periodic": periodic, "rank": comm.rank,
        "owned": int(len(ids)),
        "ids_once": bool(np.array_equal(np.sort(owned_all), ids_all)),
        "halo_exact": bool(set(halo_ids.tolist()) == need),
        "halo_x_right": bool(np.array_equal(halo_x, x_all[halo_ids])),
        "halo": int(len(halo_ids)), "received": plan.received,
        "sum_same_everywhere": len({float(t).hex() for t in totals}) == 1,
        "covers_same_h": plan.covers(h), "covers_grown_h": plan.covers(h * (1.5 if comm.rank == 0 else 1.0)),
    }


def main():
    comm = world()
    assert isinstance(comm, MPIComm), "run me under mpiexec -n >= 2"
    results = []
    for dim, periodic in ((1, False), (2, True), (3, False), (3, True)):
        results.append(case(comm, dim, periodic))
    gathered = comm.allgather(results)
    if comm.rank == 0:
        with open(sys.argv[1], "w") as f:
            json.dump({"size": comm.size, "ranks": gathered}, f)


if __name__ == "__main__":
    main()
