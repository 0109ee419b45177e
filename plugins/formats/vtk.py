"""VTK XML files for ParaView and VisIt: one ``.vtu`` per step, a ``.pvd`` series.

Each step is a VTK XML *UnstructuredGrid* (``.vtu``, VTK file format
version 1.0, "VTK File Formats", Kitware, VTK User's Guide ch. 19): its
points are the particles (3 components; 1D/2D runs padded with zeros), one
``VTK_VERTEX`` cell per particle (so ParaView draws them without a Glyph
filter), and one point-data array per field under its H5part name
(``rho u P h m cs id``, vectors ``v`` and ``a`` as 3-component arrays).
Field data ``TimeValue`` holds the time.  ``h`` is flecsph's support radius.

``encoding = binary`` (default) writes each array inline as base64 of its
little-endian bytes after a UInt64 byte count (``header_type="UInt64"``), the
layout VTK's XML readers and meshio use; ``ascii`` writes decimal text with
17 significant digits.  Both read back bit for bit (:meth:`VTK.read`).

:meth:`VTK.write_series` adds ``<stem>.pvd``, a ParaView data collection
that lists every ``.vtu`` with its ``timestep``: open the ``.pvd`` in ParaView
(or VisIt) for the time series.
"""

from __future__ import annotations

import base64
from pathlib import Path
from typing import Literal
from xml.sax.saxutils import quoteattr

import numpy as np
from pydantic import Field

from flecsph.core.component import Params
from flecsph.plugins.formats.base import Format

VTK_VERTEX = 1
_VTK_TYPES = {np.dtype("float64"): "Float64", np.dtype("float32"): "Float32",
              np.dtype("int64"): "Int64", np.dtype("int32"): "Int32", np.dtype("uint8"): "UInt8",
              np.dtype("uint64"): "UInt64"}
_NP_TYPES = {v: k for k, v in _VTK_TYPES.items()}


class VTKParams(Params):
    encoding: Literal["binary", "ascii"] = Field(
        "binary", description="Inline base64 ('binary', compact) or decimal text ('ascii').")


class VTK(Format):
    """VTK XML UnstructuredGrid (.vtu) of vertices and a .pvd time series: ParaView, VisIt."""

    name = "vtk"
    summary = "VTK XML .vtu (particles as vertices) and a .pvd series: ParaView, VisIt"
    citation = "Kitware, VTK file formats (XML, version 1.0)"
    suffix = ".vtu"
    readable = True
    Params = VTKParams

    # -- writing ---------------------------------------------------------
    def _array(self, name, arr, components=1) -> str:
        arr = np.ascontiguousarray(arr)
        if arr.dtype.byteorder == ">":
            arr = arr.astype(arr.dtype.newbyteorder("<"))
        vtype = _VTK_TYPES[np.dtype(arr.dtype.str.lstrip("<>="))]
        head = f'<DataArray type="{vtype}" Name={quoteattr(name)} NumberOfComponents="{components}"'
        if self.params.encoding == "ascii":
            if arr.dtype.kind == "f":
                text = " ".join(repr(float(v)) for v in arr.ravel())
            else:
                text = " ".join(str(int(v)) for v in arr.ravel())
            return f'{head} format="ascii">{text}</DataArray>\n'
        raw = arr.tobytes()
        text = (base64.b64encode(np.uint64(len(raw)).tobytes()) + base64.b64encode(raw)).decode()
        return f'{head} format="binary">{text}</DataArray>\n'

    def write(self, snapshot, path) -> list[Path]:
        from flecsph.core.io._files import atomic_path

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        n, dim = snapshot.n, snapshot.dimension
        pts = np.zeros((n, 3))
        pts[:, :dim] = snapshot["x"]
        parts = ['<?xml version="1.0"?>\n',
                 '<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" '
                 'header_type="UInt64">\n<UnstructuredGrid>\n<FieldData>\n',
                 self._array("TimeValue", np.array([snapshot.time])).replace(
                     "NumberOfComponents", 'NumberOfTuples="1" NumberOfComponents'),
                 '</FieldData>\n',
                 f'<Piece NumberOfPoints="{n}" NumberOfCells="{n}">\n<Points>\n',
                 self._array("Points", pts, 3), '</Points>\n<Cells>\n',
                 self._array("connectivity", np.arange(n, dtype=np.int64)),
                 self._array("offsets", np.arange(1, n + 1, dtype=np.int64)),
                 self._array("types", np.full(n, VTK_VERTEX, dtype=np.uint8)),
                 '</Cells>\n<PointData Scalars="rho" Vectors="v">\n']
        for name, arr in snapshot.fields.items():
            if name == "x":
                continue
            label = {"c": "cs"}.get(name, name)
            arr = np.asarray(arr)
            if arr.ndim == 2:
                full = np.zeros((n, 3), dtype=arr.dtype)
                full[:, :dim] = arr
                parts.append(self._array(label, full, 3))
            else:
                if arr.dtype == np.bool_:
                    arr = arr.astype(np.uint8)
                parts.append(self._array(label, arr))
        parts.append('</PointData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n')
        with atomic_path(path) as tmp:
            tmp.write_text("".join(parts))
        return [path]

    def write_series(self, snapshots, stem) -> list[Path]:
        stem = Path(stem)
        out, entries = [], []
        for snap in snapshots:
            f = stem.with_name(f"{stem.name}_{snap.step:05d}{self.suffix}")
            out += self.write(snap, f)
            entries.append((snap.time, f))
        return [*self.write_index(entries, stem), *out]

    def write_index(self, entries, stem) -> list[Path]:
        """``<stem>.pvd``: the ParaView collection of the ``(time, .vtu path)`` entries."""
        from flecsph.core.io._files import atomic_path

        stem = Path(stem)
        rows = [f'<DataSet timestep="{float(t)!r}" group="" part="0" file={quoteattr(Path(f).name)}/>\n'
                for t, f in entries]
        pvd = stem.with_name(stem.name + ".pvd")
        with atomic_path(pvd) as tmp:
            tmp.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                           "<Collection>\n" + "".join(rows) + "</Collection>\n</VTKFile>\n")
        return [pvd]

    # -- reading ---------------------------------------------------------
    def read(self, path):
        """A .vtu this format wrote, back as a Snapshot (arrays by name)."""
        import xml.etree.ElementTree as ET

        from flecsph.core.io.snapshot import Snapshot, fields_from_columns

        path = Path(path)
        root = ET.parse(path).getroot()
        header = np.dtype(_NP_TYPES[root.get("header_type", "UInt32")])
        piece = root.find("UnstructuredGrid/Piece")
        time_el = root.find("UnstructuredGrid/FieldData/DataArray[@Name='TimeValue']")
        time = float(decode_array(time_el, header)[0]) if time_el is not None else 0.0
        pts = decode_array(piece.find("Points/DataArray"), header).reshape(-1, 3)
        cols = {ax: pts[:, k] for k, ax in enumerate("xyz")}
        for el in piece.find("PointData"):
            arr = decode_array(el, header)
            comps = int(el.get("NumberOfComponents", "1"))
            if comps == 1:
                cols[el.get("Name")] = arr
            else:
                arr = arr.reshape(-1, comps)
                prefix = el.get("Name")
                for k, ax in enumerate("xyz"[:comps]):
                    cols[prefix + ax] = arr[:, k]
        dim = 3
        for d in (1, 2):
            if not np.any(pts[:, d:]) and not any(
                    np.any(cols.get(p + ax, 0)) for p in ("v", "a") for ax in "xyz"[d:]):
                dim = d
                break
        return Snapshot(path=path, step=0, time=time, iteration=0, timestep=0.0, dimension=dim,
                        fields=fields_from_columns(cols, dim))


def decode_array(el, header=np.dtype(np.uint64)) -> np.ndarray:
    """The numbers of one VTK XML ``DataArray`` element (ascii or inline binary)."""
    dtype = _NP_TYPES[el.get("type")].newbyteorder("<")
    text = (el.text or "").strip()
    if el.get("format") == "ascii":
        return np.array(text.split(), dtype=float).astype(dtype) if dtype.kind != "f" else \
            np.array([float(v) for v in text.split()], dtype=dtype)
    head_chars = 4 * ((header.itemsize + 2) // 3)
    nbytes = int(np.frombuffer(base64.b64decode(text[:head_chars]), dtype=header)[0])
    raw = base64.b64decode(text[head_chars:])
    if len(raw) != nbytes:
        raise ValueError(f"DataArray {el.get('Name')!r}: header says {nbytes} bytes, found {len(raw)}")
    return np.frombuffer(raw, dtype=dtype).copy()
