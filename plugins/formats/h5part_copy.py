"""flecsph's own H5part layout (:mod:`flecsph.core.io.h5part`): one step
copied to a file of its own (``<stem>.h5part`` index plus ``<stem>_00000.h5part``),
with the file attributes (kernel, box, configuration) of the original."""

from __future__ import annotations

from pathlib import Path

from flecsph.core.component import Params
from flecsph.plugins.formats.base import Format


class H5Part(Format):
    """flecsph's H5part snapshots (ParaView's H5PartReader, flecsph, FleCSPH)."""

    name = "h5part"
    summary = "flecsph H5part (the run's own format): one step as a file of its own"
    suffix = ".h5part"
    readable = True
    Params = Params

    def write(self, snapshot, path) -> list[Path]:
        from flecsph.core.io._files import put_field
        from flecsph.core.io.h5part import SnapshotWriter
        from flecsph.core.particles import Particles

        attrs = {k: v for k, v in snapshot.attrs.items()
                 if k not in ("dimension",) and v is not None}
        p = Particles(snapshot.n, snapshot.dimension)
        for name, arr in snapshot.fields.items():
            put_field(p, name, arr, str(snapshot.path))
        w = SnapshotWriter(path, snapshot.dimension, attrs)
        step = w.write(p, snapshot.iteration, snapshot.time, snapshot.timestep)
        return [w.index_path, step]

    def read(self, path):
        from flecsph.core.io.snapshot import open as open_snapshot

        return open_snapshot(path)
