"""Gadget-4 style HDF5 snapshots (Springel et al. 2021, MNRAS 506, 2871; the
Gadget-4 user guide, "Snapshot file format", HDF5 variant).

One file, the gas as ``PartType0`` (the only type flecsph has):

===================  ==========================================  ==============
dataset              flecsph field                               Gadget-4 option
===================  ==========================================  ==============
``Coordinates``      x, (N, 3) (1D/2D runs padded with zeros)
``Velocities``       v, (N, 3)
``Masses``           m (``MassTable[0] = 0``: per-particle masses)
``ParticleIDs``      id (uint64)
``Density``          rho
``InternalEnergy``   u (specific)
``SmoothingLength``  h, the kernel's support radius, which is
                     Gadget's convention (W = 0 for r >= h)
``Pressure``         P                                           OUTPUT_PRESSURE
``Acceleration``     a, (N, 3)                                   OUTPUT_ACCELERATION
===================  ==========================================  ==============

``Header`` holds ``NumPart_ThisFile``, ``NumPart_Total`` (and Gadget-2/3's
``NumPart_Total_HighWord``), ``MassTable``, ``Time``, ``Redshift`` = 0,
``BoxSize``, ``NumFilesPerSnapshot`` = 1, plus ``flecsph_kernel``;
``Parameters`` the units (1 cm, 1 g, 1 cm/s: flecsph's code units) and
``ComovingIntegrationOn`` = 0; ``Config`` ``NTYPES`` = 6 and
``DOUBLEPRECISION`` when written in float64.

Gadget's box is ``[0, BoxSize)**3``.  ``BoxSize`` is the largest edge of the
recorded box (or of the particles' extent); a box or particles below 0 are
refused unless ``shift_to_origin = yes`` moves them by ``-lo`` (recorded as
``Header/flecsph_shift``).  yt reads the file with ``yt.load(path)`` (its
Gadget HDF5 frontend; code units as written).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import Field

from flecsph.core.component import Params
from flecsph.core.errors import FlecsphError
from flecsph.plugins.formats.base import Format

NTYPES = 6


class Gadget4Params(Params):
    double_precision: bool = Field(True, description="Write float64 (Gadget's DOUBLEPRECISION); no: float32.")
    shift_to_origin: bool = Field(
        False, description="Shift positions by -box_lo so the box starts at 0, as Gadget's does.")


class Gadget4(Format):
    """Gadget-4 style HDF5 (PartType0 gas): yt's Gadget frontend, pynbody, SWIFT tools."""

    name = "gadget4"
    summary = "Gadget-4 style HDF5 snapshot (PartType0), read by yt's Gadget frontend"
    citation = "Springel, Pakmor, Zier & Reinecke 2021, MNRAS 506, 2871 (Gadget-4)"
    suffix = ".hdf5"
    readable = True
    Params = Gadget4Params

    def write(self, snapshot, path) -> list[Path]:
        import h5py

        from flecsph.core.io._files import atomic_path

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        dim, n = snapshot.dimension, snapshot.n
        ftype = np.float64 if self.params.double_precision else np.float32
        pos = np.zeros((n, 3))
        pos[:, :dim] = snapshot["x"]
        if snapshot.box is not None:
            lo, hi = np.asarray(snapshot.box[0], float), np.asarray(snapshot.box[1], float)
        else:
            lo, hi = pos[:, :dim].min(axis=0), pos[:, :dim].max(axis=0)
        shift = np.zeros(3)
        if self.params.shift_to_origin:
            shift[:dim] = -lo
            pos += shift
            lo, hi = lo + shift[:dim], hi + shift[:dim]
        if np.any(lo < 0) or np.any(pos < 0):
            raise FlecsphError(
                f"gadget4: {snapshot.path} spans {_span(lo, hi)}; Gadget's box starts at 0: "
                "export with --option shift_to_origin=yes"
            )
        box_size = float(max(np.max(hi), np.max(pos)))

        def vec(name):
            out = np.zeros((n, 3))
            out[:, :dim] = snapshot[name]
            return out.astype(ftype)

        counts = np.zeros(NTYPES, dtype=np.uint64)
        counts[0] = n
        with atomic_path(path) as tmp:
            with h5py.File(tmp, "w") as f:
                hdr = f.create_group("Header")
                hdr.attrs["NumPart_ThisFile"] = counts
                hdr.attrs["NumPart_Total"] = counts
                hdr.attrs["NumPart_Total_HighWord"] = np.zeros(NTYPES, dtype=np.uint32)
                hdr.attrs["MassTable"] = np.zeros(NTYPES)
                hdr.attrs["Time"] = float(snapshot.time)
                hdr.attrs["Redshift"] = 0.0
                hdr.attrs["BoxSize"] = box_size
                hdr.attrs["NumFilesPerSnapshot"] = np.int32(1)
                hdr.attrs["flecsph_kernel"] = snapshot.kernel or ""
                hdr.attrs["flecsph_dimension"] = np.int32(dim)
                hdr.attrs["flecsph_shift"] = shift
                par = f.create_group("Parameters")
                for key, value in (("UnitLength_in_cm", 1.0), ("UnitMass_in_g", 1.0),
                                   ("UnitVelocity_in_cm_per_s", 1.0), ("ComovingIntegrationOn", 0),
                                   ("Omega0", 0.0), ("OmegaLambda", 0.0), ("HubbleParam", 1.0)):
                    par.attrs[key] = value
                cfg = f.create_group("Config")
                cfg.attrs["NTYPES"] = np.int32(NTYPES)
                if self.params.double_precision:
                    cfg.attrs["DOUBLEPRECISION"] = np.int32(1)
                g = f.create_group("PartType0")
                g["Coordinates"] = pos.astype(ftype)
                g["Velocities"] = vec("v")
                g["Masses"] = np.asarray(snapshot["m"], dtype=ftype)
                ids = np.asarray(snapshot["id"])
                g["ParticleIDs"] = ids.astype(np.uint64) if ids.min(initial=0) >= 0 else ids
                for ds, name in (("Density", "rho"), ("InternalEnergy", "u"),
                                 ("SmoothingLength", "h"), ("Pressure", "P")):
                    g[ds] = np.asarray(snapshot[name], dtype=ftype)
                if "a" in snapshot.fields:
                    g["Acceleration"] = vec("a")
        return [path]

    def read(self, path):
        import h5py

        from flecsph.core.io.snapshot import Snapshot

        path = Path(path)
        with h5py.File(path, "r") as f:
            hdr = dict(f["Header"].attrs)
            g = f["PartType0"]
            dim = int(hdr.get("flecsph_dimension", 3))
            shift = np.asarray(hdr.get("flecsph_shift", np.zeros(3)), float)
            fields = {"x": (g["Coordinates"][()] - shift)[:, :dim].astype(float),
                      "v": g["Velocities"][()][:, :dim].astype(float),
                      "m": g["Masses"][()].astype(float), "id": g["ParticleIDs"][()].astype(np.int64)}
            for ds, name in (("Density", "rho"), ("InternalEnergy", "u"),
                             ("SmoothingLength", "h"), ("Pressure", "P")):
                if ds in g:
                    fields[name] = g[ds][()].astype(float)
            if "Acceleration" in g:
                fields["a"] = g["Acceleration"][()][:, :dim].astype(float)
        kernel = hdr.get("flecsph_kernel")
        kernel = kernel.decode() if isinstance(kernel, bytes) else kernel
        return Snapshot(path=path, step=0, time=float(hdr["Time"]), iteration=0, timestep=0.0,
                        dimension=dim, fields=fields, kernel=kernel or None,
                        h_convention="support radius (Gadget's SmoothingLength)")


def _span(lo, hi) -> str:
    return ", ".join(f"{ax} in [{a:g}, {b:g}]" for ax, a, b in zip("xyz", lo, hi))
