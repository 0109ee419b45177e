"""A yt frontend for flecsph's H5part snapshots: ``yt.load("run.h5part")``.

flecsph registers this module in yt's entry-point group ``yt.frontends``
(``pyproject.toml``), which ``yt.load`` imports before it identifies a file
(yt >= 4.2), so after ``pip install flecsph`` nothing else is needed::

    import yt
    ds = yt.load("sedov_3d.h5part")                 # the index: its last step
    ds = yt.load("sedov_3d.h5part", step=0)         # the first step
    ds = yt.load("sedov_3d_00004.h5part")           # one step file
    ts = yt.load("sedov_3d_*.h5part")               # a yt DatasetSeries (yt's glob)
    ts = flecsph.yt_frontend.load_series("sedov_3d.h5part")   # the steps the index lists
    yt.ProjectionPlot(ds, "z", ("gas", "density"))

With an older yt, ``import flecsph.yt_frontend`` first registers the frontend
by hand.

What yt sees
------------
- one SPH particle type ``io`` with the on-disk fields ``Coordinates``,
  ``Velocities``, ``Accelerations``, ``Masses``, ``Density``,
  ``SmoothingLength``, ``InternalEnergy``, ``Pressure``, ``SoundSpeed``,
  ``ParticleIDs`` and every extra field under its flecsph name; yt's names
  (``particle_position``, ``particle_mass``, ``density``,
  ``smoothing_length``, ``specific_thermal_energy``, ``pressure``...) are
  aliases, and the ``gas`` fields are smoothed from ``io``.
- **Smoothing lengths**: yt's ``smoothing_length`` is the kernel's support
  radius (its kernels, ``yt/geometry/particle_deposit.pxd``, vanish at
  ``q = r/h = 1``: the cubic spline's constant is ``8/pi``), which is
  flecsph's ``h``: it is passed unchanged.
- **Kernel**: ``ds.kernel_name`` is yt's name for the run's kernel
  (:data:`YT_KERNELS`: cubic_spline -> ``cubic``, quintic_spline ->
  ``quintic``, wendland_c2/c4/c6 -> ``wendland2/4/6``); a flecsph kernel yt
  does not have (gaussian, super_gaussian, sinc) falls back to ``wendland4``
  with a warning; ``kernel_name=`` overrides.
- **Units**: flecsph runs in code units.  ``code_length``, ``code_mass`` and
  ``code_time`` are taken from file attributes ``length_unit``,
  ``mass_unit``, ``time_unit`` (CGS values) when a run records them; else a
  run with ``gravity.G`` = 6.674e-8 is CGS (1 cm, 1 g, 1 s); else the code
  units are the dimensionless units of the run, shown by yt as 1 cm, 1 g and
  1 s (``units_override=`` gives them a physical meaning).
- **Domain**: the recorded box (periodic runs; periodicity from
  ``boundary.periodic_x/y/z``), else the particles' bounding box widened by
  the largest ``h``.
- **Dimensions**: yt's SPH smoothing is three-dimensional.  1D and 2D runs
  load with ``z`` (and ``y``) = 0 and their particle fields exact; their
  smoothed ``gas`` fields use 3D kernels and are not the run's 2D fields.

yt writes its particle index cache (``<file>.index*.ewah``) beside the
file, as it does for Gadget; ``index_filename=`` puts it elsewhere.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
from yt.data_objects.static_output import ParticleFile
from yt.frontends.sph.data_structures import SPHDataset, SPHParticleIndex
from yt.frontends.sph.fields import SPHFieldInfo
from yt.frontends.sph.io import IOHandlerSPH
from yt.utilities.on_demand_imports import _h5py as h5py

__all__ = ["FlecsphDataset", "FlecsphFieldInfo", "IOHandlerFlecsph", "load_series", "YT_KERNELS"]

#: flecsph kernel -> yt's kernel_name (the same function of r / h, h the support).
YT_KERNELS = {
    "cubic_spline": "cubic",
    "quintic_spline": "quintic",
    "wendland_c2": "wendland2",
    "wendland_c4": "wendland4",
    "wendland_c6": "wendland6",
}
FALLBACK_KERNEL = "wendland4"
PTYPE = "io"

#: flecsph field -> yt on-disk field name
DISK_NAMES = {
    "x": "Coordinates",
    "v": "Velocities",
    "a": "Accelerations",
    "m": "Masses",
    "rho": "Density",
    "h": "SmoothingLength",
    "u": "InternalEnergy",
    "P": "Pressure",
    "c": "SoundSpeed",
    "id": "ParticleIDs",
}
CGS_G = 6.674e-8


def _decode(value):
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.ndarray) and value.shape == ():
        return value[()]
    return value


def _step_groups(f) -> list[int]:
    out = []
    for key in f.keys():
        if key.startswith("Step#") and key[5:].isdigit():
            out.append(int(key[5:]))
    return sorted(out)


def _layout(g, dim: int) -> dict:
    """flecsph field -> dataset name(s) of one Step# group."""
    if "flecsph_layout" in g.attrs:
        return json.loads(_decode(g.attrs["flecsph_layout"]))
    from flecsph.core.io.h5part import _flecsph_layout

    return {k: v for k, v in _flecsph_layout(g, dim).items()
            if all(ds in g for ds in ([v] if isinstance(v, str) else v))}


def _read(g, entry, si=None, ei=None, width=None):
    """One field from its dataset(s); vectors as (N, width) padded with zeros."""
    if isinstance(entry, str):
        return np.asarray(g[entry][si:ei])
    cols = [np.asarray(g[ds][si:ei], dtype="float64") for ds in entry]
    width = width or len(cols)
    out = np.zeros((len(cols[0]), width))
    for k, col in enumerate(cols):
        out[:, k] = col
    return out


class FlecsphParticleFile(ParticleFile):
    pass


class FlecsphFieldInfo(SPHFieldInfo):
    known_particle_fields = SPHFieldInfo.known_particle_fields + (
        ("Pressure", ("code_pressure", ["pressure"], None)),
        ("SoundSpeed", ("code_velocity", ["sound_speed"], None)),
        ("Accelerations", ("code_length / code_time**2", ["particle_acceleration"], None)),
    )


class FlecsphDataset(SPHDataset):
    """One step of a flecsph (or FleCSPH) H5part file as a yt SPH dataset."""

    _load_requirements = ["h5py"]
    _index_class = SPHParticleIndex
    _field_info_class = FlecsphFieldInfo
    _file_class = FlecsphParticleFile
    _particle_mass_name = "Masses"
    _particle_coordinates_name = "Coordinates"
    _particle_velocity_name = "Velocities"
    _sph_ptypes = (PTYPE,)
    _suffix = ".h5part"

    def __init__(
        self,
        filename,
        dataset_type="flecsph",
        step=-1,
        units_override=None,
        unit_system="cgs",
        index_order=None,
        index_filename=None,
        kdtree_filename=None,
        kernel_name=None,
        default_species_fields=None,
    ):
        self._requested_step = int(step)
        with h5py.File(filename, mode="r") as f:
            self.flecsph_kernel = _decode(f.attrs.get("kernel", "")) or None
        if kernel_name is None:
            kernel_name = YT_KERNELS.get(self.flecsph_kernel)
            if kernel_name is None:
                if self.flecsph_kernel is not None:
                    warnings.warn(
                        f"{filename}: yt has no {self.flecsph_kernel!r} kernel; its SPH smoothing "
                        f"uses {FALLBACK_KERNEL!r} (kernel_name= to choose another)",
                        stacklevel=2,
                    )
                kernel_name = FALLBACK_KERNEL
        super().__init__(
            filename,
            dataset_type=dataset_type,
            units_override=units_override,
            unit_system=unit_system,
            index_order=index_order,
            index_filename=index_filename,
            kdtree_filename=kdtree_filename,
            kernel_name=kernel_name,
            default_species_fields=default_species_fields,
        )
        self.refine_by = 1

    # -- the file --------------------------------------------------------
    def _parse_parameter_file(self):
        from flecsph.core.io.h5part import _choose_step
        from flecsph.core.io.snapshot import parse_parameters

        with h5py.File(self.parameter_filename, mode="r") as f:
            n = _choose_step(self.parameter_filename, _step_groups(f), self._requested_step)
            self.step_group = f"Step#{n}"
            g = f[self.step_group]
            file_attrs = {k: _decode(v) for k, v in f.attrs.items()}
            step_attrs = {k: _decode(v) for k, v in g.attrs.items()}
            dim = file_attrs.get("dimension")
            dim = int(dim) if dim is not None else max(1, sum(ax in g for ax in "xyz"))
            layout = _layout(g, dim)
            x = _read(g, layout["x"], width=3)
            h = np.asarray(g[layout["h"]][()], dtype="float64") if "h" in layout else np.zeros(len(x))
        self.flecsph_dimension = dim
        self.flecsph_layout = layout
        self.step = n
        config = parse_parameters(file_attrs.get("config", ""))
        self.parameters = {**config, **{f"attr:{k}": v for k, v in file_attrs.items() if k != "config"},
                           **{f"step:{k}": v for k, v in step_attrs.items()}}
        self.dimensionality = 3
        periodic = [config.get(f"boundary.periodic_{ax}", "no").lower() in ("yes", "true", "1")
                    for ax in "xyz"]
        left, right = np.zeros(3), np.zeros(3)
        hmax = float(h.max()) if h.size else 0.0
        if "box_lo" in file_attrs and "box_hi" in file_attrs:
            lo = np.atleast_1d(np.asarray(file_attrs["box_lo"], dtype=float))
            hi = np.atleast_1d(np.asarray(file_attrs["box_hi"], dtype=float))
        else:
            lo, hi = x[:, :dim].min(axis=0) - hmax, x[:, :dim].max(axis=0) + hmax
            periodic = [False] * 3
        left[:dim], right[:dim] = lo[:dim], hi[:dim]
        pad = max(hmax, 1e-3 * float(np.max(right[:dim] - left[:dim])) or 1.0)
        left[dim:], right[dim:] = -pad, pad
        self.domain_left_edge, self.domain_right_edge = left, right
        self.domain_dimensions = np.ones(3, "int32")
        self._periodicity = tuple(bool(p) and d < dim for d, p in enumerate(periodic))
        time = step_attrs.get("time", step_attrs.get("TimeValue", 0.0))
        self.current_time = float(time)
        self.cosmological_simulation = 0
        self.current_redshift = self.omega_lambda = self.omega_matter = self.hubble_constant = 0.0
        self.file_count = 1
        self.filename_template = self.parameter_filename
        self.unique_identifier = f"{os.stat(self.parameter_filename).st_mtime_ns}:{n}"
        self._file_attrs = file_attrs

    def _set_code_unit_attributes(self):
        attrs = self._file_attrs
        recorded = {k: attrs[k] for k in ("length_unit", "mass_unit", "time_unit") if k in attrs}
        G = float(self.parameters.get("gravity.G", 1.0))
        self.flecsph_units = "recorded" if recorded else ("cgs" if abs(G / CGS_G - 1) < 1e-3 else "code")
        self.length_unit = self.quan(float(recorded.get("length_unit", 1.0)), "cm")
        self.mass_unit = self.quan(float(recorded.get("mass_unit", 1.0)), "g")
        self.time_unit = self.quan(float(recorded.get("time_unit", 1.0)), "s")
        self.velocity_unit = self.length_unit / self.time_unit

    @classmethod
    def _is_valid(cls, filename, *args, **kwargs) -> bool:
        if cls._missing_load_requirements():
            return False
        if not str(filename).endswith(".h5part"):
            return False
        try:
            with h5py.File(filename, mode="r") as f:
                steps = _step_groups(f)
                return bool(steps) and "x" in f[f"Step#{steps[-1]}"]
        except Exception:  # noqa: BLE001 - not HDF5, a dangling link, ...
            return False

    def __str__(self):
        return f"{Path(self.parameter_filename).name}[{self.step_group}]"


class IOHandlerFlecsph(IOHandlerSPH):
    _dataset_type = "flecsph"

    def _group(self, f):
        return f[self.ds.step_group]

    def _read_particle_coords(self, chunks, ptf):
        for data_file in self._sorted_chunk_iterator(chunks):
            pos, hsml = self._coords_and_h(data_file)
            yield PTYPE, (pos[:, 0], pos[:, 1], pos[:, 2]), hsml

    def _coords_and_h(self, data_file):
        si, ei = data_file.start, data_file.end
        layout = self.ds.flecsph_layout
        with h5py.File(data_file.filename, mode="r") as f:
            g = self._group(f)
            pos = _read(g, layout["x"], si, ei, width=3)
            hsml = np.asarray(g[layout["h"]][si:ei], dtype="float64")
        return pos, hsml

    def _yield_coordinates(self, data_file, needed_ptype=None):
        if needed_ptype not in (None, PTYPE):
            return
        pos, _ = self._coords_and_h(data_file)
        yield PTYPE, pos

    def _get_smoothing_length(self, data_file, pdtype=None, pshape=None):
        return self._coords_and_h(data_file)[1]

    def _read_particle_data_file(self, data_file, ptf, selector=None):
        out = {}
        si, ei = data_file.start, data_file.end
        layout = self.ds.flecsph_layout
        disk = {DISK_NAMES.get(k, k): k for k in layout}
        with h5py.File(data_file.filename, mode="r") as f:
            g = self._group(f)
            mask = None
            if selector is not None:
                pos = _read(g, layout["x"], si, ei, width=3)
                hsml = np.asarray(g[layout["h"]][si:ei], dtype="float64")
                mask = selector.select_points(pos[:, 0], pos[:, 1], pos[:, 2], hsml)
                if mask is None:
                    return out
            for ptype, fields in sorted(ptf.items()):
                for name in fields:
                    key = disk.get(name, "m" if name == "Mass" else None)
                    entry = layout[key]
                    data = _read(g, entry, si, ei, width=None if isinstance(entry, str) else 3)
                    if mask is not None:
                        data = data[mask, ...]
                    out[ptype, name] = data.astype("float64", copy=False) if key != "id" else data
        return out

    def _count_particles(self, data_file):
        with h5py.File(data_file.filename, mode="r") as f:
            g = self._group(f)
            first = self.ds.flecsph_layout["x"][0]
            n = int(g[first].shape[0])
        si, ei = data_file.start, data_file.end
        if None not in (si, ei):
            n = int(np.clip(n - si, 0, ei - si))
        return {PTYPE: n}

    def _identify_fields(self, data_file):
        fields = []
        for key, entry in self.ds.flecsph_layout.items():
            name = DISK_NAMES.get(key, key)
            if not isinstance(entry, str):
                self._vector_fields[name] = 3
            fields.append((PTYPE, name))
        return fields, {}


def load_series(path, **kwargs):
    """A yt ``DatasetSeries`` of every step an H5part file lists, in order
    (``kwargs`` go to each :class:`FlecsphDataset`)."""
    from yt.data_objects.time_series import DatasetSeries

    with h5py.File(path, mode="r") as f:
        steps = _step_groups(f)
    return DatasetSeries([FlecsphDataset(str(path), step=n, **kwargs) for n in steps])
