"""The base class of snapshot file formats (slot ``format``).

A format turns a :class:`~flecsph.core.io.snapshot.Snapshot` into files
other tools read (``write``), and may read such files back (``read``).
``flecsph export SNAPSHOT --to KIND`` uses one; a third-party package adds
one with its own files only: a subclass of :class:`Format` registered by a
``flecsph_register_formats(register)`` hook in the entry-point group
``flecsph`` (see :mod:`flecsph.core.hooks`).  Formats are not selected by a
parameter-file key: registering one adds nothing to the run configuration.

Like every component a format has ``name``, ``summary``, ``citation`` and
``Params`` (options, pydantic, ``extra="forbid"``: ``flecsph export ...
--option key=value``).  Importing a format module imports neither numba nor
the libraries it writes with (h5py is imported when it writes).
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

from flecsph.core.component import Component

__all__ = ["Format"]


class Format(Component):
    """A snapshot file format (slot ``format``).

    ``suffix``: the file name ending it writes (``".vtu"``).
    ``write(snapshot, path)``: write one snapshot to ``path`` and return the
    files written.  ``write_series(snapshots, stem)``: several steps, by
    default ``<stem>_<snapshot n:05d><suffix>`` each (a format with a series
    file, VTK's ``.pvd``, adds it: ``write_index(entries, stem)``).
    ``read(path)`` (when ``readable``): a Snapshot back.  A run writes a
    format as it goes with ``output.formats`` (:mod:`.series`).
    """

    slot = "format"
    suffix: ClassVar[str] = ""
    readable: ClassVar[bool] = False

    def write(self, snapshot, path) -> list[Path]:  # pragma: no cover - abstract
        raise NotImplementedError

    def write_series(self, snapshots, stem) -> list[Path]:
        stem = Path(stem)
        out: list[Path] = []
        for snap in snapshots:
            out += self.write(snap, stem.with_name(f"{stem.name}_{snap.step:05d}{self.suffix}"))
        return out

    def write_index(self, entries, stem) -> list[Path]:
        """A series file listing ``entries``, ``(time, path)`` of the files of a
        series (a run's ``output.formats`` calls it after each snapshot); returns the
        files written.  None by default; VTK writes ``<stem>.pvd``."""
        return []

    def read(self, path):  # pragma: no cover - abstract
        raise NotImplementedError(f"format {self.name!r} cannot read files")
