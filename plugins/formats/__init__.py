"""The built-in snapshot file formats (slot ``format``): ``flecsph export``.

==========  ==================================================  =========
kind        what                                                reads
==========  ==================================================  =========
``csv``     one row per particle, one column per H5part name    yes
``gadget4`` Gadget-4 HDF5 snapshot (``PartType0``): yt, ...     yes
``h5part``  flecsph's own H5part (a copy of one step)           yes
``vtk``     VTK XML UnstructuredGrid ``.vtu`` of vertices, a    yes
            ``.pvd`` time series: ParaView, VisIt
==========  ==================================================  =========

They register through the hook ``flecsph_register_formats`` and the entry
point ``formats = "flecsph.plugins.formats"``, as a third-party format would
(:mod:`.base`).  Importing this package imports neither numba nor h5py.
"""

from __future__ import annotations

from flecsph.core.hooks import hookimpl
from flecsph.plugins.formats.base import Format
from flecsph.plugins.formats.csv_table import CSV
from flecsph.plugins.formats.gadget4 import Gadget4
from flecsph.plugins.formats.h5part_copy import H5Part
from flecsph.plugins.formats.vtk import VTK

__all__ = ["BUILTIN_FORMATS", "Format", "CSV", "Gadget4", "H5Part", "VTK", "flecsph_register_formats"]

BUILTIN_FORMATS = (CSV, Gadget4, H5Part, VTK)


@hookimpl
def flecsph_register_formats(register):
    """Register the built-in formats (see the table in the module docstring)."""
    for cls in BUILTIN_FORMATS:
        register(cls)
