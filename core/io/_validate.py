"""Checks the readers apply to every HDF5 object before they use it.

An input file (``initial_data``, ``--restart``) is untrusted: it may be
truncated, bit-flipped, written by another program or made to mislead.  The
readers therefore open it only if it is a regular HDF5 file, look at every
link before following it, and at every dataset's storage, dtype and shape
before reading it; the values read are checked for finiteness and the ids
for uniqueness.  Every problem is a one-line
:class:`~flecsph.core.io._files.DataFileError` naming the file, the step and
the dataset (and the particle id where one is at fault); names read from the
file are escaped (:func:`~flecsph.core.io._files.escape`).

Trust boundaries (``allow_external=False``, the default, i.e.
``input.allow_external = no``): HDF5 external links, external raw storage and
virtual datasets point into other files, so a crafted input could copy any
readable file's bytes into the run's output; they are refused.  The one
exception is the index ``<prefix>.h5part``'s own external links
``Step#n -> <prefix>_NNNNN.h5part`` to step files of the same prefix in the
same folder, which the reader opens itself (and checks like any other file).
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
from pathlib import Path

import numpy as np

from flecsph.core.io._files import DataFileError, escape, quoted

#: particle counts from 2^31 on are refused (int32 indices in the loops, and no run here is that big)
MAX_PARTICLES = 2**31 - 1

_FAULTS = (OSError, KeyError, RuntimeError, ValueError, TypeError, IndexError, AttributeError,
           OverflowError, MemoryError, SystemError, UnicodeError, NotImplementedError, AssertionError)


def h5_reason(exc: BaseException) -> str:
    """A short, one-line reason from an h5py/numpy exception."""
    if isinstance(exc, MemoryError):
        return "not enough memory to read it"
    text = str(exc).strip() or type(exc).__name__
    if isinstance(exc, KeyError) and text.startswith(("'", '"')):
        text = text[1:-1]
    text = " ".join(text.split())
    return text[:200] + ("..." if len(text) > 200 else "")


@contextlib.contextmanager
def guard(where: str, what: str = ""):
    """Turn any exception h5py or numpy raises on a damaged file into a
    :class:`DataFileError` ``"<where>: <what>cannot be read (<reason>)"``."""
    try:
        yield
    except DataFileError:
        raise
    except _FAULTS as exc:
        raise DataFileError(f"{where}: {what + ': ' if what else ''}cannot be read ({h5_reason(exc)})") from None


def open_hdf5(path, kind: str = "file"):
    """Open ``path`` read-only as HDF5, refusing what is no regular HDF5 file
    (a FIFO would block the open forever; ``/dev/zero`` reads without end)."""
    import h5py

    path = Path(path)
    show = escape(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise DataFileError(f"{show}: no such file") from None
    except OSError as exc:
        raise DataFileError(f"{show}: cannot be read ({h5_reason(exc)})") from None
    if stat.S_ISDIR(st.st_mode):
        raise DataFileError(f"{show}: is a directory, not a {kind}")
    if not stat.S_ISREG(st.st_mode):
        raise DataFileError(f"{show}: is not a regular file (a FIFO, socket or device), not a {kind}")
    if st.st_size == 0:
        raise DataFileError(f"{show}: is empty, not an HDF5 file")
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        raise DataFileError(f"{show}: cannot be read ({h5_reason(exc)})") from None
    # the signature is at 0 (or 512, 1024, ... with a user block)
    if head != b"\x89HDF\r\n\x1a\n":
        try:
            ok = h5py.is_hdf5(path)
        except Exception:  # noqa: BLE001 - any failure means: not HDF5
            ok = False
        if not ok:
            raise DataFileError(f"{show}: not an HDF5 file")
    try:
        return h5py.File(path, "r")
    except Exception as exc:  # noqa: BLE001 - a damaged superblock raises all sorts
        raise DataFileError(f"{show}: cannot be opened as HDF5 ({h5_reason(exc)})") from None


def link_of(group, name: str):
    """The link ``name`` in ``group`` (None if absent), without following it."""
    return group.get(name, getlink=True)


def get_member(group, name: str, where: str, *, allow_external: bool, kind):
    """The object ``group[name]``, checked: a hard link, a soft link that resolves
    inside the file, or (``allow_external``) an external link; of type ``kind``
    (``h5py.Dataset`` or ``h5py.Group``).  Returns None if there is no such link."""
    import h5py

    what = "group" if kind is h5py.Group else "dataset"
    label = f"{what} {quoted(name)}"
    with guard(where, label):
        link = link_of(group, name)
    if link is None:
        return None
    if isinstance(link, h5py.ExternalLink):
        if not allow_external:
            raise DataFileError(
                f"{where}: {label} is an external link to {quoted(link.filename)}:{quoted(link.path)}, "
                "refused (set input.allow_external = yes to follow links into other files)")
    elif isinstance(link, h5py.SoftLink):
        try:
            obj = group[name]
        except _FAULTS:
            raise DataFileError(f"{where}: {label} is a soft link to {quoted(link.path)} that does not "
                                "resolve (dangling, or a loop of links)") from None
    elif not isinstance(link, h5py.HardLink):
        raise DataFileError(f"{where}: {label} is a link of an unknown kind")
    with guard(where, label):
        obj = group[name]
    if not isinstance(obj, kind):
        raise DataFileError(f"{where}: {label} is a {type(obj).__name__.lower()}, not a {what}")
    with guard(where, label):
        same = obj.file.id.fileno == group.file.id.fileno
    if not same and not allow_external:
        raise DataFileError(f"{where}: {label} lives in another file ({quoted(obj.file.filename)}), refused "
                            "(set input.allow_external = yes to follow links into other files)")
    return obj


def check_storage(ds, where: str, name: str, *, allow_external: bool) -> None:
    """Refuse external raw storage and virtual datasets unless allowed."""
    if allow_external:
        return
    with guard(where, f"dataset {quoted(name)}"):
        external = ds.external
        virtual = ds.is_virtual
    if external:
        files = ", ".join(quoted(e[0]) for e in external[:3])
        raise DataFileError(f"{where}: dataset {quoted(name)} stores its data in another file ({files}), "
                            "refused (set input.allow_external = yes to read it)")
    if virtual:
        raise DataFileError(f"{where}: dataset {quoted(name)} is a virtual dataset (its data lives in "
                            "other files), refused (set input.allow_external = yes to read it)")


_FLOAT_OK = "fiu"
_INT_OK = "iu"
_EXTRA_OK = "biuf"


def check_dtype(ds, where: str, name: str, expect: str) -> None:
    """``expect``: ``"float"`` (basic fields: numbers, read as float64),
    ``"int"`` (ids), ``"any"`` (extra fields: booleans or numbers, kept as read)."""
    with guard(where, f"dataset {quoted(name)}"):
        dtype = ds.dtype
    kinds = {"float": _FLOAT_OK, "int": _INT_OK, "any": _EXTRA_OK}[expect]
    if dtype.kind not in kinds or dtype.fields is not None or dtype.hasobject or dtype.subdtype is not None:
        wanted = {"float": "numbers", "int": "integers", "any": "numbers"}[expect]
        raise DataFileError(f"{where}: dataset {quoted(name)} has dtype {escape(dtype)}, expected {wanted}")


def check_shape(ds, where: str, name: str, expected: tuple) -> None:
    with guard(where, f"dataset {quoted(name)}"):
        shape = ds.shape
    if shape != expected:
        raise DataFileError(f"{where}: dataset {quoted(name)} has shape {shape}, expected {expected}")


def read_dataset(ds, where: str, name: str) -> np.ndarray:
    with guard(where, f"dataset {quoted(name)}"):
        return np.asarray(ds[()])


def check_count(where: str, count, what: str = "particles") -> int:
    try:
        count = int(count)
    except (TypeError, ValueError, OverflowError):
        raise DataFileError(f"{where}: particle count {escape(repr(count))} is not an integer") from None
    if count <= 0:
        raise DataFileError(f"{where}: holds {count} {what}; at least one is needed")
    if count > MAX_PARTICLES:
        raise DataFileError(f"{where}: declares {count} {what}; at most 2^31 - 1 = {MAX_PARTICLES} are read")
    return count


def _available_memory() -> int | None:
    """Bytes this process may still allocate: MemAvailable and the address-space limit."""
    limits = []
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    limits.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft not in (resource.RLIM_INFINITY, -1):
            used = 0
            with open("/proc/self/status") as fh:
                for line in fh:
                    if line.startswith("VmSize:"):
                        used = int(line.split()[1]) * 1024
            limits.append(max(soft - used, 0))
    except (ImportError, OSError, ValueError, IndexError):
        pass
    return min(limits) if limits else None


def check_memory(where: str, nbytes: int, count: int) -> None:
    """Refuse, with the figure, a read that would need more memory than there is."""
    available = _available_memory()
    if available is not None and nbytes > available:
        raise DataFileError(f"{where}: {count} particles need about {nbytes / 2**30:.1f} GiB of memory to "
                            f"read, {available / 2**30:.1f} GiB are available")


def check_finite(where: str, name: str, data: np.ndarray, ids: np.ndarray) -> None:
    """Raise naming the dataset and the particle ids whose values are NaN or inf."""
    if data.dtype.kind != "f":
        return
    ok = np.isfinite(data)
    if data.ndim > 1:
        ok = ok.reshape(data.shape[0], -1).all(axis=1)
    if ok.all():
        return
    bad = np.flatnonzero(~ok)
    shown = ", ".join(str(int(i)) for i in ids[bad[:5]])
    more = f" and {bad.size - 5} more" if bad.size > 5 else ""
    raise DataFileError(f"{where}: dataset {quoted(name)} is not finite (NaN or inf) for particle id {shown}{more}")


def check_ids(where: str, name: str, ids: np.ndarray) -> np.ndarray:
    """ids as int64: integers, non-negative, unique."""
    if ids.dtype.kind == "u" and ids.size and ids.max() > np.iinfo(np.int64).max:
        raise DataFileError(f"{where}: dataset {quoted(name)}: particle id {int(ids.max())} does not fit in int64")
    ids = ids.astype(np.int64)
    if ids.size and ids.min() < 0:
        raise DataFileError(f"{where}: dataset {quoted(name)}: negative particle id {int(ids.min())}")
    uniq, counts = np.unique(ids, return_counts=True)
    if uniq.size != ids.size:
        dup = uniq[counts > 1]
        more = f" (and {dup.size - 1} more ids twice or more)" if dup.size > 1 else ""
        raise DataFileError(f"{where}: dataset {quoted(name)}: particle id {int(dup[0])} appears "
                            f"{int(counts[counts > 1][0])} times{more}; ids must be unique")
    return ids


_RESERVED_FIELD_NAMES = {"n", "dim", "fields", "require", "total_mass"}


def valid_field_name(name) -> bool:
    return (isinstance(name, str) and name.isidentifier() and not name.startswith("_")
            and name not in _RESERVED_FIELD_NAMES)


def number(where: str, key: str, value, kind=float, *, finite: bool = True):
    """An attribute that must be one real number (``kind`` float or int)."""
    if isinstance(value, np.ndarray) and value.size == 1:
        value = value.reshape(-1)[0]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        shown = escape(repr(value))[:80]
        raise DataFileError(f"{where}: attribute {quoted(key)} = {shown} is not a number")
    if kind is int:
        if isinstance(value, float):
            if not (np.isfinite(value) and value == int(value)):
                raise DataFileError(f"{where}: attribute {quoted(key)} = {value!r} is not an integer")
            value = int(value)
        return int(value)
    value = float(value)
    if finite and not np.isfinite(value):
        raise DataFileError(f"{where}: attribute {quoted(key)} = {value!r} is not a finite number")
    return value


def check_box(where: str, attrs: dict, dim: int) -> None:
    """``box_lo`` / ``box_hi``, where present: dim finite numbers each, lo < hi."""
    found = {}
    for key in ("box_lo", "box_hi"):
        if key not in attrs:
            continue
        value = attrs[key]
        try:
            arr = np.atleast_1d(np.asarray(value))
            ok = arr.dtype.kind in "iuf" and arr.size == dim
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise DataFileError(f"{where}: {quoted(key)} = {escape(repr(value))[:80]} is not {dim} number(s)")
        arr = arr.astype(float).reshape(dim)
        if not np.isfinite(arr).all():
            raise DataFileError(f"{where}: {quoted(key)} = {arr.tolist()} is not finite")
        found[key] = arr
    if len(found) == 2 and not (found["box_lo"] < found["box_hi"]).all():
        raise DataFileError(f"{where}: box_lo = {found['box_lo'].tolist()} is not below "
                            f"box_hi = {found['box_hi'].tolist()}")


def read_attrs(obj, where: str, required=()) -> dict:
    """Attributes as plain Python values; one that cannot be read is an error if
    ``required`` names it, and is left out otherwise."""
    from flecsph.core.io._files import plain_attr

    out = {}
    with guard(where, "attributes"):
        keys = list(obj.attrs.keys())
    for key in keys:
        try:
            out[key] = plain_attr(obj.attrs[key])
        except _FAULTS as exc:
            if key in required:
                raise DataFileError(f"{where}: attribute {quoted(key)} cannot be read ({h5_reason(exc)})") from None
    return out


STEP_FILE_RE = r"^{}_(\d{{5,}})\.h5part$"


def is_own_step_link(index_path: Path, link) -> bool:
    """Is ``link`` (an external link in the index) one the writer makes: to a step
    file ``<prefix>_NNNNN.h5part`` of the same prefix, in the same folder, to
    its ``/Step#k`` group?"""
    name = link.filename
    if not isinstance(name, str) or "/" in name or os.sep in name:
        return False
    prefix = index_path.name[: -len(".h5part")] if index_path.name.endswith(".h5part") else index_path.stem
    return (re.match(STEP_FILE_RE.format(re.escape(prefix)), name) is not None
            and re.match(r"^/Step#\d+$", link.path or "") is not None)
