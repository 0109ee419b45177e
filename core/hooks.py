"""The hook specifications: the plugin documentation of flecsph.

A plugin is a module (or object) registered under the entry-point group
``flecsph``::

    [project.entry-points.flecsph]
    my_kernels = "my_package.kernels"

that implements one or more of the hooks below, each marked with
:data:`hookimpl`.  Every hook receives a ``register`` callback; call it once
per component class.  Registration must be cheap: import no numba code and
compile nothing (``flecsph list`` calls every hook).  A kind that is already
registered, or a class whose ``slot`` does not match the hook, is an error.
"""

from __future__ import annotations

import pluggy

PROJECT = "flecsph"

hookspec = pluggy.HookspecMarker(PROJECT)
#: Mark your hook implementations with this: ``@hookimpl def flecsph_register_kernels(register): ...``
hookimpl = pluggy.HookimplMarker(PROJECT)


class Specs:
    """One hook per slot."""

    @hookspec
    def flecsph_register_kernels(self, register):
        """Register smoothing kernels.

        :param register: ``register(cls)`` with ``cls`` a subclass of
            :class:`flecsph.core.component.Kernel`.
        :return: ignored.

        Called once when the registry is first built (``flecsph list``,
        validation of a parameter file, or a run).
        """

    @hookspec
    def flecsph_register_eos(self, register):
        """Register equations of state.

        :param register: ``register(cls)`` with ``cls`` a subclass of
            :class:`flecsph.core.component.EquationOfState`.
        :return: ignored.

        Called once when the registry is first built.
        """

    @hookspec
    def flecsph_register_viscosities(self, register):
        """Register artificial viscosities.

        :param register: ``register(cls)`` with ``cls`` a subclass of
            :class:`flecsph.core.component.Viscosity`.
        :return: ignored.

        Called once when the registry is first built.
        """

    @hookspec
    def flecsph_register_formulations(self, register):
        """Register SPH formulations (the momentum and energy equations).

        :param register: ``register(cls)`` with ``cls`` a component whose
            ``slot`` is ``"formulation"``.
        :return: ignored.

        Called once when the registry is first built.
        """

    @hookspec
    def flecsph_register_forces(self, register):
        """Register external forces and walls.

        :param register: ``register(cls)`` with ``cls`` a component whose
            ``slot`` is ``"force"``.
        :return: ignored.

        Called once when the registry is first built.
        """

    @hookspec
    def flecsph_register_generators(self, register):
        """Register initial-data generators.

        :param register: ``register(cls)`` with ``cls`` a subclass of
            :class:`flecsph.core.component.Generator`.
        :return: ignored.

        Called once when the registry is first built.
        """

    @hookspec
    def flecsph_register_drivers(self, register):
        """Register drivers (the step loops behind ``flecsph run``).

        :param register: ``register(cls)`` with ``cls`` a component whose
            ``slot`` is ``"driver"``.
        :return: ignored.

        Called once when the registry is first built.
        """

    @hookspec
    def flecsph_register_formats(self, register):
        """Register snapshot file formats (writers, and readers where they have one).

        :param register: ``register(cls)`` with ``cls`` a subclass of
            :class:`flecsph.plugins.formats.base.Format` (slot ``"format"``).
        :return: ignored.

        Called once when the registry is first built.  Formats are not selected
        by a parameter-file key: ``flecsph export SNAPSHOT --to KIND`` names one.
        """
