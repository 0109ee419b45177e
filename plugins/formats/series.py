"""A run writing other formats as it goes: ``output.formats = h5part, vtk``.

Every snapshot the run writes to ``<prefix>.h5part`` is written, with the
same number, by each further format of ``output.formats`` through the format
slot (:mod:`flecsph.plugins.formats`, a third party's formats too):
``<prefix>_<n:05d><suffix>`` (``sod_00003.vtu``, ``sod_00003.csv``,
``sod_00003.hdf5``), and a format with a series file rewrites it after each
snapshot (VTK's ``<prefix>.pvd``: ParaView opens the series with its physical
times while the run goes on).  ``h5part`` is the run's own format and is
always written (restarts and ``flecsph compare`` read it): listing it or not
is the same.  A format's options are its defaults (``flecsph describe format
KIND``).

A restart from snapshot ``start`` keeps each format's files numbered below
``start`` (their series file lists them again) and removes those from
``start`` on, as the H5part writer does.  An ``OSError`` while writing is an
:class:`~flecsph.core.io._files.OutputError` naming the file; a format's own
refusal (Gadget's box must start at 0) is a ``FlecsphError`` naming
``output.formats``.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from flecsph.core.errors import FlecsphError

__all__ = ["FormatSeries", "format_kinds"]

#: the run's own format, always written by the run itself
OWN_FORMAT = "h5part"


def format_kinds(kinds) -> list[str]:
    """``output.formats`` as a list of installed format kinds (a comma-separated
    string or a list); an unknown kind is an error naming the installed ones."""
    from flecsph.core.registry import get_registry, suggest

    if kinds is None:
        return [OWN_FORMAT]
    if isinstance(kinds, str):
        kinds = [k.strip() for k in kinds.split(",") if k.strip()]
    out = []
    installed = get_registry().kinds("format")
    for kind in kinds:
        kind = str(kind)
        if kind not in installed:
            raise FlecsphError(f"output.formats: unknown format kind {kind!r}{suggest(kind, installed)}; "
                               f"installed formats: {', '.join(installed)}")
        if kind not in out:
            out.append(kind)
    return out


class FormatSeries:
    """The formats of ``output.formats`` beyond h5part, writing each snapshot as the run does.

    ``FormatSeries(kinds, prefix, start=0)``: ``prefix`` the run's output prefix
    as a path (``out/sod``), ``start`` the number of the first snapshot written.
    """

    def __init__(self, kinds, prefix, start: int = 0):
        from flecsph.core.io._files import output_errors
        from flecsph.core.registry import get_registry

        self.prefix = Path(prefix)
        self.kinds = [k for k in format_kinds(kinds) if k != OWN_FORMAT]
        reg = get_registry()
        self.formats = [reg.get("format", k)() for k in self.kinds]
        self.entries: dict[str, list[tuple[float, Path]]] = {k: [] for k in self.kinds}
        self.index_files: dict[str, list[Path]] = {k: [] for k in self.kinds}
        for kind, fmt in zip(self.kinds, self.formats):
            for n, path in sorted(self._existing(fmt).items()):
                if n >= start:
                    with output_errors(path, "remove"):
                        path.unlink()
                elif n == len(self.entries[kind]):  # contiguous from 0, as the H5part steps
                    self.entries[kind].append((self._time_of(fmt, path), path))

    @classmethod
    def for_run(cls, kinds, prefix, start: int = 0):
        """A series for the formats beyond h5part, or ``None`` when there are none."""
        extra = [k for k in format_kinds(kinds) if k != OWN_FORMAT]
        return cls(extra, prefix, start) if extra else None

    def _file(self, fmt, n: int) -> Path:
        return self.prefix.with_name(f"{self.prefix.name}_{n:05d}{fmt.suffix}")

    def _existing(self, fmt) -> dict[int, Path]:
        folder = self.prefix.parent
        if not folder.is_dir() or not fmt.suffix:
            return {}
        pattern = re.compile(re.escape(self.prefix.name) + r"_(\d{5,})" + re.escape(fmt.suffix) + "$")
        out = {}
        for p in folder.iterdir():
            m = pattern.match(p.name)
            if m:
                out[int(m.group(1))] = p
        return out

    @staticmethod
    def _time_of(fmt, path) -> float:
        if not fmt.readable:
            return float("nan")
        try:
            return float(fmt.read(path).time)
        except Exception:  # noqa: BLE001 - a damaged old file: its time is unknown
            return float("nan")

    def snapshot(self, particles, number, step, time, dt, attrs):
        """The run's particles as the :class:`~flecsph.core.io.snapshot.Snapshot` formats write."""
        from flecsph.core.io.snapshot import Snapshot, parse_parameters

        attrs = dict(attrs or {})
        box = None
        if "box_lo" in attrs and "box_hi" in attrs:
            box = (np.atleast_1d(np.asarray(attrs["box_lo"], float)),
                   np.atleast_1d(np.asarray(attrs["box_hi"], float)))
        fields = {k: v for k, v in particles.fields.items() if not k.startswith("_")}
        width = attrs.get("kernel_width")
        return Snapshot(path=self.prefix.with_name(self.prefix.name + ".h5part"), step=int(number),
                        time=float(time), iteration=int(step), timestep=float(dt),
                        dimension=particles.dim, fields=fields, box=box, kernel=attrs.get("kernel"),
                        kernel_width=float(width) if width is not None else None,
                        h_convention=str(attrs.get("h_convention", "")),
                        parameters=parse_parameters(attrs.get("config", "")), attrs=attrs)

    def write(self, particles, number, step, time, dt, attrs=None) -> list[Path]:
        """Write snapshot ``number`` in every format (and its series file); the files written."""
        from flecsph.core.io._files import output_errors

        snap = self.snapshot(particles, number, step, time, dt, attrs)
        written = []
        for kind, fmt in zip(self.kinds, self.formats):
            path = self._file(fmt, number)
            try:
                with output_errors(path):
                    files = fmt.write(snap, path)
            except FlecsphError as exc:
                if type(exc).__name__ == "OutputError":
                    raise
                raise FlecsphError(f"output.formats = {kind}: {exc}") from None
            entries = [e for e in self.entries[kind] if e[1] != path]
            entries.append((float(time), path))
            self.entries[kind] = entries
            written += list(files)
            index = fmt.write_index(entries, self.prefix)
            if index:
                self.index_files[kind] = list(index)
                written += list(index)
        return written

    def describe(self) -> list[str]:
        """The files written, in words (for the end-of-run summary)."""
        out = []
        for kind, fmt in zip(self.kinds, self.formats):
            entries = self.entries[kind]
            if not entries:
                continue
            first, last = entries[0][1].name, entries[-1][1].name
            span = first if first == last else f"{first}..{last[len(self.prefix.name) + 1:]}"
            files = [str(p) for p in self.index_files[kind]]
            text = f"{self.prefix.parent / span} ({len(entries)} {kind} files"
            text += f"; series {', '.join(files)})" if files else ")"
            out.append(text.replace("./", "", 1) if text.startswith("./") else text)
        return out
