"""CSV: one row per particle, one column per H5part dataset name.

The header row names the columns (``x,y,vx,vy,...,rho,u,P,h,m,cs,id``; ``h``
is flecsph's, the kernel's support radius).  With ``metadata = yes`` (the
default) lines starting with ``#`` come first: time, iteration, dimension,
kernel, box and the h convention, read back by :meth:`CSV.read`
(``pandas.read_csv(path, comment="#")`` skips them).  Floats are written
with 17 significant digits, so reading back gives the same doubles.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from pydantic import Field

from flecsph.core.component import Params
from flecsph.plugins.formats.base import Format


class CSVParams(Params):
    delimiter: str = Field(",", min_length=1, max_length=1, description="Column separator (one character).")
    metadata: bool = Field(True, description="Write time, kernel, box... as leading '#' lines.")


class CSV(Format):
    """Comma-separated values, one row per particle (spreadsheets, pandas, R)."""

    name = "csv"
    summary = "CSV table, one row per particle, one column per H5part dataset name"
    suffix = ".csv"
    readable = True
    Params = CSVParams

    def write(self, snapshot, path) -> list[Path]:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        cols = snapshot.columns()
        sep = self.params.delimiter
        names = list(cols)
        n = snapshot.n
        text_cols = []
        for name in names:
            arr = np.asarray(cols[name])
            if arr.dtype.kind in "iub":
                text_cols.append([str(int(v)) for v in arr])
            else:
                text_cols.append([repr(float(v)) for v in arr])
        with open(path, "w", newline="") as fh:
            if self.params.metadata:
                for key, value in snapshot._meta().items():
                    fh.write(f"# {key} = {json.dumps(value)}\n")
            fh.write(sep.join(names) + "\n")
            for i in range(n):
                fh.write(sep.join(c[i] for c in text_cols) + "\n")
        return [path]

    def read(self, path):
        from flecsph.core.io.snapshot import Snapshot, fields_from_columns

        path = Path(path)
        meta = {}
        with open(path) as fh:
            lines = fh.read().splitlines()
        body = []
        for line in lines:
            if line.startswith("#"):
                key, _, value = line[1:].partition("=")
                meta[key.strip()] = json.loads(value)
            elif line.strip():
                body.append(line.split(self.params.delimiter))
        names, rows = body[0], body[1:]
        cols = {}
        for k, name in enumerate(names):
            values = [r[k] for r in rows]
            integer = all(v.lstrip("-").isdigit() for v in values)
            cols[name] = np.array([int(v) for v in values] if integer else [float(v) for v in values])
        dim = int(meta.get("dimension") or sum(ax in cols for ax in "xyz"))
        box = None
        if "box_lo" in meta:
            box = (np.asarray(meta["box_lo"], float), np.asarray(meta["box_hi"], float))
        return Snapshot(path=path, step=0, time=float(meta.get("time", 0.0)),
                        iteration=int(meta.get("iteration", 0)), timestep=0.0, dimension=dim,
                        fields=fields_from_columns(cols, dim), box=box, kernel=meta.get("kernel"),
                        h_convention=meta.get("h_convention", ""))
