"""Checkpoints: a bitwise-exact restart of a run.

A checkpoint is one HDF5 file:

- root attributes ``format = "flecsph-checkpoint"``, ``format_version``,
  ``dimension``, ``flecsph_version``;
- group ``particles``: every field of ``Particles.fields`` as one dataset of
  its own shape and dtype (``(N, D)`` vectors are not split into
  components, float64 stays float64, ``id`` int64), so reading gives back the
  same bytes;
- group ``state``: the integrator's state dict.  Numpy arrays are datasets
  (exact dtype and shape); Python ``bool``/``int``/``float``/``str`` and
  numpy scalars are attributes; other JSON-serialisable values (``None``,
  lists, dicts, ints beyond int64; a tuple comes back as a list) are
  attributes holding JSON text.  Python's JSON writes a
  float with ``repr``, the shortest string that reads back to the same
  float64, so they too are exact.  The attribute ``__types__`` records each
  key's kind and the keys' order, so ``read_checkpoint`` returns the same
  types (``int`` stays ``int``, ``np.float64`` stays ``np.float64``).

The file is written under a temporary name and ``os.replace``-d onto its
final name (see :mod:`flecsph.core.io._files`): a crash while checkpointing
leaves the previous checkpoint intact, and the temporary file a kill leaves
behind is removed by the next :func:`write_checkpoint` of the same file.  A
write error (disk full, read-only, no permission) is an
:class:`~flecsph.core.io._files.OutputError` naming the file and errno, and
never a crash (HDF5 builds the file in memory; see ``_files``).

The attribute ``__particle_arrays__`` of ``state`` lists the state arrays
whose first axis is the particle count (``dudt``, ``omega``, ...); the reader
checks that they still are.

Reading checks everything before use (:func:`read_checkpoint`): a damaged,
truncated or crafted checkpoint is a one-line
:class:`~flecsph.core.io._files.DataFileError` naming the file and the
dataset or state key, never a traceback.

:func:`read_restart` accepts a checkpoint or any H5part snapshot; from a
snapshot the state is rebuilt from its attributes (``time``, ``step`` =
iteration, ``dt`` = timestep, ``snapshot``): every particle field is exact
(snapshots store float64), but integrator arrays that live only in a
checkpoint are absent.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from flecsph.core.io import _validate as v
from flecsph.core.io._files import (
    DataFileError,
    OutputError,
    escape,
    output_errors,
    plain_attr,
    put_field,
    quoted,
    remove_stale_temps,
    write_hdf5_atomic,
)
from flecsph.core.particles import Particles

__all__ = ["write_checkpoint", "read_checkpoint", "read_restart", "FORMAT", "DataFileError", "OutputError"]

FORMAT = "flecsph-checkpoint"
FORMAT_VERSION = 1
_TYPES_ATTR = "__types__"
_PARTICLE_ARRAYS_ATTR = "__particle_arrays__"
#: per-particle state arrays of checkpoints written before ``__particle_arrays__``
_KNOWN_PARTICLE_ARRAYS = ("dudt", "omega", "vsig", "v_eval", "divv")
_BASIC_FIELDS = ("x", "v", "a", "m", "rho", "u", "P", "h", "c", "id")
_KINDS = ("ndarray", "numpy", "bool", "int", "float", "str", "json")


def _state_entry(key, value):
    """(kind, stored value) for one state item, or raise ``TypeError``."""
    if not isinstance(key, str) or not key or "/" in key or key in (_TYPES_ATTR, _PARTICLE_ARRAYS_ATTR):
        raise TypeError(f"checkpoint state key {key!r}: must be a non-empty string without '/', not {_TYPES_ATTR!r}")
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise TypeError(f"checkpoint state[{key!r}]: object arrays cannot be stored")
        return "ndarray", value
    if isinstance(value, np.generic):  # before float: np.float64 is a float subclass
        if isinstance(value, (np.object_, np.void)):
            raise TypeError(f"checkpoint state[{key!r}]: numpy {value.dtype} scalars cannot be stored")
        return "numpy", value
    if isinstance(value, bool):
        return "bool", np.bool_(value)
    if isinstance(value, int) and -(2**63) <= value < 2**63:
        return "int", np.int64(value)
    if isinstance(value, float):
        return "float", np.float64(value)
    if isinstance(value, str):
        return "str", value
    try:
        return "json", json.dumps(value, allow_nan=True)
    except (TypeError, ValueError) as exc:
        raise TypeError(
            f"checkpoint state[{key!r}]: {type(value).__name__} is neither a numpy array nor "
            f"JSON-serialisable ({exc})"
        ) from None


def write_checkpoint(path, particles: Particles, state: dict, *, fsync: bool = True) -> Path:
    """Write ``particles`` and the integrator ``state`` to ``path`` atomically.

    ``state`` holds, e.g., ``time``, ``step``, ``dt`` and any arrays the
    integrator needs to continue bit for bit (generic: numpy arrays, Python
    and numpy scalars, strings, JSON-serialisable values).  Temporary files
    of ``path`` left by a killed writer are removed first.  Returns the path.
    Raises ``TypeError`` for a state value that cannot be stored (before
    writing anything) and :class:`OutputError` if the file cannot be written.
    """
    from flecsph import __version__

    path = Path(path)
    entries = {key: _state_entry(key, value) for key, value in state.items()}  # fail before writing
    per_particle = [key for key, (kind, value) in entries.items()
                    if kind == "ndarray" and value.ndim >= 1 and value.shape[0] == particles.n]
    with output_errors(path.parent, "create"):
        path.parent.mkdir(parents=True, exist_ok=True)
    with output_errors(path.parent, "clear temporary files in"):
        remove_stale_temps(path.parent, path.name)

    def build(f):
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = np.int64(FORMAT_VERSION)
        f.attrs["dimension"] = np.int32(particles.dim)
        f.attrs["flecsph_version"] = __version__
        g = f.create_group("particles")
        g.attrs["n"] = np.int64(particles.n)
        for name, arr in particles.fields.items():
            g.create_dataset(name, data=arr)
        s = f.create_group("state")
        for key, (kind, value) in entries.items():
            if kind == "ndarray":
                s.create_dataset(key, data=value)
            else:
                s.attrs[key] = value
        s.attrs[_TYPES_ATTR] = json.dumps({key: kind for key, (kind, _) in entries.items()})
        s.attrs[_PARTICLE_ARRAYS_ATTR] = json.dumps(per_particle)

    estimate = sum(a.nbytes for a in particles.fields.values())
    estimate += sum(value.nbytes for kind, value in entries.values() if kind == "ndarray")
    write_hdf5_atomic(path, build, fsync=fsync, estimate=estimate)
    return path


def _is_checkpoint(f: h5py.File) -> bool:
    try:
        return plain_attr(f.attrs.get("format", "")) == FORMAT
    except Exception:  # noqa: BLE001 - an unreadable attribute: not ours
        return False


def _open(path) -> h5py.File:
    return v.open_hdf5(path, "checkpoint or snapshot file")


def read_checkpoint(path, *, allow_external: bool = False, check_finite: bool = True):
    """Read a checkpoint: ``(Particles, state)``, both exactly as written.

    Checked before use, each a one-line :class:`DataFileError` naming the file
    and the dataset or key: the header (format, version, ``dimension`` 1-3,
    ``n`` with 0 < n < 2^31 and within memory); every particle field present
    (all basic fields), a hard link or resolving soft link, not stored in
    another file (unless ``allow_external``), of a numeric dtype and shape
    ``(n,)`` / ``(n, dim)``, finite; ids unique non-negative integers; the
    state's types table, every key present with its kind; ``time`` present and
    finite, every float state value and array finite, the per-particle state
    arrays of length n, ``box_lo``/``box_hi`` dim finite numbers with lo < hi.
    ``state["missing"]`` is ``[]`` (a checkpoint lacks nothing).
    ``check_finite=False`` skips the finiteness checks of the arrays (to
    inspect a checkpoint; :func:`read_restart` always checks).
    """
    path = Path(path)
    f = _open(path)
    try:
        return _read_checkpoint(f, path, allow_external, check_finite)
    finally:
        try:
            f.close()
        except Exception:  # noqa: BLE001
            pass


def _read_checkpoint(f, path, allow_external, check_finite=True):
    src = escape(path)
    if not _is_checkpoint(f):
        raise DataFileError(f"{src}: not a flecsph checkpoint (no format attribute {FORMAT!r}); "
                            "read_restart also accepts snapshots")
    head = v.read_attrs(f, src, required=("format_version", "dimension"))
    for key in ("format_version", "dimension"):
        if key not in head:
            raise DataFileError(f"{src}: damaged checkpoint (no attribute {key!r})")
    version = v.number(src, "format_version", head["format_version"], int)
    if version > FORMAT_VERSION:
        raise DataFileError(f"{src}: checkpoint format {version} is newer than this flecsph reads "
                            f"({FORMAT_VERSION})")
    dim = v.number(src, "dimension", head["dimension"], int)
    if dim not in (1, 2, 3):
        raise DataFileError(f"{src}: attribute 'dimension' = {dim}, expected 1, 2 or 3")
    g = v.get_member(f, "particles", src, allow_external=allow_external, kind=h5py.Group)
    s = v.get_member(f, "state", src, allow_external=allow_external, kind=h5py.Group)
    if g is None or s is None:
        raise DataFileError(f"{src}: damaged checkpoint (no group {'particles' if g is None else 'state'!r})")
    pwhere, swhere = f"{src} particles", f"{src} state"
    pattrs = v.read_attrs(g, pwhere, required=("n",))
    if "n" not in pattrs:
        raise DataFileError(f"{pwhere}: no attribute 'n' (the particle count)")
    n = v.check_count(pwhere, v.number(pwhere, "n", pattrs["n"], int))

    # particle datasets: checked, then read
    with v.guard(pwhere):
        names = list(g.keys())
    absent = [name for name in _BASIC_FIELDS if name not in names]
    if absent:
        raise DataFileError(f"{pwhere}: dataset {quoted(absent[0])} is missing")
    objs = {}
    for name in names:
        if not v.valid_field_name(name):
            raise DataFileError(f"{pwhere}: dataset {quoted(name)}: not a valid field name")
        obj = v.get_member(g, name, pwhere, allow_external=allow_external, kind=h5py.Dataset)
        v.check_storage(obj, pwhere, name, allow_external=allow_external)
        v.check_dtype(obj, pwhere, name, "int" if name == "id" else "float" if name in _BASIC_FIELDS else "any")
        with v.guard(pwhere, f"dataset {quoted(name)}"):
            shape = obj.shape
        vector = name in ("x", "v", "a") or (shape is not None and len(shape) == 2)
        v.check_shape(obj, pwhere, name, (n, dim) if vector else (n,))
        objs[name] = obj
    v.check_memory(pwhere, 2 * 8 * n * (len(objs) * dim + 10), n)
    ids = v.check_ids(pwhere, "id", v.read_dataset(objs["id"], pwhere, "id"))
    particles = Particles(n, dim)
    for name, obj in objs.items():
        data = ids if name == "id" else v.read_dataset(obj, pwhere, name)
        if name in _BASIC_FIELDS and name != "id":
            data = data.astype(np.float64, copy=False)
        if check_finite:
            v.check_finite(pwhere, name, data, ids)
        put_field(particles, name, data, pwhere)

    # state
    sattrs = v.read_attrs(s, swhere, required=(_TYPES_ATTR,))
    try:
        kinds = json.loads(sattrs[_TYPES_ATTR])
    except (KeyError, TypeError, ValueError):
        raise DataFileError(f"{swhere}: damaged checkpoint (attribute {_TYPES_ATTR} missing or not JSON)") from None
    if not isinstance(kinds, dict):
        raise DataFileError(f"{swhere}: damaged checkpoint (attribute {_TYPES_ATTR} is not a mapping)")
    try:
        per_particle = json.loads(sattrs[_PARTICLE_ARRAYS_ATTR]) if _PARTICLE_ARRAYS_ATTR in sattrs else None
    except (TypeError, ValueError):
        per_particle = "bad"
    if per_particle is not None and not (isinstance(per_particle, list)
                                         and all(isinstance(k, str) for k in per_particle)):
        raise DataFileError(f"{swhere}: damaged checkpoint (attribute {_PARTICLE_ARRAYS_ATTR} is not a list of keys)")
    if per_particle is None:
        per_particle = [k for k in _KNOWN_PARTICLE_ARRAYS if kinds.get(k) == "ndarray"]
    state = {}
    for key, kind in kinds.items():
        label = f"state[{quoted(key)}]"
        if kind not in _KINDS:
            raise DataFileError(f"{swhere}: {label} has unknown kind {quoted(kind)}")
        if kind == "ndarray":
            obj = v.get_member(s, key, swhere, allow_external=allow_external, kind=h5py.Dataset)
            if obj is None:
                raise DataFileError(f"{swhere}: dataset {quoted(key)} is missing")
            v.check_storage(obj, swhere, key, allow_external=allow_external)
            v.check_dtype(obj, swhere, key, "any")
            with v.guard(swhere, f"dataset {quoted(key)}"):
                shape = obj.shape
            if shape is None:
                raise DataFileError(f"{swhere}: dataset {quoted(key)} has no shape (empty dataspace)")
            if key in per_particle and (len(shape) < 1 or shape[0] != n):
                raise DataFileError(f"{swhere}: dataset {quoted(key)} has shape {shape}, expected "
                                    f"({n}, ...): one value per particle")
            if int(np.prod(shape, dtype=np.float64)) > 64 * n * max(dim, 1) + 4096:
                raise DataFileError(f"{swhere}: dataset {quoted(key)} has shape {shape}, too large for {n} particles")
            with v.guard(swhere, f"dataset {quoted(key)}"):
                value = obj[...]  # [...] keeps 0-d arrays as arrays
            if check_finite and value.dtype.kind == "f" and not np.isfinite(value).all():
                if value.ndim >= 1 and value.shape[0] == n:
                    v.check_finite(swhere, key, value, ids)
                raise DataFileError(f"{swhere}: dataset {quoted(key)} is not finite (NaN or inf)")
            state[key] = value
            continue
        if key not in sattrs:
            raise DataFileError(f"{swhere}: attribute {quoted(key)} is missing")
        raw = sattrs[key]
        if kind in ("float", "int", "numpy"):
            if kind == "numpy":
                with v.guard(swhere, f"attribute {quoted(key)}"):
                    value = s.attrs[key]
                if not isinstance(value, np.generic) or value.dtype.kind not in "biuf":
                    raise DataFileError(f"{swhere}: attribute {quoted(key)} is not a numpy number")
                if value.dtype.kind == "f" and not np.isfinite(value):
                    raise DataFileError(f"{swhere}: attribute {quoted(key)} = {value!r} is not a finite number")
                state[key] = value
            else:
                state[key] = v.number(swhere, key, raw, int if kind == "int" else float)
        elif kind == "bool":
            if not isinstance(raw, (bool, int)):
                raise DataFileError(f"{swhere}: attribute {quoted(key)} is not a boolean")
            state[key] = bool(raw)
        elif kind == "str":
            if not isinstance(raw, str):
                raise DataFileError(f"{swhere}: attribute {quoted(key)} is not a string")
            state[key] = raw
        else:
            try:
                state[key] = json.loads(raw)
            except (TypeError, ValueError):
                raise DataFileError(f"{swhere}: attribute {quoted(key)} is not valid JSON") from None
    _check_state(swhere, state, dim)
    state["missing"] = []
    return particles, state


def _check_state(where: str, state: dict, dim: int) -> None:
    """What every restart relies on: a finite time (a NaN time made a run loop for ever)."""
    if "time" not in state:
        raise DataFileError(f"{where}: no 'time'")
    v.number(where, "time", state["time"])
    for key in ("dt",):
        if key in state:
            v.number(where, key, state[key])
    if "step" in state:
        v.number(where, "step", state["step"], int)
    v.check_box(where, state, dim)


def read_restart(path, step: int = -1, *, allow_external: bool = False):
    """Restart data from a checkpoint or an H5part snapshot: ``(Particles, state)``.

    ``read_restart(path, step=-1, *, allow_external=False)``

    A checkpoint is read by :func:`read_checkpoint`.  From a snapshot
    (``step`` chooses which; default the last, read by
    :func:`~flecsph.core.io.h5part.read_snapshot` with all its checks),
    ``state`` is ``{"time", "step", "dt", "snapshot", "attrs", "missing"}``
    from its attributes ``time``, ``iteration``, ``timestep``, ``snapshot``,
    the file attributes and ``info.missing`` as a list (e.g. ``["u"]`` when
    the snapshot has no internal energy: the driver decides).  A snapshot
    without a finite ``time`` is refused: a restart must know when it is.
    Errors: :class:`DataFileError`, one line, naming file, step and dataset.
    """
    from flecsph.core.io.h5part import read_snapshot

    with _open(path) as f:
        checkpoint = _is_checkpoint(f)
    if checkpoint:
        return read_checkpoint(path, allow_external=allow_external)
    particles, info = read_snapshot(path, step, allow_external=allow_external)
    if "attribute time" in info.missing:
        raise DataFileError(f"{escape(path)} Step#{info.step}: no attribute 'time' (nor 'TimeValue'); "
                            "a restart needs the time of its snapshot")
    state = {"time": info.time, "step": info.iteration, "dt": info.timestep, "snapshot": info.snapshot,
             "attrs": dict(info.attrs), "missing": list(info.missing)}
    return particles, state
