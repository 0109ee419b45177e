r"""No equation of state (FleCSPH ``eos_type = "no eos"``): no pressure at all.

FleCSPH's ``eos_no_eos`` leaves pressure, sound speed and internal energy untouched
(``include/physics/eos/eos.h``); it serves runs that need no thermodynamics, such as
the WVT relaxation of initial data (``data/wvt_nx20.par``).  Here ``P = 0`` and
``c = 0``: the particles feel no pressure force, and without a sound speed the
viscosity acts only through the velocity term.  Barotropic (u is never evolved).
"""

from __future__ import annotations

from flecsph.core.component import EquationOfState, Params

__all__ = ["NoEOS", "NoEOSParams"]


class NoEOSParams(Params):
    pass


class NoEOS(EquationOfState):
    """P = 0 and c = 0 whatever rho and u (FleCSPH's eos_no_eos)."""

    name = "no_eos"
    summary = "no equation of state: P = 0, c = 0 (FleCSPH eos_type = no eos, for WVT relaxation)"
    citation = "FleCSPH include/physics/eos/eos.h, eos_t<eos_no_eos> (Loiseau et al. 2020)"
    Params = NoEOSParams
    barotropic = True
    flecsph_names = ("no_eos", "none")

    @staticmethod
    def pressure(rho, u, args):
        return 0.0

    @staticmethod
    def sound_speed(rho, u, args):
        return 0.0

    @staticmethod
    def internal_energy(rho, args):
        return 0.0

    def valid_range(self) -> dict[str, tuple[float, float]]:
        return {"rho": (1e-30, 1e30)}
