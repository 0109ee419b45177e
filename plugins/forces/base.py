r"""The interface of an external force (slot ``force``).

An external force is a conservative acceleration ``a = -grad phi`` given per
particle by two plain-Python functions in numba's nopython subset (floats,
``math``, loops over the ``D`` components; no numpy allocation, no objects,
no exceptions), compiled by :mod:`flecsph.core.forces` when a run selects the
force, and inlined into its loop over particles:

- ``acceleration(x, v, t, args, out)``: *add* the acceleration of one
  particle at position ``x`` with velocity ``v`` (1-D arrays of length D) at
  time ``t`` into ``out`` (a length-D array that may already hold other
  forces' accelerations);
- ``potential(x, t, args) -> float``: the potential per unit mass ``phi``, so
  that ``sum m phi`` enters the energy log and ``acceleration = -grad phi``.

``args`` is :meth:`Force.args`: by default ``params.as_args()`` (the numeric
options, in declaration order); a force with non-numeric options (an axis
name) overrides :meth:`Force.args` to encode them as floats.  A run may
select several forces (``force = walls, uniform_gravity``); their
accelerations add up, as in FleCSPH (``external_force_type =
"walls:y,gravity"``).

:meth:`Force.check_dimension` lets the run reject, before any step, an option
that makes no sense in its dimension (a wall along z in 2D): the compiled
functions must never index past ``len(x)``.

Nothing in this module imports numba.
"""

from __future__ import annotations

from flecsph.core.component import Component

__all__ = ["Force", "AXES", "axis_index"]

#: axis letters in the order of the coordinates
AXES = "xyz"


def axis_index(letter: str) -> int:
    """``"x"`` -> 0, ``"y"`` -> 1, ``"z"`` -> 2."""
    try:
        return AXES.index(letter)
    except ValueError:
        raise ValueError(f"axis must be one of x, y, z, got {letter!r}") from None


class Force(Component):
    """An external force (slot ``force``): see the module docstring."""

    slot = "force"

    @staticmethod
    def acceleration(x, v, t, args, out):  # pragma: no cover - abstract
        """Add this force's acceleration of one particle into ``out``."""
        raise NotImplementedError

    @staticmethod
    def potential(x, t, args):  # pragma: no cover - abstract
        """The potential per unit mass at ``x``; ``acceleration = -grad potential``."""
        raise NotImplementedError

    def check_config(self, config) -> None:
        """At validation: the force's options must fit the run's dimension."""
        self.check_dimension(config.dimension)

    def check_dimension(self, dim: int) -> None:
        """Raise ``ValueError`` if the options do not fit a ``dim``-dimensional run."""
        if dim not in self.dimensions:
            raise ValueError(f"force {self.name!r} supports dimensions {self.dimensions}, not {dim}")

    # -- plain-Python evaluation, for tests and diagnostics ------------------
    def acceleration_at(self, x, v=None, t: float = 0.0):
        """The acceleration at one point, evaluated in plain Python (no numba)."""
        import numpy as np

        x = np.asarray(x, dtype=float)
        v = np.zeros_like(x) if v is None else np.asarray(v, dtype=float)
        out = np.zeros_like(x)
        type(self).acceleration(x, v, float(t), self.args(), out)
        return out

    def potential_at(self, x, t: float = 0.0) -> float:
        """The potential at one point, evaluated in plain Python (no numba)."""
        import numpy as np

        return float(type(self).potential(np.asarray(x, dtype=float), float(t), self.args()))
