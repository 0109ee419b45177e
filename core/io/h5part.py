"""H5part snapshots in FleCSPH's layout, written so a crash never corrupts an
earlier snapshot.

Layout (FleCSPH, ``io.h``: ``outputDataHDF5``)
-----------------------------------------------
One group ``Step#n`` per snapshot, n = 0, 1, 2, ... the snapshot counter (not
the iteration).  In each group, 1-D datasets named as FleCSPH names them:

=========================  =====================================================
``x y z``                  position (``Particles.x``)
``vx vy vz``, ``ax ay az`` velocity, acceleration
``rho u P h m``            density, specific internal energy, pressure,
                           smoothing length (support radius), mass
``cs``                     sound speed (``Particles.c``; FleCSPH's name)
``id``                     int64 particle id
extra fields               scalar: its own name; vector: name + ``x``/``y``/``z``
=========================  =====================================================

Vectors are written for the run's dimensions only (a 1D run writes ``vx``,
not ``vy vz``; FleCSPH pads them with zeros).  Positions are the exception
when ``paraview_compat`` is on (the default): ParaView's H5PartReader
(``vtkH5PartReader.cxx``) builds its points from the arrays named ``x``, ``y``
and ``z`` and, checked with ParaView 5.11, copies ``x`` into all three
coordinates when ``y``/``z`` are absent, so 1D and 2D snapshots carry ``y``
and ``z`` of zeros.  The step attribute ``flecsph_layout`` (JSON: field ->
dataset names) says which datasets are data, so the padding is never read
back as a field.

Step attributes: ``time``, ``iteration`` (int64), ``timestep``, ``TimeValue``
(= time; ParaView's time axis, which must be a scalar double), ``snapshot``
(n) and ``flecsph_layout``, plus the caller's ``extra_attrs``.  File
attributes: ``dimension`` (int32), ``kernel``, ``h_convention``,
``flecsph_version``, ``config`` (the resolved parameter file) and whatever
else the caller passes; they are written into the index and into every step
file, so each step file stands alone.

Crash safety
------------
Writing in place into one growing HDF5 file is not safe: HDF5 (without SWMR)
keeps the file's B-trees, heaps and superblock in a metadata cache and writes
them back in no particular order, so a process killed while appending step n
can leave metadata that no longer describes steps 0..n-1.  (The file a
SIGKILL-ed writer leaves behind does not even open: "bad object header
version number", HDF5 2.0.)  Instead:

1. Every snapshot is a file of its own, ``<prefix>_%05d.h5part`` (FleCSPH's
   ``out_h5data_separate_iterations`` names), written under a hidden
   temporary name, ``fsync``-ed and renamed onto its final name
   (:func:`~flecsph.core.io._files.atomic_path`).  A complete step file is
   never opened for writing again.
2. ``<prefix>.h5part``, the index, holds the file attributes and, for every
   complete snapshot, an HDF5 external link ``Step#n -> <prefix>_n.h5part``.
   After each snapshot it is rebuilt under a temporary name and renamed onto
   ``<prefix>.h5part``.  It holds no particle data: rebuilding it costs
   ~55 bytes and ~50 us per snapshot listed (78 ms for 1000 snapshots,
   240 ms for 5000), small beside writing the step itself.

HDF5 follows external links transparently (h5py, ParaView's H5Part library,
FleCSPH's own ``H5Gopen``), so the index reads as an ordinary H5part file with
its steps; link targets are file names relative to the index, so a run
directory can be moved as a whole (copy the ``<prefix>_*.h5part`` files with
the index).  A crash at any instant leaves: every earlier step file complete
and untouched; the index either old (steps 0..n-1) or new (0..n), both valid,
because ``rename(2)`` is atomic; at most a stray temporary file, which no
reader opens and the next writer removes.  ``tests/unit/test_io.py`` kills a
writer with SIGKILL in the middle of a 50 MB step and reads every earlier
snapshot back bit for bit.

``separate_iterations=True`` writes the step files only, no index.

A step file names its group ``Step#0`` when ``paraview_compat`` is on:
ParaView opens steps ``Step#0 .. Step#N-1`` of a file by name, and a lone
file holding ``Step#7`` reads as 0 points (checked with ParaView 5.11).  The
snapshot number is then the ``snapshot`` attribute.  With
``paraview_compat=False`` the group is ``Step#n`` as in FleCSPH, whose C++
restart looks for ``Step#n`` in file ``_n``.  The index always names its
links ``Step#n``.

Reading (:func:`read_snapshot`) accepts these files and files written by
FleCSPH (one file, hard ``Step#n`` groups, ``dimension`` file attribute,
``x y z`` always padded): datasets it knows map to fields, a missing one
(``ax`` when FleCSPH ran without ``output_acceleration``) is filled with
zeros and reported in ``info.missing``, other 1-D datasets (``temp``,
``type``, ...) become extra fields with their own dtype.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from flecsph.core.io._files import (
    DataFileError,
    atomic_path,
    check_attr_value,
    check_finite_positions,
    plain_attr,
    put_field,
    remove_stale_temps,
)
from flecsph.core.particles import Particles

__all__ = [
    "SnapshotWriter",
    "SnapshotInfo",
    "read_snapshot",
    "list_steps",
    "H_CONVENTION",
    "DataFileError",
]

H_CONVENTION = "support radius: W(r,h)=0 for r>=h; h = eta * width * (m/rho)^(1/D)"
STEP_GROUP = "Step#"
AXES = "xyz"
LAYOUT_ATTR = "flecsph_layout"

# Particles field -> FleCSPH dataset name (vectors: prefix of the per-axis names).
VECTOR_DATASETS = {"x": "", "v": "v", "a": "a"}
SCALAR_DATASETS = {"rho": "rho", "u": "u", "P": "P", "h": "h", "m": "m", "c": "cs", "id": "id"}
STEP_ATTRS = ("time", "iteration", "timestep", "TimeValue", "snapshot", LAYOUT_ATTR)

_STEP_RE = re.compile(r"^Step#(\d+)$")


def _step_name(n: int) -> str:
    return f"{STEP_GROUP}{n}"


def _prefix_of(path) -> Path:
    """``out/sod`` and ``out/sod.h5part`` both mean the prefix ``out/sod``."""
    path = Path(path)
    return path.with_suffix("") if path.suffix == ".h5part" else path


def dataset_layout(fields: dict, dim: int, padding: tuple[str, ...] = ()) -> dict[str, str | list[str]]:
    """Field name -> dataset name (scalar field) or list of per-axis dataset
    names (vector field), FleCSPH's names for the basic fields.

    This mapping is stored as the step attribute ``flecsph_layout`` (JSON).
    Raises ``ValueError`` if two fields would write the same dataset (an extra
    scalar called ``vx`` in a run that has velocities) or a field has a shape
    that is neither ``(N,)`` nor ``(N, dim)``.
    """
    layout: dict[str, str | list[str]] = {}
    owner = {name: "x (ParaView padding)" for name in padding}
    n = fields["x"].shape[0]
    for name, arr in fields.items():
        if arr.shape not in ((n,), (n, dim)):
            raise ValueError(f"field {name!r} has shape {arr.shape}; expected ({n},) or ({n}, {dim})")
        if name in VECTOR_DATASETS:
            entry = [VECTOR_DATASETS[name] + ax for ax in AXES[:dim]]
        elif name in SCALAR_DATASETS:
            entry = SCALAR_DATASETS[name]
        elif arr.ndim == 2:
            entry = [name + ax for ax in AXES[:dim]]
        else:
            entry = name
        for ds in [entry] if isinstance(entry, str) else entry:
            if ds in owner:
                raise ValueError(
                    f"field {name!r} would write dataset {ds!r}, already written by field {owner[ds]!r}; rename it"
                )
            owner[ds] = name
        layout[name] = entry
    return layout


def _check_attrs(where: str, attrs: dict | None, reserved=()) -> dict:
    out = {}
    for key, value in (attrs or {}).items():
        if key in reserved:
            raise ValueError(f"{where}: attribute {key!r} is reserved (written by the snapshot writer)")
        out[key] = check_attr_value(where, key, value)
    return out


def _write_attrs(target, attrs: dict) -> None:
    for key, value in attrs.items():
        target[key] = value


def _step_files(prefix: Path) -> dict[int, tuple[Path, str]]:
    """The step files ``<prefix>_NNNNN.h5part`` that exist: number -> (path, Step# group)."""
    pattern = re.compile(rf"^{re.escape(prefix.name)}_(\d{{5,}})\.h5part$")
    found = {}
    for p in prefix.parent.iterdir():
        m = pattern.match(p.name)
        if m is None:
            continue
        try:
            with h5py.File(p, "r") as f:
                groups = [k for k in f if _STEP_RE.match(k)]
        except OSError as exc:
            raise DataFileError(f"{p}: existing step file cannot be read ({exc})") from exc
        if len(groups) != 1:
            raise DataFileError(f"{p}: existing step file holds {len(groups)} Step# groups, expected 1")
        found[int(m.group(1))] = (p, groups[0])
    return found


class SnapshotWriter:
    """Write H5part snapshots ``<prefix>.h5part`` (see the module docstring).

    Parameters
    ----------
    path:
        ``<prefix>`` or ``<prefix>.h5part``; the directory is created.
    dim:
        The run's dimension; every snapshot must have it.
    attrs:
        File attributes: ``kernel``, ``config`` (resolved parameter-file
        text), and any others (str, bool, int, float, numeric arrays).
        ``dimension`` is set from ``dim``; ``h_convention`` and
        ``flecsph_version`` default to :data:`H_CONVENTION` and the installed
        version.
    separate_iterations:
        One file per snapshot and no index (FleCSPH's
        ``out_h5data_separate_iterations``).
    paraview_compat:
        Pad positions with ``y``/``z`` zeros in 1D/2D and name the group of a
        step file ``Step#0`` so ParaView reads every file (default ``True``).
    start_step:
        Number of the first snapshot this writer writes.  Existing step files
        of the prefix numbered ``>= start_step`` are deleted (as FleCSPH
        clears old output) and listed in :attr:`removed_files`; those below
        are kept in the index.  ``None`` continues after the last existing
        step (a restart appending to its output).
    fsync:
        ``fsync`` each file before its rename (durability on power loss; a
        killed process does not need it).
    """

    def __init__(
        self,
        path,
        dim: int,
        attrs: dict | None = None,
        *,
        separate_iterations: bool = False,
        paraview_compat: bool = True,
        start_step: int | None = 0,
        fsync: bool = True,
    ):
        if dim not in (1, 2, 3):
            raise ValueError(f"dimension must be 1, 2 or 3, got {dim}")
        from flecsph import __version__

        self.prefix = _prefix_of(path)
        self.dim = dim
        self.separate_iterations = separate_iterations
        self.paraview_compat = paraview_compat
        self.fsync = fsync
        file_attrs = {"h_convention": H_CONVENTION, "flecsph_version": __version__}
        file_attrs.update(attrs or {})
        if "dimension" in file_attrs and int(file_attrs["dimension"]) != dim:
            raise ValueError(f"attrs['dimension'] = {file_attrs['dimension']} but dim = {dim}")
        file_attrs["dimension"] = np.int32(dim)
        self._file_attrs = _check_attrs(f"snapshot file attributes ({self.index_path})", file_attrs)
        self._padding = tuple(AXES[dim:]) if paraview_compat else ()

        self.prefix.parent.mkdir(parents=True, exist_ok=True)
        base = self.prefix.name
        remove_stale_temps(self.prefix.parent, f"{base}_*.h5part")
        remove_stale_temps(self.prefix.parent, f"{base}.h5part")

        existing = _step_files(self.prefix)
        if start_step is None:
            start_step = max(existing) + 1 if existing else 0
        if start_step < 0:
            raise ValueError(f"start_step must be >= 0 or None, got {start_step}")
        self.removed_files: list[Path] = []
        for n in sorted(existing):
            if n >= start_step:
                existing[n][0].unlink()
                self.removed_files.append(existing[n][0])
        self._steps = {n: existing[n] for n in existing if n < start_step}
        gaps = sorted(set(range(start_step)) - set(self._steps))
        if gaps:
            raise ValueError(
                f"{self.prefix}: cannot start at snapshot {start_step}: step files "
                f"{', '.join(str(self._step_file(n)) for n in gaps[:3])} are missing "
                "(ParaView needs Step#0..Step#N-1 without gaps)"
            )
        self._next = start_step
        if not separate_iterations:
            if self._steps:
                self._write_index()
            elif self.index_path.exists():
                self.index_path.unlink()
                self.removed_files.append(self.index_path)

    # -- paths --------------------------------------------------------------

    @property
    def index_path(self) -> Path:
        """``<prefix>.h5part`` (not written when ``separate_iterations``)."""
        return self.prefix.with_name(self.prefix.name + ".h5part")

    def _step_file(self, n: int) -> Path:
        return self.prefix.with_name(f"{self.prefix.name}_{n:05d}.h5part")

    @property
    def steps(self) -> list[int]:
        """Snapshot numbers whose files are complete, in order."""
        return sorted(self._steps)

    @property
    def next_step(self) -> int:
        """Number the next :meth:`write` will give its snapshot."""
        return self._next


    @staticmethod
    def resume_step(path, iteration: int) -> int:
        """The snapshot number a restart at ``iteration`` continues from: the
        existing step files of ``path``'s prefix, in order, are kept up to the
        first whose iteration is past ``iteration`` (those after it belong to the
        stretch the restart recomputes)."""
        prefix = _prefix_of(path)
        existing = _step_files(prefix) if prefix.parent.is_dir() else {}
        keep = 0
        while keep in existing:  # contiguous from 0
            p, group = existing[keep]
            with h5py.File(p, "r") as fh:
                it = fh[group].attrs.get("iteration")
            if it is None or int(it) > iteration:
                break
            keep += 1
        return keep

    # -- writing ------------------------------------------------------------

    def write(self, particles: Particles, step: int, time: float, dt: float, extra_attrs: dict | None = None) -> Path:
        """Write one snapshot and return its step file.

        ``step`` is the iteration number (attribute ``iteration``), ``time``
        the physical time (``time`` and ``TimeValue``), ``dt`` the current
        time step (``timestep``).  ``extra_attrs`` become attributes of the
        step group.  Every field of ``particles.fields`` is written at full
        precision; non-finite positions are written as they are (a snapshot
        of a failing run is worth having) but :func:`read_snapshot` refuses
        them unless asked not to check.
        """
        if particles.dim != self.dim:
            raise ValueError(f"particles are {particles.dim}D, the writer {self.dim}D")
        n = self._next
        layout = dataset_layout(particles.fields, self.dim, self._padding)
        group = _step_name(0 if self.paraview_compat else n)
        step_attrs = {
            "time": np.float64(time),
            "iteration": np.int64(step),
            "timestep": np.float64(dt),
            "TimeValue": np.float64(time),
            "snapshot": np.int64(n),
            LAYOUT_ATTR: json.dumps(layout),
        }
        step_attrs.update(_check_attrs(f"snapshot {n} step attributes", extra_attrs, reserved=STEP_ATTRS))
        final = self._step_file(n)
        with atomic_path(final, fsync=self.fsync) as tmp:
            with h5py.File(tmp, "w") as f:
                _write_attrs(f.attrs, self._file_attrs)
                g = f.create_group(group)
                _write_attrs(g.attrs, step_attrs)
                for name, entry in layout.items():
                    arr = particles.fields[name]
                    if isinstance(entry, str):
                        g.create_dataset(entry, data=arr)
                    else:
                        for k, ds in enumerate(entry):
                            g.create_dataset(ds, data=np.ascontiguousarray(arr[:, k]))
                for ds in self._padding:
                    g.create_dataset(ds, data=np.zeros(particles.n))
        self._steps[n] = (final, group)
        self._next = n + 1
        if not self.separate_iterations:
            self._write_index()
        return final

    def _write_index(self) -> None:
        with atomic_path(self.index_path, fsync=self.fsync) as tmp:
            with h5py.File(tmp, "w") as f:
                _write_attrs(f.attrs, self._file_attrs)
                for n in sorted(self._steps):
                    path, group = self._steps[n]
                    f[_step_name(n)] = h5py.ExternalLink(path.name, "/" + group)


# ----------------------------------------------------------------------------
# reading


@dataclass(frozen=True)
class SnapshotInfo:
    """What :func:`read_snapshot` knows about the snapshot besides the particles.

    Attributes are also readable as items (``info["time"]``).
    """

    path: Path
    step: int  # n of the group Step#n read from this file
    snapshot: int  # the writer's snapshot counter (attribute ``snapshot``, else ``step``)
    time: float
    iteration: int
    timestep: float
    dimension: int
    attrs: dict = field(default_factory=dict)  # file attributes
    step_attrs: dict = field(default_factory=dict)
    missing: tuple[str, ...] = ()  # datasets / attributes absent and filled with defaults

    def __getitem__(self, key):
        return getattr(self, key)


def _open(path) -> h5py.File:
    path = Path(path)
    if not path.exists():
        raise DataFileError(f"{path}: no such file")
    if path.is_dir():
        raise DataFileError(f"{path}: is a directory, not a snapshot file")
    if not h5py.is_hdf5(path):
        raise DataFileError(f"{path}: not an HDF5 file")
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise DataFileError(f"{path}: cannot be opened as HDF5 ({exc})") from exc


def _step_numbers(f: h5py.File) -> list[int]:
    return sorted(int(m.group(1)) for m in map(_STEP_RE.match, f.keys()) if m)


def list_steps(path) -> list[int]:
    """The numbers n of the groups ``Step#n`` in an H5part file, in order."""
    with _open(path) as f:
        return _step_numbers(f)


def _choose_step(path, steps: list[int], step: int) -> int:
    if not steps:
        raise DataFileError(f"{path}: no Step#n groups (not an H5part snapshot file)")
    have = f"the file has {len(steps)} step(s), Step#{steps[0]}..Step#{steps[-1]}"
    if step < 0:
        if -step > len(steps):
            raise DataFileError(f"{path}: no step {step} counting from the end; {have}")
        return steps[step]
    if step not in steps:
        raise DataFileError(f"{path}: no step Step#{step}; {have}")
    return step


def _open_group(f: h5py.File, path, n: int) -> h5py.Group:
    name = _step_name(n)
    try:
        g = f[name]
    except (KeyError, OSError) as exc:
        link = f.get(name, getlink=True)
        if isinstance(link, h5py.ExternalLink):
            raise DataFileError(
                f"{path}: {name} links to {link.filename}:{link.path}, which cannot be opened "
                "(step file missing or moved apart from the index?)"
            ) from exc
        raise DataFileError(f"{path}: {name} cannot be opened ({exc})") from exc
    if not isinstance(g, h5py.Group):
        raise DataFileError(f"{path}: {name} is not a group")
    return g


def _flecsph_layout(g: h5py.Group, dim: int) -> dict[str, str | list[str]]:
    """Layout of a file without ``flecsph_layout``: FleCSPH's names, then every
    other 1-D dataset as a scalar field of its own name."""
    layout: dict[str, str | list[str]] = {}
    for name, prefix in VECTOR_DATASETS.items():
        layout[name] = [prefix + ax for ax in AXES[:dim]]
    layout.update(SCALAR_DATASETS)
    # FleCSPH pads vectors to 3 components: the padding is not a field
    known = {prefix + ax for prefix in VECTOR_DATASETS.values() for ax in AXES}
    known.update(SCALAR_DATASETS.values())
    for name in g:
        if name not in known and isinstance(g[name], h5py.Dataset) and g[name].ndim == 1:
            layout[name] = name
    return layout


def _dimension(path, file_attrs: dict, g: h5py.Group, dim: int | None) -> int:
    found = file_attrs.get("dimension")
    if found is not None:
        try:
            found = int(found)
        except (TypeError, ValueError):
            raise DataFileError(f"{path}: file attribute 'dimension' = {found!r} is not an integer") from None
        if found not in (1, 2, 3):
            raise DataFileError(f"{path}: file attribute 'dimension' = {found}, expected 1, 2 or 3")
        if dim is not None and dim != found:
            raise DataFileError(f"{path}: the file is {found}D, {dim}D was asked for")
        return found
    if dim is not None:
        return dim
    # no attribute: as many dimensions as coordinate datasets (FleCSPH pads to 3)
    return max(1, sum(ax in g for ax in AXES))


def read_snapshot(path, step: int = -1, *, dim: int | None = None, check_finite: bool = True):
    """Read one snapshot: ``(Particles, SnapshotInfo)``.

    ``step`` is the n of ``Step#n``; negative values count from the last
    step (``-1``, the default, is the last).  ``dim`` is needed only for a
    file without the ``dimension`` attribute (otherwise it is inferred from
    the coordinate datasets present).  Raises :class:`DataFileError` (a
    ``ValueError``) naming the file and the problem: missing file, not HDF5,
    no such step, a dataset of the wrong length, NaN/inf positions (with the
    particle ids; ``check_finite=False`` reads them anyway).
    """
    path = Path(path)
    with _open(path) as f:
        n = _choose_step(path, _step_numbers(f), step)
        g = _open_group(f, path, n)
        where = f"{path} {_step_name(n)}"
        file_attrs = {k: plain_attr(v) for k, v in f.attrs.items()}
        step_attrs = {k: plain_attr(v) for k, v in g.attrs.items()}
        ndim = _dimension(path, file_attrs, g, dim)
        missing: list[str] = []
        if LAYOUT_ATTR in step_attrs:
            try:
                layout = json.loads(step_attrs[LAYOUT_ATTR])
            except (TypeError, ValueError) as exc:
                raise DataFileError(f"{where}: attribute {LAYOUT_ATTR} is not valid JSON ({exc})") from exc
            strict = True
        else:
            layout = _flecsph_layout(g, ndim)
            strict = False
        x_names = layout.get("x")
        if not isinstance(x_names, list) or not x_names or x_names[0] not in g:
            raise DataFileError(f"{where}: no position dataset 'x'")
        if g[x_names[0]].ndim != 1:
            raise DataFileError(f"{where}: dataset {x_names[0]!r} is not 1-D")
        count = g[x_names[0]].shape[0]
        particles = Particles(count, ndim)
        for name, entry in layout.items():
            names = [entry] if isinstance(entry, str) else list(entry)
            absent = [ds for ds in names if ds not in g]
            if absent:
                if strict or name == "x":
                    raise DataFileError(f"{where}: dataset {absent[0]!r} of field {name!r} is missing")
                missing.extend(absent)
                continue  # basic field keeps its default: zeros (ids 0..N-1)
            columns = []
            for ds in names:
                arr = g[ds][()]
                if arr.shape != (count,):
                    raise DataFileError(f"{where}: dataset {ds!r} has shape {arr.shape}, expected ({count},)")
                columns.append(arr)
            data = columns[0] if isinstance(entry, str) else np.column_stack(columns)
            put_field(particles, name, data, where)
        if check_finite:
            check_finite_positions(particles, where)

    def attr(key, default, kind):
        if key in step_attrs:
            return kind(step_attrs[key])
        missing.append(f"attribute {key}")
        return default

    time = step_attrs.get("time", step_attrs.get("TimeValue"))
    if time is None:
        missing.append("attribute time")
        time = 0.0
    info = SnapshotInfo(
        path=path,
        step=n,
        snapshot=int(step_attrs.get("snapshot", n)),
        time=float(time),
        iteration=attr("iteration", 0, int),
        timestep=attr("timestep", 0.0, float),
        dimension=ndim,
        attrs=file_attrs,
        step_attrs=step_attrs,
        missing=tuple(missing),
    )
    return particles, info
