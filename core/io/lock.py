"""One run per output prefix: :class:`OutputLock`.

Two runs writing one prefix corrupt each other (the index alternates steps of
both, ``config.par`` and the checkpoint disagree, the second deletes the first's
snapshots).  A run therefore holds ``<prefix>.lock`` (beside the index
``<prefix>.h5part``) for as long as it writes::

    with OutputLock("out/sod.h5part"):
        ...  # write snapshots, checkpoints, the scalar log

The lock is ``fcntl.flock(LOCK_EX | LOCK_NB)`` on that file: the kernel
releases it when its holder's file descriptor closes, so a holder killed by
SIGKILL (or a crash of its machine, for a local file system) frees it without
any clean-up, and no stale lock ever has to be broken by hand.  The file holds
one line of JSON with the holder's pid, host and start time, which the refusal
quotes::

    output prefix 'out/sod' is in use by pid 1234 on host h (since 2026-12-17 18:30:02):
    wait for it, or choose another output.prefix

(one line).  ``release`` removes the file while still holding the lock; an
``acquire`` that finds, after locking, that the path no longer names the file
it locked (a holder removed it in between) starts again, so two processes can
never both believe they hold the prefix.  ``flock`` on NFS is emulated with
POSIX byte-range locks by Linux (since 2.6.12), which NFS forwards to the
server, so runs on different machines sharing a folder exclude each other too.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from pathlib import Path

from flecsph.core.errors import FlecsphError
from flecsph.core.io._files import OutputError, escape

__all__ = ["OutputLock", "OutputBusyError", "lock_path"]


class OutputBusyError(FlecsphError):
    """The output prefix is held by another live run.

    Attributes ``pid``, ``host``, ``since`` (text) of the holder, and ``prefix``.
    """

    def __init__(self, prefix, pid=None, host=None, since=None):
        self.prefix, self.pid, self.host, self.since = str(prefix), pid, host, since
        who = f"pid {pid}" if pid is not None else "another process"
        where = f" on host {host}" if host else ""
        when = f" (since {since})" if since else ""
        super().__init__(escape(f"output prefix '{self.prefix}' is in use by {who}{where}{when}: "
                                "wait for it, or choose another output.prefix"))


def _prefix_of(path) -> Path:
    path = Path(path)
    return path.with_suffix("") if path.suffix == ".h5part" else path


def lock_path(index_path) -> Path:
    """``<prefix>.lock`` for ``<prefix>.h5part`` (or for the prefix itself)."""
    prefix = _prefix_of(index_path)
    return prefix.with_name(prefix.name + ".lock")


def _read_holder(fd: int) -> dict:
    """The holder's record; it writes it right after locking, so wait a moment for it."""
    deadline = time.monotonic() + 0.5
    while True:
        try:
            raw = os.pread(fd, 4096, 0)
            info = json.loads(raw.decode("utf-8", errors="replace"))
            if isinstance(info, dict):
                return info
        except (OSError, ValueError):
            pass
        if time.monotonic() > deadline:
            return {}
        time.sleep(0.01)


class OutputLock:
    """Exclusive hold of an output prefix (see the module docstring).

    ``OutputLock(index_path)``: ``index_path`` is ``<prefix>.h5part`` (or the
    prefix); the lock file is ``<prefix>.lock`` beside it.  Use ``with
    OutputLock(path): ...`` or :meth:`acquire` / :meth:`release`.  A second
    :meth:`acquire` of the same prefix while it is held -- by another process,
    or by another ``OutputLock`` in this one -- raises
    :class:`OutputBusyError` naming the holder's pid, host and start time.
    A lock file that cannot be created (read-only folder, no permission)
    raises :class:`~flecsph.core.io._files.OutputError`.  Keep the object for
    as long as the run writes: :meth:`release` (or the end of the ``with``
    block, or the object's deletion) frees the prefix; the process's exit,
    however it ends, frees it too.
    """

    def __init__(self, index_path):
        self.prefix = _prefix_of(index_path)
        self.path = lock_path(index_path)
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> "OutputLock":
        if self._fd is not None:
            raise OutputBusyError(self.prefix, os.getpid(), socket.gethostname())
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError.from_os(self.path, exc, "create") from exc
        for _ in range(100):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
            except OSError as exc:
                raise OutputError.from_os(self.path, exc, "create") from exc
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _read_holder(fd)
                os.close(fd)
                raise OutputBusyError(self.prefix, holder.get("pid"), holder.get("host"),
                                      holder.get("since")) from None
            except OSError as exc:
                os.close(fd)
                raise OutputError.from_os(self.path, exc, "lock") from exc
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # released and removed by its holder between our open and flock
                os.close(fd)
                continue
            record = {"pid": os.getpid(), "host": socket.gethostname(),
                      "since": time.strftime("%Y-%m-%d %H:%M:%S")}
            try:
                os.ftruncate(fd, 0)
                os.pwrite(fd, (json.dumps(record) + "\n").encode(), 0)
            except OSError as exc:
                os.close(fd)
                raise OutputError.from_os(self.path, exc) from exc
            self._fd = fd
            return self
        raise OutputBusyError(self.prefix)  # pragma: no cover - 100 lost races in a row

    def release(self) -> None:
        """Remove the lock file and free the prefix (a no-op if not held)."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:
            try:
                if os.fstat(fd).st_ino == os.stat(self.path).st_ino:
                    os.unlink(self.path)
            except OSError:
                pass  # the lock is freed by the close below all the same
        finally:
            os.close(fd)

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()

    def __del__(self):  # a forgotten lock is freed with its object, as the kernel would at exit
        try:
            self.release()
        except Exception:
            pass
