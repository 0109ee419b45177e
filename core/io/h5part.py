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

import contextlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from flecsph.core.io import _validate as v
from flecsph.core.io._files import (
    DataFileError,
    OutputError,
    check_attr_value,
    escape,
    output_errors,
    plain_attr,
    put_field,
    quoted,
    remove_stale_temps,
    write_hdf5_atomic,
)
from flecsph.core.particles import Particles

__all__ = [
    "SnapshotWriter",
    "SnapshotInfo",
    "read_snapshot",
    "list_steps",
    "H_CONVENTION",
    "DataFileError",
    "OutputError",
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
            with v.open_hdf5(p, "step file") as f, v.guard(escape(p)):
                groups = [k for k in f if _STEP_RE.match(k)]
        except DataFileError as exc:
            raise DataFileError(f"existing step file {exc}") from None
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

    Errors: an ``OSError`` while writing a step file or the index (disk full,
    read-only file system, no permission), also while clearing old output
    here, is an :class:`~flecsph.core.io._files.OutputError` naming the file
    and the errno; the step's temporary file is then removed and every
    earlier snapshot and the index are untouched (the writer can go on: the
    failed snapshot's number is used by the next :meth:`write`).  HDF5 never
    meets the write error (see :mod:`flecsph.core.io._files`), so a full
    disk cannot crash the process.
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

        with output_errors(self.prefix.parent, "create"):
            self.prefix.parent.mkdir(parents=True, exist_ok=True)
        base = self.prefix.name
        with output_errors(self.prefix.parent, "clear temporary files in"):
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
                with output_errors(existing[n][0], "remove"):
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
                with output_errors(self.index_path, "remove"):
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
            with v.open_hdf5(p, "step file") as fh, v.guard(f"existing step file {escape(p)}"):
                it = fh[group].attrs.get("iteration")
                it = None if it is None else int(plain_attr(it))
            if it is None or it > iteration:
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
        padding = self._padding

        def build(f):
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
            for ds in padding:
                g.create_dataset(ds, data=np.zeros(particles.n))

        estimate = sum(a.nbytes for a in particles.fields.values()) + 8 * particles.n * len(padding)
        write_hdf5_atomic(final, build, fsync=self.fsync, estimate=estimate)
        self._steps[n] = (final, group)
        self._next = n + 1
        if not self.separate_iterations:
            self._write_index()
        return final

    def _write_index(self) -> None:
        def build(f):
            _write_attrs(f.attrs, self._file_attrs)
            for n in sorted(self._steps):
                path, group = self._steps[n]
                f[_step_name(n)] = h5py.ExternalLink(path.name, "/" + group)

        write_hdf5_atomic(self.index_path, build, fsync=self.fsync, estimate=100 * len(self._steps))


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
    return v.open_hdf5(path, "snapshot file")


def _step_numbers(f: h5py.File) -> list[int]:
    with v.guard(escape(f.filename)):
        names = list(f.keys())
    return sorted(int(m.group(1)) for m in map(_STEP_RE.match, names) if m)


def list_steps(path) -> list[int]:
    """The numbers n of the groups ``Step#n`` in an H5part file, in order."""
    with _open(path) as f:
        return _step_numbers(f)


def _choose_step(path, steps: list[int], step: int) -> int:
    path = escape(path)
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


def _open_group(f: h5py.File, path: Path, n: int, allow_external: bool, stack: list):
    """The group ``Step#n``: a hard group of ``f``, or -- in an index -- the group of
    the step file its external link names (opened here, checked like any file;
    appended to ``stack`` for closing).  Other external links only if allowed."""
    name = _step_name(n)
    where = f"{escape(path)} {name}"
    with v.guard(where):
        link = v.link_of(f, name)
    if isinstance(link, h5py.ExternalLink) and v.is_own_step_link(path, link):
        target = path.parent / link.filename
        shown = f"{escape(link.filename)}:{escape(link.path)}"
        if not target.exists():
            raise DataFileError(f"{where} links to {shown}, which cannot be opened "
                                "(step file missing or moved apart from the index?)")
        try:
            tf = v.open_hdf5(target, "step file")
        except DataFileError as exc:
            raise DataFileError(f"{where} links to {shown}, which cannot be read: {exc}") from None
        stack.append(tf)
        g = v.get_member(tf, link.path.lstrip("/"), f"{where} ({escape(link.filename)})",
                         allow_external=allow_external, kind=h5py.Group)
        if g is None:
            raise DataFileError(f"{where} links to {shown}, which has no group {quoted(link.path)}")
        return g, f"{where} ({escape(link.filename)})"
    if isinstance(link, h5py.ExternalLink) and not allow_external:
        raise DataFileError(
            f"{where} is an external link to {quoted(link.filename)}:{quoted(link.path)}, not to a step "
            "file of this prefix beside the index; refused (set input.allow_external = yes to follow it)")
    g = v.get_member(f, name, escape(path), allow_external=allow_external, kind=h5py.Group)
    if g is None:
        raise DataFileError(f"{where}: no such group")
    return g, where


def _flecsph_layout(g: h5py.Group, dim: int, where: str) -> dict[str, str | list[str]]:
    """Layout of a file without ``flecsph_layout``: FleCSPH's names, then every
    other dataset whose name can be a field as a scalar field of its own name."""
    layout: dict[str, str | list[str]] = {}
    for name, prefix in VECTOR_DATASETS.items():
        layout[name] = [prefix + ax for ax in AXES[:dim]]
    layout.update(SCALAR_DATASETS)
    # FleCSPH pads vectors to 3 components: the padding is not a field
    known = {prefix + ax for prefix in VECTOR_DATASETS.values() for ax in AXES}
    known.update(SCALAR_DATASETS.values())
    with v.guard(where):
        names = list(g.keys())
    for name in names:
        if name not in known:
            if not v.valid_field_name(name):
                raise DataFileError(f"{where}: dataset {quoted(name)}: not a valid field name")
            layout[name] = name
    return layout


def _check_layout(layout, where: str, dim: int) -> dict:
    """The ``flecsph_layout`` attribute: field -> dataset name, or list of dim names for vectors."""
    if not isinstance(layout, dict) or not layout:
        raise DataFileError(f"{where}: attribute {LAYOUT_ATTR} is not a mapping of fields to datasets")
    for name, entry in layout.items():
        if not v.valid_field_name(name):
            raise DataFileError(f"{where}: attribute {LAYOUT_ATTR}: {quoted(name)} is not a valid field name")
        vector = name in VECTOR_DATASETS or isinstance(entry, list)
        if name in SCALAR_DATASETS and not isinstance(entry, str):
            raise DataFileError(f"{where}: attribute {LAYOUT_ATTR}: field {quoted(name)} must name one dataset")
        if vector:
            if not (isinstance(entry, list) and len(entry) == dim and all(isinstance(e, str) and e for e in entry)):
                raise DataFileError(f"{where}: attribute {LAYOUT_ATTR}: field {quoted(name)} must name "
                                    f"{dim} datasets, one per axis")
        elif not (isinstance(entry, str) and entry):
            raise DataFileError(f"{where}: attribute {LAYOUT_ATTR}: field {quoted(name)} must name a dataset")
    if "x" not in layout:
        raise DataFileError(f"{where}: attribute {LAYOUT_ATTR} has no positions 'x'")
    return layout


def _dimension(path, file_attrs: dict, g: h5py.Group, dim: int | None) -> int:
    path = escape(path)
    found = file_attrs.get("dimension")
    if found is not None:
        if isinstance(found, float) and found == int(found):
            found = int(found)
        if isinstance(found, bool) or not isinstance(found, int):
            raise DataFileError(f"{path}: file attribute 'dimension' = {escape(repr(found))[:80]} is not an integer")
        if found not in (1, 2, 3):
            raise DataFileError(f"{path}: file attribute 'dimension' = {found}, expected 1, 2 or 3")
        if dim is not None and dim != found:
            raise DataFileError(f"{path}: the file is {found}D, {dim}D was asked for")
        return found
    if dim is not None:
        return dim
    # no attribute: as many dimensions as coordinate datasets (FleCSPH pads to 3)
    with v.guard(path):
        return max(1, sum(v.link_of(g, ax) is not None for ax in AXES))


_FLOAT_FIELDS = set(VECTOR_DATASETS) | (set(SCALAR_DATASETS) - {"id"})


def read_snapshot(path, step: int = -1, *, dim: int | None = None, check_finite: bool = True,
                  allow_external: bool = False):
    """Read one snapshot: ``(Particles, SnapshotInfo)``.

    ``read_snapshot(path, step=-1, *, dim=None, check_finite=True, allow_external=False)``

    ``step`` is the n of ``Step#n``; negative values count from the last
    step (``-1``, the default, is the last).  ``dim`` is needed only for a
    file without the ``dimension`` attribute (otherwise it is inferred from
    the coordinate datasets present).

    Everything is checked before use, and every problem raises
    :class:`DataFileError` (a ``ValueError``) with a one-line message naming
    the file, the step, the dataset and, for bad values, the particle ids
    (names from the file escaped): a missing or irregular file (FIFO,
    directory, empty), not HDF5, damaged HDF5, no such step; the header
    (``dimension`` 1-3, ``flecsph_layout``, ``time``/``timestep`` finite
    numbers, ``iteration`` an integer, ``box_lo``/``box_hi``); every dataset's
    link (soft links must resolve inside the file), storage, dtype (numbers;
    ids integers) and shape ``(N,)``, before it is read; 0 < N < 2^31 and the
    memory the read needs; ``nparticles``, if the step declares it, equal to
    N; ids unique and non-negative; with ``check_finite`` (the default)
    every float field finite (``check_finite=False`` reads the snapshot of a
    failed run as it is).

    ``allow_external`` (``input.allow_external``): HDF5 external links,
    external raw storage and virtual datasets are refused unless it is true,
    except the index's own links to the step files of its prefix in its
    folder.

    Fields absent from the file keep the default of :class:`Particles`
    (zeros; ids 0..N-1) and their dataset names are listed in
    ``info.missing`` (``"u"`` if there is no internal energy: the reader does
    not invent one; the driver decides), as are absent step attributes
    (``"attribute time"``, ...).  Positions are required.
    """
    path = Path(path)
    stack: list = []
    f = _open(path)
    try:
        return _read_snapshot(f, path, step, dim, check_finite, allow_external, stack)
    finally:
        for other in reversed(stack):
            with contextlib.suppress(Exception):
                other.close()
        with contextlib.suppress(Exception):
            f.close()


def _read_snapshot(f, path, step, dim, check_finite, allow_external, stack):
    n = _choose_step(path, _step_numbers(f), step)
    g, where = _open_group(f, path, n, allow_external, stack)
    file_attrs = v.read_attrs(f, escape(path), required=("dimension",))
    step_attrs = v.read_attrs(g, where, required=STEP_ATTRS)
    ndim = _dimension(path, file_attrs, g, dim)
    v.check_box(f"{escape(path)}: file attribute", file_attrs, ndim)
    missing: list[str] = []
    if LAYOUT_ATTR in step_attrs:
        raw = step_attrs[LAYOUT_ATTR]
        try:
            layout = json.loads(raw)
        except (TypeError, ValueError) as exc:
            raise DataFileError(f"{where}: attribute {LAYOUT_ATTR} is not valid JSON ({exc})") from None
        layout = _check_layout(layout, where, ndim)
    else:
        layout = _flecsph_layout(g, ndim, where)
    if "u" not in layout:  # a layout that leaves u out: the run must know u was not read
        missing.append("u")

    # the datasets, checked before anything is read
    datasets: dict[str, list] = {}
    count = None
    for name, entry in layout.items():
        names = [entry] if isinstance(entry, str) else list(entry)
        objs = [v.get_member(g, ds, where, allow_external=allow_external, kind=h5py.Dataset) for ds in names]
        absent = [ds for ds, obj in zip(names, objs) if obj is None]
        if absent:
            if name == "x":
                raise DataFileError(f"{where}: dataset {quoted(absent[0])} of field {quoted(name)} is missing")
            missing.extend(absent)
            continue
        expect = "int" if name == "id" else "float" if name in _FLOAT_FIELDS else "any"
        for ds, obj in zip(names, objs):
            v.check_storage(obj, where, ds, allow_external=allow_external)
            v.check_dtype(obj, where, ds, expect)
            with v.guard(where, f"dataset {quoted(ds)}"):
                shape = obj.shape
            if shape is None or len(shape) != 1:
                raise DataFileError(f"{where}: dataset {quoted(ds)} has shape {shape}, expected (N,)")
            if count is None:  # the first is x's first axis
                count = v.check_count(f"{where}: dataset {quoted(ds)}", shape[0])
            elif shape != (count,):
                raise DataFileError(f"{where}: dataset {quoted(ds)} has shape {shape}, expected ({count},)")
        datasets[name] = objs
    declared = step_attrs.get("nparticles")
    if declared is not None and v.number(where, "nparticles", declared, int) != count:
        raise DataFileError(f"{where}: attribute 'nparticles' = {declared} but the datasets hold {count} particles")
    ncols = sum(len(objs) for objs in datasets.values()) + 10 * (ndim + 1)
    v.check_memory(where, 2 * 8 * count * ncols, count)

    particles = Particles(count, ndim)
    ids = particles.id
    if "id" in datasets:  # first: the other checks name particles by id
        ids = v.check_ids(where, layout["id"], v.read_dataset(datasets["id"][0], where, layout["id"]))
    data = {"id": ids} if "id" in datasets else {}
    for name, objs in datasets.items():
        if name == "id":
            continue
        entry = layout[name]
        names = [entry] if isinstance(entry, str) else list(entry)
        columns = []
        for ds, obj in zip(names, objs):
            col = v.read_dataset(obj, where, ds)
            if name in _FLOAT_FIELDS:
                col = col.astype(np.float64, copy=False)
            if check_finite:
                v.check_finite(where, ds, col, ids)
            columns.append(col)
        data[name] = columns[0] if isinstance(entry, str) else np.column_stack(columns)
    for name, arr in data.items():
        put_field(particles, name, arr, where)

    def attr(key, default, kind):
        if key in step_attrs:
            return v.number(where, key, step_attrs[key], kind)
        missing.append(f"attribute {key}")
        return default

    if "time" in step_attrs:
        time = v.number(where, "time", step_attrs["time"])
    elif "TimeValue" in step_attrs:
        time = v.number(where, "TimeValue", step_attrs["TimeValue"])
    else:
        missing.append("attribute time")
        time = 0.0
    snapshot = v.number(where, "snapshot", step_attrs["snapshot"], int) if "snapshot" in step_attrs else n
    info = SnapshotInfo(
        path=path,
        step=n,
        snapshot=snapshot,
        time=time,
        iteration=attr("iteration", 0, int),
        timestep=attr("timestep", 0.0, float),
        dimension=ndim,
        attrs=file_attrs,
        step_attrs=step_attrs,
        missing=tuple(missing),
    )
    return particles, info
