"""Built-in external forces: uniform gravity, box walls, a spherical wall, and FleCSPH's
spherical density support, airfoil, orbit, poison and relaxation drag.

The interface is :class:`flecsph.plugins.forces.base.Force`.
"""

from flecsph.core.hooks import hookimpl
from flecsph.plugins.forces.gravity import UniformGravity
from flecsph.plugins.forces.flecsph_forces import Airfoil, Orbit, Poison, Relaxation, SphericalDensitySupport
from flecsph.plugins.forces.walls import SphericalWall, Walls

BUILTIN_FORCES = (UniformGravity, Walls, SphericalWall, SphericalDensitySupport, Airfoil, Orbit, Poison,
                  Relaxation)


@hookimpl
def flecsph_register_forces(register):
    for cls in BUILTIN_FORCES:
        register(cls)
