"""The communicator: a serial null object and an mpi4py implementation behind one
small interface (DESIGN.md section 4; issue 12).

Physics code never sees a communicator; the domain decomposition
(``core/domain.py``), the halo exchange, the I/O and the drivers' global
reductions do.  One process runs with :class:`SerialComm`, which imports
nothing and whose every method is the identity: a serial run pays nothing.
:func:`world` returns an :class:`MPIComm` only when the process was started by
an MPI launcher with more than one rank (mpi4py is imported only then), so
``flecsph run`` works without ``mpiexec``.

The interface is the handful of collectives the decomposition needs:
``allreduce`` (sum/min/max of a scalar or an array, the same value on every
rank), ``allgather`` (a picklable object per rank), ``alltoallv`` (one numpy
array per destination rank, any dtype and trailing shape; the receiver gets
one array per source rank, in rank order), ``exscan_sum`` (offsets for
writing in rank order), ``bcast``, ``barrier`` and ``abort``.

Sums of floats over ranks are reduced in rank order by gathering the
per-rank values and adding them on every rank in the same order, so the
result is bitwise identical on every rank and independent of MPI's reduction
tree (``allreduce(x, "sum")`` of floats; integer sums use MPI's own).
"""

from __future__ import annotations

import os

import numpy as np

__all__ = ["Comm", "SerialComm", "MPIComm", "world", "launched_with_mpi", "threads_per_rank"]

#: environment variables by which MPI launchers announce the world size
_SIZE_VARIABLES = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS", "PMIX_SIZE")


def launched_with_mpi() -> bool:
    """True when an MPI launcher started this process as one of several ranks."""
    for name in _SIZE_VARIABLES:
        try:
            if int(os.environ.get(name, "1")) > 1:
                return True
        except ValueError:
            pass
    return False


class Comm:
    """The interface (documentation only: both implementations duck-type it)."""

    rank: int = 0
    size: int = 1

    def allreduce(self, value, op: str = "sum"):
        """``op`` in {"sum", "min", "max"} of ``value`` (a number or an array) over the ranks."""
        raise NotImplementedError

    def allgather(self, obj) -> list:
        """Every rank's ``obj``, in rank order, on every rank."""
        raise NotImplementedError

    def gather(self, obj, root: int = 0):
        """Every rank's ``obj``, in rank order, on ``root`` (None elsewhere)."""
        raise NotImplementedError

    def alltoallv(self, arrays: list) -> list:
        """Send ``arrays[r]`` to rank r; return the arrays received, one per source rank."""
        raise NotImplementedError

    def exscan_sum(self, n: int) -> int:
        """The sum of ``n`` over the ranks before this one (0 on rank 0)."""
        raise NotImplementedError

    def bcast(self, obj, root: int = 0):
        raise NotImplementedError

    def barrier(self) -> None:
        raise NotImplementedError

    def abort(self, code: int = 1) -> None:
        raise NotImplementedError


class SerialComm(Comm):
    """One rank: every collective is the identity.  Imports nothing."""

    rank = 0
    size = 1

    def allreduce(self, value, op="sum"):
        if op not in ("sum", "min", "max"):
            raise ValueError(f"unknown reduction {op!r}")
        return value

    def allgather(self, obj):
        return [obj]

    def gather(self, obj, root=0):
        return [obj]

    def alltoallv(self, arrays):
        if len(arrays) != 1:
            raise ValueError(f"alltoallv on one rank takes 1 array, not {len(arrays)}")
        return [np.array(arrays[0], copy=True)]

    def exscan_sum(self, n):
        return 0

    def bcast(self, obj, root=0):
        return obj

    def barrier(self):
        return None

    def abort(self, code=1):
        raise SystemExit(code)

    def __repr__(self):
        return "SerialComm()"


class MPIComm(Comm):
    """mpi4py's ``COMM_WORLD`` (or any intracommunicator) behind the same interface."""

    def __init__(self, comm=None):
        from mpi4py import MPI

        self._MPI = MPI
        self.comm = MPI.COMM_WORLD if comm is None else comm
        self.rank = self.comm.Get_rank()
        self.size = self.comm.Get_size()

    def allreduce(self, value, op="sum"):
        MPI = self._MPI
        ops = {"sum": MPI.SUM, "min": MPI.MIN, "max": MPI.MAX}
        if op not in ops:
            raise ValueError(f"unknown reduction {op!r}")
        arr = np.asarray(value)
        if op == "sum" and arr.dtype.kind in "fc":
            # rank-ordered sum: bitwise equal on every rank, whatever MPI's tree
            parts = self.comm.allgather(arr)
            total = np.array(parts[0], copy=True)
            for p in parts[1:]:
                total = total + p
            return total if arr.ndim else total[()]
        if arr.ndim == 0:
            return self.comm.allreduce(value, op=ops[op])
        out = np.empty_like(np.ascontiguousarray(arr))
        self.comm.Allreduce(np.ascontiguousarray(arr), out, op=ops[op])
        return out

    def allgather(self, obj):
        return self.comm.allgather(obj)

    def gather(self, obj, root=0):
        return self.comm.gather(obj, root=root)

    def alltoallv(self, arrays):
        if len(arrays) != self.size:
            raise ValueError(f"alltoallv takes one array per rank ({self.size}), not {len(arrays)}")
        MPI = self._MPI
        arrays = [np.ascontiguousarray(a) for a in arrays]
        dtype = arrays[0].dtype
        tail = arrays[0].shape[1:]
        for a in arrays:
            if a.dtype != dtype or a.shape[1:] != tail:
                raise ValueError("alltoallv: every array must have one dtype and trailing shape")
        item = dtype.itemsize * int(np.prod(tail, dtype=np.int64))
        send_counts = np.array([a.shape[0] * item for a in arrays], dtype=np.int64)
        recv_counts = np.empty(self.size, dtype=np.int64)
        self.comm.Alltoall(send_counts, recv_counts)
        send = np.concatenate([a.reshape(-1).view(np.uint8) for a in arrays]) if send_counts.sum() \
            else np.empty(0, dtype=np.uint8)
        recv = np.empty(int(recv_counts.sum()), dtype=np.uint8)
        sdispl = np.concatenate([[0], np.cumsum(send_counts)[:-1]])
        rdispl = np.concatenate([[0], np.cumsum(recv_counts)[:-1]])
        self.comm.Alltoallv([send, send_counts, sdispl, MPI.BYTE],
                            [recv, recv_counts, rdispl, MPI.BYTE])
        out = []
        for r in range(self.size):
            chunk = recv[rdispl[r]:rdispl[r] + recv_counts[r]]
            out.append(chunk.view(dtype).reshape((-1,) + tail).copy())
        return out

    def exscan_sum(self, n):
        counts = self.comm.allgather(int(n))
        return int(sum(counts[: self.rank]))

    def bcast(self, obj, root=0):
        return self.comm.bcast(obj, root=root)

    def barrier(self):
        self.comm.Barrier()

    def abort(self, code=1):
        self.comm.Abort(code)

    def ranks_on_node(self) -> int:
        """How many ranks share this rank's node (shared-memory split)."""
        node = self.comm.Split_type(self._MPI.COMM_TYPE_SHARED)
        try:
            return node.Get_size()
        finally:
            node.Free()

    def __repr__(self):
        return f"MPIComm(rank={self.rank}, size={self.size})"


_world = None


def world() -> Comm:
    """The run's communicator: MPI's world when launched as several ranks, else serial."""
    global _world
    if _world is None:
        _world = MPIComm() if launched_with_mpi() else SerialComm()
        if isinstance(_world, MPIComm) and _world.size == 1:
            _world = SerialComm()
    return _world


def threads_per_rank(comm: Comm, requested: int | None = None) -> int:
    """numba threads for this rank: the node's cores shared among its ranks.

    ``requested`` (an option or ``--threads``) wins.  Otherwise each of the k
    ranks on a node gets ``cores // k`` threads (at least one), so ranks on one
    node never oversubscribe its cores.
    """
    if requested is not None:
        return max(1, int(requested))
    total = os.cpu_count() or 1
    try:
        allowed = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        allowed = total
    if allowed < total:  # the launcher bound this rank to its own cores: use them
        return max(1, allowed)
    per_node = comm.ranks_on_node() if hasattr(comm, "ranks_on_node") else 1
    return max(1, total // max(1, per_node))
