"""Helpers shared by the snapshot and checkpoint writers: atomic replacement of
a file, the errors a user sees for a bad data file (:class:`DataFileError`)
and for a failed write (:class:`OutputError`), attribute conversion, escaping
of names read from files, and placing arrays read from disk into a
:class:`~flecsph.core.particles.Particles`.

Atomic replacement: the file is written under a temporary name in the same
directory (so the rename never crosses a file system), closed, ``fsync``-ed,
then ``os.replace``-d onto its final name, and the directory is ``fsync``-ed so
the rename itself survives a power loss.  POSIX ``rename(2)`` is atomic: a
reader (or a crash) sees either the old file or the complete new one, never a
mixture.  A process killed before the rename leaves only a hidden
``.<name>.tmp-<pid>-<random>`` file behind, which no reader opens and the next
writer of the same output removes.

Disk full, read-only or forbidden (ENOSPC, EROFS, EACCES, EDQUOT, ...)
-----------------------------------------------------------------------
HDF5 does not survive a failed write: after ENOSPC, h5py's ``File.close()``
segfaults (reproduced with h5py 3.16 / HDF5 2.0 on a 2 MB tmpfs, 4 of 4 runs:
HDF5's sieve buffer holds the small datasets' raw data and flushes it when a
dataset is closed; that write fails, ``H5Idec_ref`` fails and leaves the
dataset's id half closed -- "Can't decrement id ref count" in
``ObjectID.__dealloc__`` -- and ``File.close()``, which closes every id still
open in the file, then dereferences it).  So HDF5 never writes to disk here:
:func:`write_hdf5_atomic` builds the file in memory (HDF5's ``core`` driver
without backing store, where no write can fail for lack of space), takes its
image and writes the bytes with ``os.write`` to the temporary file.  Any
``OSError`` of that write, of the ``fsync`` or of the rename is an ordinary
Python exception: the temporary file is removed, the final file (and every
earlier snapshot) is untouched, and the caller gets :class:`OutputError`
naming the file and the errno.  Files larger than :data:`IMAGE_MAX_BYTES`
(where a second copy in memory costs too much) are written by HDF5 directly,
after checking with ``os.statvfs`` that the disk has room for them.
"""

from __future__ import annotations

import contextlib
import errno as errno_codes
import os
import secrets
from pathlib import Path

import numpy as np

from flecsph.core.errors import FlecsphError

__all__ = ["DataFileError", "OutputError", "atomic_path", "temp_name_pattern", "escape",
           "write_hdf5_atomic", "output_errors"]

TMP_MARK = ".tmp-"

#: files up to this size are built in memory and written with ``os.write`` (crash-free
#: on ENOSPC); larger ones are written by HDF5 after a free-space check
IMAGE_MAX_BYTES = 1 << 30


def escape(text) -> str:
    """``text`` with every non-printable character escaped as Python's ``repr`` does
    (``\\x1b``, ``\\n``, ``\\u202e``): names and strings read from a file go
    through this before they reach a message, so no terminal escape sequence,
    line break or bidi override reaches the terminal."""
    text = str(text)
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in text)


def quoted(name) -> str:
    """``'name'`` escaped, for a dataset, attribute or field name read from a file."""
    return "'" + escape(name).replace("'", "\\'") + "'"


class DataFileError(FlecsphError, ValueError):
    """A snapshot, checkpoint or log file that cannot be read as what it claims
    to be (missing, not HDF5, no such step, damaged values).  The message names
    the file and the problem; it is one line (line breaks and control
    characters are escaped)."""

    def __init__(self, message=""):
        super().__init__(escape(message))


class OutputError(FlecsphError, OSError):
    """A snapshot, index, checkpoint or scalar-log file that could not be written.

    The message is one line naming the file and the errno, e.g.
    ``cannot write out/sod_00012.h5part: [Errno 28] No space left on device``;
    :attr:`errno` is the errno (``errno.ENOSPC``, ``EROFS``, ``EACCES``, ...)
    and :attr:`filename` the file.  When it is raised the partial temporary
    file has been removed and every earlier output file is untouched.
    """

    def __init__(self, filename, errno: int | None, detail: str | None = None, action: str = "write"):
        self.filename = str(filename)
        if detail is None:
            detail = os.strerror(errno) if errno else "unknown error"
        code = f"[Errno {errno}] " if errno else ""
        message = escape(f"cannot {action} {self.filename}: {code}{detail}")
        FlecsphError.__init__(self, message)
        self.errno = errno
        self.strerror = detail
        self.args = (message,)

    def __str__(self):
        return self.args[0]

    @classmethod
    def from_os(cls, filename, exc: OSError, action: str = "write"):
        """The :class:`OutputError` for an ``OSError`` raised while writing ``filename``."""
        if isinstance(exc, OutputError):
            return exc
        code = exc.errno
        detail = os.strerror(code) if code else (exc.strerror or str(exc))
        return cls(filename, code, detail, action)


@contextlib.contextmanager
def output_errors(filename, action: str = "write"):
    """Turn an ``OSError`` raised inside the block into :class:`OutputError` naming ``filename``."""
    try:
        yield
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError.from_os(filename, exc, action) from exc


def temp_name_pattern(final_name: str) -> str:
    """Glob pattern of the temporary files :func:`atomic_path` uses for ``final_name``."""
    return f".{final_name}{TMP_MARK}*"


def _fsync_path(path: Path, directory: bool = False) -> None:
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0)
    try:
        fd = os.open(path, flags)
    except OSError:  # e.g. a platform that cannot open directories
        if directory:
            return
        raise
    try:
        os.fsync(fd)
    except OSError:
        if not directory:  # some file systems refuse fsync on directories
            raise
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(final: Path, fsync: bool = True):
    """Yield a temporary path; on normal exit move it atomically onto ``final``.

    The caller must have closed the file before the block ends.  On an
    exception the temporary file is removed and ``final`` is untouched.
    """
    final = Path(final)
    tmp = final.with_name(f".{final.name}{TMP_MARK}{os.getpid()}-{secrets.token_hex(4)}")
    try:
        yield tmp
        if fsync:
            _fsync_path(tmp)
        os.replace(tmp, final)
        if fsync:
            _fsync_path(final.parent, directory=True)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def remove_stale_temps(directory: Path, final_name_glob: str) -> list[Path]:
    """Remove temporary files left by a writer that was killed before its rename."""
    removed = []
    for tmp in Path(directory).glob(temp_name_pattern(final_name_glob)):
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
            removed.append(tmp)
    return removed


def _write_all(fd: int, data) -> None:
    view = memoryview(data)
    while view:
        written = os.write(fd, view[: 1 << 24])
        view = view[written:]


def check_free_space(directory: Path, needed: int, final: Path) -> None:
    """Raise :class:`OutputError` (ENOSPC) if ``directory``'s file system has less
    than ``needed`` bytes free for an unprivileged writer."""
    try:
        st = os.statvfs(directory)
    except OSError:
        return  # no statvfs here: the write itself will tell
    free = st.f_bavail * st.f_frsize
    if st.f_blocks and free < needed:
        raise OutputError(final, errno_codes.ENOSPC,
                          f"{os.strerror(errno_codes.ENOSPC)} (needs about {needed} bytes, "
                          f"{free} free on {directory})")


def write_hdf5_atomic(final, build, *, fsync: bool = True, estimate: int = 0) -> Path:
    """Write the HDF5 file ``final`` atomically; ``build(f)`` fills the open ``h5py.File``.

    ``estimate`` is the expected size in bytes (the data's ``nbytes``; metadata
    is added).  Files up to :data:`IMAGE_MAX_BYTES` are built in memory and
    written with ``os.write`` so that a full disk, a read-only file system or a
    missing permission is a clean :class:`OutputError` (see the module
    docstring for why HDF5 must not meet the write error itself).  The
    temporary file is removed on any failure and ``final`` is untouched.
    """
    import h5py

    final = Path(final)
    needed = int(estimate * 1.02) + 65536
    directory = final.parent
    with output_errors(final):
        check_free_space(directory, needed, final)
        if needed > IMAGE_MAX_BYTES:
            with atomic_path(final, fsync=fsync) as tmp:
                with h5py.File(tmp, "w") as f:
                    build(f)
            return final
        # the whole file in memory: HDF5 writes nothing to disk
        f = h5py.File(f"{final.name}-{secrets.token_hex(4)}", "w", driver="core", backing_store=False)
        try:
            build(f)
            f.flush()
            image = f.id.get_file_image()
        finally:
            f.close()
        with atomic_path(final, fsync=False) as tmp:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o644)
            try:
                _write_all(fd, image)
                if fsync:
                    os.fsync(fd)
            finally:
                os.close(fd)
            del image
        if fsync:
            _fsync_path(directory, directory=True)
    return final


# ----------------------------------------------------------------------------
# attributes

_ATTR_SCALAR_TYPES = (bool, int, float, str, np.generic)


def check_attr_value(where: str, key: str, value):
    """Return ``value`` in a form h5py stores exactly, or raise ``TypeError``.

    Accepted: ``str``, ``bool``, ``int`` (int64 range), ``float``, numpy
    scalars and numeric/boolean numpy arrays.  Anything else (``None``, dicts,
    objects) fails here, when the writer is configured, not at the first write.
    """
    if not isinstance(key, str) or not key or "/" in key:
        raise TypeError(f"{where}: attribute name {key!r} must be a non-empty string without '/'")
    if isinstance(value, bool):
        return np.bool_(value)
    if isinstance(value, int):
        if not -(2**63) <= value < 2**63:
            raise TypeError(f"{where}: attribute {key!r} = {value} does not fit in int64")
        return np.int64(value)
    if isinstance(value, float):
        return np.float64(value)
    if isinstance(value, (str, np.generic)):
        return value
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return value
    raise TypeError(
        f"{where}: attribute {key!r} has type {type(value).__name__}; "
        "use str, bool, int, float or a numeric numpy array"
    )


def plain_attr(value):
    """An attribute as read by h5py, turned into a plain Python value.

    Variable- and fixed-length strings become ``str``; one-element arrays (as
    FleCSPH writes ``dimension``, ``time``, ...) and numpy scalars become Python
    scalars; other arrays stay arrays.
    """
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    if isinstance(value, np.ndarray):
        if value.size == 1:
            return plain_attr(value.reshape(-1)[0])
        if value.dtype.kind in "SO":
            return [plain_attr(v) for v in value.reshape(-1)]
        return value
    if isinstance(value, np.generic):
        return plain_attr(value.item())
    return value


# ----------------------------------------------------------------------------
# particles


def put_field(particles, name: str, data: np.ndarray, source: str) -> None:
    """Store ``data`` as field ``name`` of ``particles``, exactly.

    Basic fields keep their dtype (float64; id int64).  Extra fields of dtype
    float64 are allocated with :meth:`Particles.require`; extra fields of other
    dtypes (FleCSPH's int32 ``type``) are stored as read, so nothing is rounded.
    """
    data = np.asarray(data)
    fields = particles.fields
    vector = data.ndim == 2
    expected = (particles.n, particles.dim) if vector else (particles.n,)
    if data.shape != expected:
        raise DataFileError(f"{source}: field {name!r} has shape {data.shape}, expected {expected}")
    if name in fields:
        if fields[name].shape != expected:
            raise DataFileError(
                f"{source}: field {name!r} has shape {data.shape}, expected {fields[name].shape}"
            )
        setattr(particles, name, data)
    elif data.dtype == np.float64:
        particles.require(name, vector=vector)
        setattr(particles, name, data)
    else:
        fields[name] = np.ascontiguousarray(data)


def check_finite_positions(particles, source: str) -> None:
    """Raise :class:`DataFileError` naming the particle ids whose positions are NaN or inf."""
    bad = ~np.isfinite(particles.x).all(axis=1)
    if bad.any():
        ids = particles.id[bad]
        shown = ", ".join(str(int(i)) for i in ids[:5])
        more = f" and {ids.size - 5} more" if ids.size > 5 else ""
        raise DataFileError(
            f"{source}: non-finite position (NaN or inf) for particle id {shown}{more}"
        )
