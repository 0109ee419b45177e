"""The scalar log: one line per call of conserved quantities and diagnostics.

The file is plain text that ``numpy.loadtxt`` reads as it is::

    #               iteration                    time                    mass ...
    #                     [1]                     [T]                     [M] ...
      0.0000000000000000e+00  0.0000000000000000e+00  1.0000000000000000e+00 ...

The first line names the columns (``numpy.genfromtxt(path, names=True)``
takes them from it), the second gives their units in brackets, then one line
per :meth:`ScalarLog.log`, every value as ``%.16e``: 17 significant digits,
enough for any float64 to read back bit for bit.  The file is flushed after
each line, so a crashed run keeps every line it logged.

A restart continues the log (``append=True``) after dropping the rows past
its iteration (``truncate_after``), so no step appears twice; the dropping
rewrites the file under a temporary name and renames it, so a crash in it
leaves the old log whole.  An ``OSError`` while writing (disk full, read-only)
is an :class:`~flecsph.core.io._files.OutputError` naming the file and errno.

:func:`conserved_quantities` computes the sums the log usually holds.  Units
are written in code units of mass ``M``, length ``L`` and time ``T``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from flecsph.core.io._files import DataFileError, OutputError, atomic_path, output_errors, quoted

__all__ = ["ScalarLog", "conserved_quantities", "conserved_columns", "relative_drifts", "FlecsphReductionsLog",
           "flecsph_reductions_header", "flecsph_reductions_row", "centre_of_mass", "FLECSPH_REDUCTIONS_FILE"]

_WIDTH = 23  # "%.16e" of a negative number is 23 characters; each column is a space + 23

ENERGY_UNIT = "M*L^2/T^2"
MOMENTUM_UNIT = "M*L/T"
ANGULAR_MOMENTUM_UNIT = "M*L^2/T"


def _parse_columns(columns) -> tuple[list[str], list[str]]:
    if isinstance(columns, Mapping):
        pairs = list(columns.items())
    else:
        pairs = [(c, "-") if isinstance(c, str) else tuple(c) for c in columns]
    names, units = [], []
    for pair in pairs:
        if len(pair) != 2:
            raise ValueError(f"scalar log column {pair!r}: give a name or a (name, unit) pair")
        name, unit = str(pair[0]), str(pair[1])
        for what, text in (("name", name), ("unit", unit)):
            if not text or any(ch.isspace() for ch in text) or "#" in text:
                raise ValueError(f"scalar log column {what} {text!r}: must be non-empty, without spaces or '#'")
        if name in names:
            raise ValueError(f"scalar log column {name!r} appears twice")
        names.append(name)
        units.append(unit)
    if not names:
        raise ValueError("scalar log needs at least one column")
    return names, units


class ScalarLog:
    """Append one line of values per :meth:`log` to a plain-text table.

    ``ScalarLog(path, columns, append=False, truncate_after=None)``

    ``columns``: names, ``(name, unit)`` pairs, or a mapping name -> unit
    (units without spaces; ``-`` when not given).  With ``append=True`` an
    existing file with the same column names is continued (a restarted
    run); otherwise the file is started afresh.  ``truncate_after`` (with
    ``append=True``): the rows whose step column (``step``, else
    ``iteration``, else the first column) is greater than it are dropped
    first, atomically, so a restart from iteration ``truncate_after`` never
    logs a step twice.  A partial last line (a run killed while writing it)
    is dropped too.  Errors: :class:`DataFileError` if the existing file's
    columns differ; :class:`OutputError` (file and errno) if the file cannot
    be written, here or in :meth:`log`.
    """

    def __init__(self, path, columns: Iterable | Mapping, *, append: bool = False,
                 truncate_after: int | float | None = None):
        self.path = Path(path)
        self.columns, self.units = _parse_columns(columns)
        header = "#" + "".join(f" {name:>{_WIDTH}}" for name in self.columns)
        units = "#" + "".join(f" {'[' + unit + ']':>{_WIDTH}}" for unit in self.units)
        self.dropped_rows = 0
        with output_errors(self.path):
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if append and self.path.exists() and self.path.stat().st_size > 0:
                self._continue(truncate_after)
                self._file = open(self.path, "a")
            else:
                self._file = open(self.path, "w")
                self._file.write(header + "\n" + units + "\n")
                self._file.flush()

    def _step_column(self) -> int:
        for name in ("step", "iteration"):
            if name in self.columns:
                return self.columns.index(name)
        return 0

    def _continue(self, truncate_after) -> None:
        """Check the existing file's columns; drop rows past ``truncate_after`` and a partial last line."""
        try:
            text = self.path.read_text(encoding="utf-8", errors="replace")
        except OSError as exc:
            raise DataFileError(f"{self.path}: cannot be read to continue it ({exc.strerror})") from exc
        lines = text.splitlines(keepends=True)
        first = lines[0].lstrip("#").split() if lines else []
        if first != self.columns:
            shown = "[" + ", ".join(quoted(c) for c in first[:50]) + "]"
            raise DataFileError(f"{self.path}: cannot append, its columns are {shown}, not {self.columns}")
        col = self._step_column()
        kept, dropped = [], 0
        for line in lines:
            if line.startswith("#"):
                kept.append(line)
                continue
            if not line.endswith("\n"):  # the partial line of a killed run
                dropped += 1
                continue
            fields = line.split()
            if not fields:
                kept.append(line)
                continue
            try:
                step = float(fields[col]) if len(fields) == len(self.columns) else None
            except ValueError:
                step = None
            if step is None:
                dropped += 1  # not a row of this table: damaged
                continue
            if truncate_after is not None and step > truncate_after:
                dropped += 1
                continue
            kept.append(line)
        self.dropped_rows = dropped
        if dropped:
            with atomic_path(self.path) as tmp:
                with open(tmp, "w", encoding="utf-8") as out:
                    out.writelines(kept)

    def log(self, values: Mapping) -> None:
        """Write one line; ``values`` must hold exactly the columns."""
        missing = [c for c in self.columns if c not in values]
        unknown = [k for k in values if k not in self.columns]
        if missing or unknown:
            parts = []
            if missing:
                parts.append(f"missing {missing}")
            if unknown:
                parts.append(f"not columns of the log {unknown}")
            raise ValueError(f"{self.path}: scalar log values: {'; '.join(parts)}")
        line = "".join(f" {float(values[c]):{_WIDTH}.16e}" for c in self.columns)
        with output_errors(self.path):
            self._file.write(line + "\n")
            self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            try:
                self._file.close()
            except OSError as exc:  # the last buffered bytes could not be written
                raise OutputError.from_os(self.path, exc) from exc

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def conserved_columns(dim: int) -> list[tuple[str, str]]:
    """``(name, unit)`` of the keys :func:`conserved_quantities` returns in ``dim`` D."""
    cols = [("mass", "M"), ("E_kin", ENERGY_UNIT), ("E_int", ENERGY_UNIT), ("E_tot", ENERGY_UNIT)]
    cols += [(f"p_{ax}", MOMENTUM_UNIT) for ax in "xyz"[:dim]]
    if dim == 2:
        cols.append(("L_z", ANGULAR_MOMENTUM_UNIT))
    elif dim == 3:
        cols += [(f"L_{ax}", ANGULAR_MOMENTUM_UNIT) for ax in "xyz"]
    return cols


def conserved_quantities(particles) -> dict[str, float]:
    """Mass, energies, linear and angular momentum of ``particles``.

    - ``mass`` = sum m
    - ``E_kin`` = sum m v^2 / 2,  ``E_int`` = sum m u,  ``E_tot`` = E_kin + E_int
      (a gravity driver adds its potential energy itself)
    - ``p_x`` ... = sum m v, one per axis of the run
    - angular momentum about the origin, L = sum m x cross v: ``L_z`` in 2D,
      ``L_x L_y L_z`` in 3D, none in 1D.

    Sums are numpy's pairwise sums (error ~ log2(N) ulp per sum).
    """
    m, x, v = particles.m, particles.x, particles.v
    e_kin = 0.5 * float(np.sum(m * np.einsum("ij,ij->i", v, v)))
    e_int = float(np.sum(m * particles.u))
    out = {"mass": float(np.sum(m)), "E_kin": e_kin, "E_int": e_int, "E_tot": e_kin + e_int}
    momentum = (m[:, None] * v).sum(axis=0)
    for k, ax in enumerate("xyz"[: particles.dim]):
        out[f"p_{ax}"] = float(momentum[k])
    if particles.dim == 2:
        out["L_z"] = float(np.sum(m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])))
    elif particles.dim == 3:
        angular = (m[:, None] * np.cross(x, v)).sum(axis=0)
        for k, ax in enumerate("xyz"):
            out[f"L_{ax}"] = float(angular[k])
    return out


def relative_drifts(current: Mapping, initial: Mapping, keys=("mass", "E_tot")) -> dict[str, float]:
    """``d<key>`` = (current - initial) / |initial| for each key with a non-zero initial value.

    Momenta start at zero in most scenes, so they are logged as they are;
    their drift is the value itself.
    """
    out = {}
    for key in keys:
        if initial[key] != 0:
            out[f"d{key}"] = (current[key] - initial[key]) / abs(initial[key])
    return out


# ---------------------------------------------------------------------------
# FleCSPH's scalar_reductions.dat (output.scalar_format = flecsph_reductions)

#: FleCSPH's file name: always this, in the folder it runs in (include/physics/analysis.h)
FLECSPH_REDUCTIONS_FILE = "scalar_reductions.dat"


def flecsph_reductions_header(dim: int, gravity_energy: bool = False) -> str:
    """FleCSPH's header of scalar_reductions.dat, as its analysis.h writes it (its
    spellings kept: '10:and_mom_z' in 2D, the spaces of '14: com_x')."""
    if dim == 1:
        return ("# Scalar reductions: \n# 1:iteration 2:time 3:timestep 4:total_mass "
                " 5:total_energy 6:kinetic_energy 7:internal_energy 8:mom_x\n")
    if dim == 2:
        return ("# Scalar reductions: \n# 1:iteration 2:time 3:timestep 4:total_mass 5:total_energy"
                " 6:kinetic_energy 7:internal_energy\n# 8:mom_x 9:mom_y 10:and_mom_z\n")
    seventh = "gravitational_energy" if gravity_energy else "internal_energy"
    return ("# Scalar reductions: \n# 1:iteration 2:time 3:timestep 4:total_mass 5:total_energy"
            f" 6:kinetic_energy 7:{seventh} \n# 8:mom_x 9:mom_y 10:mom_z "
            "11:ang_mom_x 12:ang_mom_y 13:ang_mom_z\n# 14: com_x 15: com_y 16: com_z\n")


def _sci(value: float) -> str:
    return f"{float(value):.12e}"


def flecsph_reductions_row(q: Mapping, dim: int, com=None, gravity_energy: bool = False) -> str:
    """One row as FleCSPH writes it: the iteration in 14 columns, time and dt in 20, then
    mass, total, kinetic and internal (or, with ``gravity_energy``, gravitational) energy,
    the momentum per axis, the angular momentum (L_z in 2D; x, y, z in 3D) and, in 3D, the
    centre of mass (``com``), every real as C++ std::scientific with 12 digits."""
    seventh = q.get("E_grav", 0.0) if gravity_energy else q["E_int"]
    out = [f"{int(q['step']):14d}", f"{_sci(q['time']):>20s}", f"{_sci(q['dt']):>20s}", " ",
           _sci(q["mass"]), " ", _sci(q["E_tot"]), " ", _sci(q["E_kin"]), " ", _sci(seventh), " "]
    for ax in "xyz"[:dim]:
        out += [" ", _sci(q[f"p_{ax}"])]
    if dim == 2:
        out += [" ", _sci(q["L_z"])]
    if dim == 3:
        for ax in "xyz":
            out += [" ", _sci(q[f"L_{ax}"])]
        centre = (0.0, 0.0, 0.0) if com is None else com
        for value in centre:
            out += [" ", _sci(value)]
    return "".join(out) + "\n"


def centre_of_mass(particles) -> tuple[float, ...]:
    """sum m x / sum m (FleCSPH's column 14-16: its tree's root, the centre of mass)."""
    m = particles.m
    return tuple(float(v) for v in (m[:, None] * particles.x).sum(axis=0) / float(np.sum(m)))


class FlecsphReductionsLog:
    """``scalar_reductions.dat`` with FleCSPH's columns and layout, so its analysis scripts
    (``numpy.loadtxt``-style readers of that file) read a flecsph run.

    ``FlecsphReductionsLog(folder, dim, gravity_energy=False, append=False, truncate_after=None)``;
    :meth:`log` takes the driver's scalar row (``step``, ``time``, ``dt``, ``mass``,
    ``E_tot``, ``E_kin``, ``E_int`` (or ``E_grav``), ``p_*``, ``L_*``) and, in 3D, the centre
    of mass.  FleCSPH restarts the file at the first output; a restart here (``append``)
    keeps the rows up to ``truncate_after`` instead.  Each row is flushed; OSErrors are
    :class:`OutputError` naming the file.
    """

    def __init__(self, folder, dim: int, *, gravity_energy: bool = False, append: bool = False,
                 truncate_after: int | None = None):
        self.path = Path(folder) / FLECSPH_REDUCTIONS_FILE
        self.dim, self.gravity_energy = int(dim), bool(gravity_energy)
        header = flecsph_reductions_header(self.dim, self.gravity_energy)
        with output_errors(self.path):
            if append and self.path.exists():
                keep = []
                for line in self.path.read_text().splitlines(keepends=True):
                    if line.startswith("#") or not line.endswith("\n"):
                        if line.startswith("#"):
                            keep.append(line)
                        continue
                    step = int(line.split()[0])
                    if truncate_after is None or step <= truncate_after:
                        keep.append(line)
                with atomic_path(self.path) as tmp:
                    Path(tmp).write_text("".join(keep) or header)
            else:
                self.path.write_text(header)
            self._fh = open(self.path, "a")

    def log(self, values: Mapping, com=None) -> None:
        with output_errors(self.path):
            self._fh.write(flecsph_reductions_row(values, self.dim, com, self.gravity_energy))
            self._fh.flush()

    def close(self) -> None:
        if getattr(self, "_fh", None) is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
