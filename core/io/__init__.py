"""Input and output: H5part snapshots, checkpoints, the scalar log.

- :mod:`.h5part`: :class:`SnapshotWriter`, :func:`read_snapshot`,
  :func:`list_steps` (FleCSPH's H5part layout, crash-safe);
- :mod:`.checkpoint`: :func:`write_checkpoint`, :func:`read_checkpoint`,
  :func:`read_restart` (bitwise-exact restart);
- :mod:`.scalars`: :class:`ScalarLog`, :func:`conserved_quantities`;
- :mod:`.lock`: :class:`OutputLock` (one run per output prefix);
- errors: :class:`DataFileError` (a bad input file), :class:`OutputError`
  (a failed write: file and errno), :class:`OutputBusyError` (prefix in use).

Names are imported on first use, so ``import flecsph.core.io`` does not load
h5py.
"""

from importlib import import_module

_EXPORTS = {
    "SnapshotWriter": "h5part",
    "SnapshotInfo": "h5part",
    "read_snapshot": "h5part",
    "list_steps": "h5part",
    "H_CONVENTION": "h5part",
    "write_checkpoint": "checkpoint",
    "read_checkpoint": "checkpoint",
    "read_restart": "checkpoint",
    "ScalarLog": "scalars",
    "conserved_quantities": "scalars",
    "conserved_columns": "scalars",
    "relative_drifts": "scalars",
    "DataFileError": "_files",
    "OutputError": "_files",
    "OutputLock": "lock",
    "OutputBusyError": "lock",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return __all__
