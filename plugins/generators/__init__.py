"""Built-in initial-data generators."""

from flecsph.core.hooks import hookimpl
from flecsph.plugins.generators.binary import StarBinary
from flecsph.plugins.generators.kelvin_helmholtz import KelvinHelmholtz
from flecsph.plugins.generators.noh import Noh
from flecsph.plugins.generators.rayleigh_taylor import RayleighTaylor
from flecsph.plugins.generators.sedov import Sedov
from flecsph.plugins.generators.sodtube import SodTube
from flecsph.plugins.generators.star import PolytropeStar, WhiteDwarfStar

BUILTIN_GENERATORS = (SodTube, Sedov, Noh, KelvinHelmholtz, RayleighTaylor, PolytropeStar, WhiteDwarfStar,
                      StarBinary)


@hookimpl
def flecsph_register_generators(register):
    for cls in BUILTIN_GENERATORS:
        register(cls)
