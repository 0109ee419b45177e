"""Domain decomposition over ranks: space-filling-curve splitters, migration, halos.

Issue 12, first layer (the drivers do not call it yet).  As in FleCSPH
(Loiseau et al. 2020, sec. 3.2), each rank owns a contiguous range of the
space-filling curve, so its particles are compact in space and its tree is the
subtree of the global one over that range.

- :func:`find_splitters` finds the size-1 keys that cut the curve into ranges
  of equal *work* (a weight per particle: 1, or the neighbour and interaction
  counts of the last step), by a bisection over the 64-bit key space that
  needs one ``allreduce`` of size-1 numbers per bit: exact (the best cut
  between distinct keys; particles with one key stay together) and
  independent of how the particles are spread over the ranks beforehand.
  It is a pure function of a "global weight below these keys" callable, so it
  is tested in one process for any number of ranks.
- :func:`migrate` sends every particle to its owner with all the fields it
  is given (the field registry of issue 11 will say which), ordered by source
  rank and, within one, as they were.
- :class:`HaloPlan` says which owned particles each other rank needs: those
  within the kernel support of any of that rank's particles.  Each rank
  summarises its particles by a few boxes along its curve range (the bounding
  box and largest h of each chunk of consecutive particles) and sends the
  summaries to all; a particle j goes to rank r when its distance to one of
  r's boxes is below max(h_j, h_max of that box): SPH pairs interact within
  max(h_i, h_j) (support radius convention, DESIGN.md section 8).  Distances
  use the minimum image on periodic axes, as the loops do.  One plan serves
  every field (positions and velocities before the density, rho, P, c,
  Omega before the forces); :meth:`HaloPlan.covers` says when an h has grown
  past the radius it was built for, and the caller builds a new one instead
  of computing a wrong answer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flecsph.core.comm import Comm, SerialComm

__all__ = ["find_splitters", "owners", "decompose", "migrate", "global_box", "chunk_boxes",
           "near_boxes", "needed_mask", "HaloPlan", "imbalance"]


# -- splitters -----------------------------------------------------------------

def local_weight_below(sorted_keys: np.ndarray, cumulative: np.ndarray, candidates: np.ndarray):
    """Weight of this rank's particles with key < each candidate.

    ``cumulative`` is ``[0, w0, w0+w1, ...]`` over ``sorted_keys``.
    """
    return cumulative[np.searchsorted(sorted_keys, candidates, side="left")]


def find_splitters(weight_below, total: float, size: int, key_end: int) -> np.ndarray:
    """The ``size - 1`` keys that cut [0, key_end) into ranges of equal weight.

    ``weight_below(keys)`` returns the global weight of the particles whose key
    is below each of ``keys`` (the same on every rank).  Splitter r is the
    smallest key s with ``weight_below(s) >= total * r / size``; rank r then
    owns the keys in ``[s_{r-1}, s_r)``.  A bisection over the integers: at
    most 64 calls, each for all splitters at once.
    """
    if size <= 1:
        return np.zeros(0, dtype=np.uint64)
    targets = total * np.arange(1, size, dtype=np.float64) / size
    lo = np.zeros(size - 1, dtype=np.uint64)  # weight_below(lo) < target (or lo == 0)
    hi = np.full(size - 1, np.uint64(key_end), dtype=np.uint64)  # weight_below(hi) >= target
    while True:
        open_ = hi - lo > 1
        if not open_.any():
            break
        mid = lo + (hi - lo) // np.uint64(2)
        w = np.asarray(weight_below(mid), dtype=np.float64)
        below = w < targets
        lo = np.where(open_ & below, mid, lo)
        hi = np.where(open_ & ~below, mid, hi)
    # the smallest key reaching the target; with lo == 0 it may be 0 itself
    w0 = np.asarray(weight_below(lo), dtype=np.float64)
    return np.where(w0 >= targets, lo, hi).astype(np.uint64)


def owners(keys: np.ndarray, splitters: np.ndarray) -> np.ndarray:
    """The rank that owns each key."""
    return np.searchsorted(splitters, keys, side="right").astype(np.int64)


def decompose(keys: np.ndarray, weights: np.ndarray | None, comm: Comm, key_end: int) -> np.ndarray:
    """Splitters balancing ``weights`` (1 per particle when None) over ``comm``'s ranks."""
    keys = np.asarray(keys, dtype=np.uint64)
    w = np.ones(keys.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    cumulative = np.concatenate([[0.0], np.cumsum(w[order])])
    total = comm.allreduce(float(cumulative[-1]), "sum")

    def weight_below(candidates):
        return comm.allreduce(local_weight_below(sorted_keys, cumulative, candidates), "sum")

    return find_splitters(weight_below, total, comm.size, key_end)


def imbalance(work: float, comm: Comm) -> float:
    """max / mean of a per-rank work figure (1 is perfect balance)."""
    total = comm.allreduce(float(work), "sum")
    largest = comm.allreduce(float(work), "max")
    mean = total / comm.size
    return largest / mean if mean > 0 else 1.0


# -- migration -----------------------------------------------------------------

def migrate(fields: dict, owner: np.ndarray, comm: Comm) -> dict:
    """Send each particle, with every array of ``fields``, to its ``owner`` rank."""
    owner = np.asarray(owner, dtype=np.int64)
    if comm.size == 1:
        return {k: np.asarray(v) for k, v in fields.items()}
    order = np.argsort(owner, kind="stable")
    bounds = np.searchsorted(owner[order], np.arange(comm.size + 1))
    out = {}
    for name, arr in fields.items():
        arr = np.asarray(arr)
        sorted_arr = arr[order]
        parts = [sorted_arr[bounds[r]:bounds[r + 1]] for r in range(comm.size)]
        out[name] = np.concatenate(comm.alltoallv(parts))
    return out


def global_box(x: np.ndarray, comm: Comm) -> tuple[np.ndarray, np.ndarray]:
    """The bounding box of every rank's positions (the same on all ranks)."""
    dim = x.shape[1]
    lo = x.min(axis=0) if x.shape[0] else np.full(dim, np.inf)
    hi = x.max(axis=0) if x.shape[0] else np.full(dim, -np.inf)
    return comm.allreduce(lo, "min"), comm.allreduce(hi, "max")


# -- halos ---------------------------------------------------------------------

def chunk_boxes(x: np.ndarray, h: np.ndarray, chunks: int = 32) -> np.ndarray:
    """A rank's summary: rows ``(lo_0..lo_D-1, hi_0..hi_D-1, h_max)`` of up to
    ``chunks`` runs of consecutive particles (along the curve: compact boxes)."""
    n, dim = x.shape
    if n == 0:
        return np.zeros((0, 2 * dim + 1))
    edges = np.linspace(0, n, min(chunks, n) + 1).astype(np.int64)
    rows = []
    for a, b in zip(edges[:-1], edges[1:]):
        if b > a:
            rows.append(np.concatenate([x[a:b].min(axis=0), x[a:b].max(axis=0), [h[a:b].max()]]))
    return np.array(rows)


def _axis_gap(x, lo, hi, length):
    """Distance from coordinates x to the interval [lo, hi], minimum image if length."""
    gap = np.maximum(np.maximum(lo - x, x - hi), 0.0)
    if length is not None:
        for shift in (-length, length):
            xs = x + shift
            gap = np.minimum(gap, np.maximum(np.maximum(lo - xs, xs - hi), 0.0))
    return gap


def near_boxes(x: np.ndarray, h: np.ndarray, boxes: np.ndarray, periodic_lengths=None) -> np.ndarray:
    """Indices of the particles within max(h_j, h_max) of any of ``boxes``."""
    n, dim = x.shape
    if n == 0 or boxes.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    lengths = periodic_lengths if periodic_lengths is not None else [None] * dim
    need = np.zeros(n, dtype=bool)
    for row in boxes:
        lo, hi, hmax = row[:dim], row[dim:2 * dim], row[2 * dim]
        d2 = np.zeros(n)
        for d in range(dim):
            d2 += _axis_gap(x[:, d], lo[d], hi[d], lengths[d]) ** 2
        reach = np.maximum(h, hmax)
        need |= d2 < reach * reach
    return np.flatnonzero(need)


def needed_mask(own_x, own_h, cand_x, cand_h, *, box=None, periodic=None) -> np.ndarray:
    """Which candidates have an owned particle within max(h_i, h_j): the exact halo.

    One neighbour search over owned particles and candidates together
    (``core/traversal.py``, minimum image on periodic axes).
    """
    from flecsph.core.traversal import neighbour_lists

    n_own, n_cand = own_x.shape[0], cand_x.shape[0]
    if n_cand == 0 or n_own == 0:
        return np.zeros(n_cand, dtype=bool)
    pos = np.concatenate([own_x, cand_x])
    h = np.concatenate([own_h, cand_h])
    options = {}
    if periodic is not None and any(periodic):
        options = {"box": box, "periodic": tuple(periodic)}
    offsets, indices = neighbour_lists(pos, h, **options)
    # rows of the candidates: does any hold an owned particle?  (every row holds
    # at least the particle itself, so no segment is empty)
    owned_hits = (indices < n_own).astype(np.int64)
    start = offsets[n_own:-1]
    return np.add.reduceat(owned_hits, start) > 0 if start.size else np.zeros(0, dtype=bool)


@dataclass
class HaloPlan:
    """Which owned particles go to which rank, for every field exchanged with halos."""

    send: list  # per destination rank: indices into the owned arrays
    received: int  # halo particles this rank receives
    h_built: np.ndarray  # the owned h the plan was built for
    comm: Comm
    bytes_sent: int = 0  # by this rank through this plan, its building included

    @classmethod
    def build(cls, x, h, comm: Comm, *, chunks: int = 32, box=None, periodic=None,
              exact: bool = True) -> "HaloPlan":
        """The plan for this rank's owned ``x``, ``h`` (in curve order for tight boxes).

        The boxes give a superset (measured 1.1-14x the exact halo on 1500 random
        particles over 4 ranks in 3D); with ``exact`` the candidates' positions
        and h go to the receiver, which keeps those it needs (one neighbour search)
        and says so, so the plan sends exactly the halo.  ``box = (lo, hi)`` and
        ``periodic`` (one bool per axis) as for the tree.
        """
        x = np.asarray(x, dtype=np.float64)
        h = np.asarray(h, dtype=np.float64)
        dim = x.shape[1]
        lengths = [None] * dim
        if periodic is not None and any(periodic):
            lo, hi = (np.asarray(b, dtype=np.float64) for b in box)
            lengths = [float(hi[d] - lo[d]) if periodic[d] else None for d in range(dim)]
        summaries = comm.allgather(chunk_boxes(x, h, chunks))
        send = []
        for r in range(comm.size):
            if r == comm.rank:
                send.append(np.zeros(0, dtype=np.int64))
            else:
                send.append(near_boxes(x, h, summaries[r], lengths))
        built_bytes = 0
        if exact and comm.size > 1:
            built_bytes = sum(x[s].nbytes + h[s].nbytes + s.size for s in send)
            got_x = comm.alltoallv([x[s] for s in send])
            got_h = comm.alltoallv([h[s] for s in send])
            sizes = [len(g) for g in got_h]
            mask = needed_mask(x, h, np.concatenate(got_x).reshape(-1, dim), np.concatenate(got_h),
                               box=box, periodic=periodic)
            replies = np.split(mask, np.cumsum(sizes)[:-1])
            keep = comm.alltoallv(replies)
            send = [s[k.astype(bool)] for s, k in zip(send, keep)]
        counts = comm.alltoallv([np.array([len(s)], dtype=np.int64) for s in send])
        return cls(send=send, received=int(sum(int(c[0]) for c in counts)), h_built=h.copy(), comm=comm,
                   bytes_sent=built_bytes)

    @property
    def sent(self) -> int:
        return int(sum(len(s) for s in self.send))

    def exchange(self, field: np.ndarray) -> np.ndarray:
        """The halo copies of ``field`` (owned rows, any trailing shape), by source rank."""
        field = np.asarray(field)
        outgoing = [field[idx] for idx in self.send]
        self.bytes_sent += sum(a.nbytes for a in outgoing)
        parts = self.comm.alltoallv(outgoing)
        if not parts:
            return field[:0].copy()
        return np.concatenate(parts)

    def covers(self, h: np.ndarray) -> bool:
        """True on every rank when no rank's h has grown past what the plan was built for."""
        ok = bool(np.all(np.asarray(h) <= self.h_built)) if len(self.h_built) else True
        return bool(self.comm.allreduce(0 if ok else 1, "max") == 0)


def serial_plan(n: int, dim: int) -> HaloPlan:
    """The one-rank plan: no halos."""
    return HaloPlan(send=[np.zeros(0, dtype=np.int64)], received=0, h_built=np.zeros(n), comm=SerialComm())
