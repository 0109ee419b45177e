"""``flecsph export SNAPSHOT --to FORMAT``: a snapshot in another file format.

::

    flecsph export sedov_3d.h5part --to gadget4            # the last step -> sedov_3d.hdf5
    flecsph export sedov_3d.h5part --to vtk --all          # every step + sedov_3d.pvd
    flecsph export sedov_3d.h5part --to csv --step 0 -o first.csv
    flecsph export run.h5part --to gadget4 --option shift_to_origin=yes

``FORMAT`` is a kind of the ``format`` slot (``flecsph list format``: the
built-ins are in :mod:`flecsph.plugins.formats`; a third-party package adds
its own).  ``--option KEY=VALUE`` (repeatable) sets the format's options,
validated by its ``Params``.  The output is ``-o PATH`` or the snapshot's
name with the format's suffix (``run.h5part`` -> ``run.vtu``; with
``--step N``, ``run_step00003.vtu``); ``--all`` writes
``<stem>_NNNNN<suffix>`` per step (and the format's series file).

Wiring (in :mod:`flecsph.drivers.cli`): ``export.add_parser(sub)``; the
parser's ``func`` is :func:`run`.
"""

from __future__ import annotations

from pathlib import Path

from flecsph.core.errors import FlecsphError

__all__ = ["add_parser", "run", "export", "format_instance"]


def add_parser(subparsers):
    """Add the ``export`` sub-command to an argparse ``subparsers``."""
    p = subparsers.add_parser(
        "export", help="write a snapshot as Gadget-4 HDF5, VTK, CSV, ... (flecsph list format)",
        description="Write one step (or every step) of an H5part snapshot in another file format.")
    p.add_argument("snapshot", help="an H5part file (the index <prefix>.h5part or one step file)")
    p.add_argument("--to", required=True, metavar="FORMAT", dest="format",
                   help="the format kind: gadget4, vtk, csv, h5part, or an installed plugin's")
    p.add_argument("-o", "--output", metavar="PATH", help="output file (--all: the stem of the series)")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--step", type=int, default=-1, help="step n of Step#n (default -1: the last)")
    which.add_argument("--all", action="store_true", help="every step, as a series")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="an option of the format (repeatable; flecsph describe format KIND)")
    p.set_defaults(func=run)
    return p


def format_instance(kind: str, options=()):
    """The format ``kind`` with ``KEY=VALUE`` options, or a FlecsphError naming the bad one."""
    from pydantic import ValidationError

    from flecsph.core.registry import get_registry

    cls = get_registry().get("format", kind)
    values = {}
    for item in options:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise FlecsphError(f"--option {item!r}: expected KEY=VALUE")
        key = key.strip()
        if key in values:
            raise FlecsphError(f"--option {key}: given twice")
        values[key] = value.strip()
    try:
        return cls(**values)
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(str(p) for p in err["loc"]) or "?"
        known = ", ".join(cls.Params.model_fields) or "none"
        if err["type"] == "extra_forbidden":
            from flecsph.core.registry import suggest

            raise FlecsphError(f"--option {key}: format {kind} has no option {key!r}"
                               f"{suggest(key, cls.Params.model_fields)} (its options: {known})") from None
        given = f"={values[key]!r}" if key in values else ""
        raise FlecsphError(f"--option {key}{given}: format {kind} {err['msg'].lower()} "
                           f"(its options: {known})") from None


def _stem(snapshot) -> Path:
    path = Path(snapshot)
    return path.with_suffix("") if path.suffix == ".h5part" else path


def export(snapshot, kind: str, output=None, step: int = -1, all_steps: bool = False, options=()) -> list[Path]:
    """Write ``snapshot`` (a path) in format ``kind``; the files written."""
    from flecsph.core.io.snapshot import open as open_snapshot
    from flecsph.core.io.snapshot import steps

    fmt = format_instance(kind, options)
    stem = _stem(snapshot)
    if all_steps:
        snaps = (open_snapshot(snapshot, n) for n in steps(snapshot))
        target = Path(output) if output else stem
        target = target.with_suffix("") if target.suffix == fmt.suffix else target
        return fmt.write_series(snaps, target)
    snap = open_snapshot(snapshot, step)
    if output:
        target = Path(output)
    elif step == -1:
        target = stem.with_name(stem.name + fmt.suffix)
    else:
        target = stem.with_name(f"{stem.name}_step{snap.step:05d}{fmt.suffix}")
    if target.resolve() == Path(snapshot).resolve():
        raise FlecsphError(f"-o {target}: would overwrite the snapshot being exported")
    if not target.resolve().parent.is_dir():
        raise FlecsphError(f"-o {target}: the folder {str(target.parent)!r} does not exist")
    return fmt.write(snap, target)


def run(args) -> int:
    """``flecsph export``: write the files, print one line naming them."""
    files = export(args.snapshot, args.format, args.output, args.step, args.all, args.option)
    shown = ", ".join(str(f) for f in files[:4]) + (f", ... ({len(files)} files)" if len(files) > 4 else "")
    print(f"flecsph: exported {args.snapshot} to {args.format}: {shown}")
    return 0
