"""flecsph: smoothed particle hydrodynamics with tree-based self-gravity.

A Python framework in the design of FleCSPH (Loiseau et al., SoftwareX 2020).
The public API is small on purpose:

- :class:`flecsph.Simulation` -- a run to build, step, look at and change from
  Python (:mod:`flecsph.api`: ``Simulation.from_file(path)``, ``.from_dict({...})``,
  ``.step()``, ``.run(until=...)``, ``.particles``, ``.on_step(f)``);
- :func:`flecsph.open` -- one snapshot of an H5part file as a
  :class:`~flecsph.core.io.snapshot.Snapshot` (fields as numpy arrays, time,
  box, kernel, ``.to_pandas()``, ``.to_sarracen()``);
- :func:`flecsph.core.registry.get_registry` -- the installed components;
- :func:`flecsph.core.config.load_config` -- a validated run configuration;
- :mod:`flecsph.testing` -- the contract kit for plugin authors;
- :mod:`flecsph.yt_frontend` -- ``yt.load("run.h5part")`` (registered with
  yt through its ``yt.frontends`` entry points).

Importing :mod:`flecsph` imports neither numba, h5py nor any plugin: the
names above load their modules on first use.
"""

__version__ = "0.1.0"

__all__ = ["__version__", "open", "Snapshot", "Simulation"]


def open(path, step: int = -1):  # noqa: A001 - the verb users expect (h5py.File, yt.load)
    """Step ``step`` (``-1``: the last) of the H5part file ``path`` as a
    :class:`~flecsph.core.io.snapshot.Snapshot`; see :mod:`flecsph.core.io.snapshot`."""
    from flecsph.core.io.snapshot import open as _open

    return _open(path, step)


def __getattr__(name):
    if name == "Snapshot":
        from flecsph.core.io.snapshot import Snapshot

        return Snapshot
    if name == "Simulation":
        from flecsph.api import Simulation

        return Simulation
    raise AttributeError(f"module 'flecsph' has no attribute {name!r}")
