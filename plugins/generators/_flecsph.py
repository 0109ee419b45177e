"""FleCSPH's generator keys: the conversions the lattice generators share.

A generator declares the FleCSPH keys it consumes (``flecsph_keys``, see
:class:`flecsph.core.component.Component`); :func:`lattice_from_flecsph` turns
them into its options where the meaning differs:

- ``lattice_nx``: FleCSPH's spacing is ``box_length / (lattice_nx - 1)`` or
  ``2 sphere_radius / (lattice_nx - 1)`` (a lattice touching both faces; its
  ``set_derived_params``); flecsph's lattices are cell-centred with spacing
  ``length / lattice_nx``, so the same spacing is ``lattice_nx - 1`` cells
  (``cells_per_spacing`` = "minus_one"); FleCSPH's KH generator uses
  ``box_length / lattice_nx``, the same as flecsph's ("same").
- ``lattice_perturbation_amplitude``: FleCSPH perturbs each particle by a normal
  deviate of ``sigma = amplitude * h`` per axis (``sedov/main.cc``, ``noh/main.cc``);
  it maps to the option ``perturbation_h`` of the same meaning where the generator
  has one.
"""

from __future__ import annotations

from flecsph.core.component import FlecsphValueError, flecsph_number

#: the geometry and state keys most lattice generators take under FleCSPH's names
COMMON = ("lattice_type", "domain_type", "box_length", "box_width", "box_height", "sphere_radius",
          "rho_initial", "pressure_initial")


def keys(cls_params, *names, **renamed) -> dict[str, str]:
    """``{FleCSPH key: option}`` for the names the Params define (same name) plus ``renamed``."""
    out = {n: n for n in names if n in cls_params.model_fields}
    out.update({k: v for k, v in renamed.items() if v in cls_params.model_fields})
    return out


def lattice_from_flecsph(cls, given: dict, defaults: dict, spacing: str = "minus_one") -> dict:
    keys_ = cls.flecsph_keys
    out = {keys_[k]: v for k, v in given.items() if k in keys_}
    if "lattice_nx" in given and keys_.get("lattice_nx") == "lattice_nx":
        nx = flecsph_number(given, "lattice_nx", whole=True)
        if spacing == "minus_one":
            if nx < 3:
                raise FlecsphValueError("lattice_nx", f"lattice_nx = {nx}: FleCSPH's spacing length / "
                                        "(lattice_nx - 1) needs lattice_nx >= 3")
            out["lattice_nx"] = str(nx - 1)
    return out
