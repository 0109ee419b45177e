"""FleCSPH's parameter keys: every key of its include/params.h is handled, with its meaning.

``tests/data/flecsph/params.h`` is a copy of FleCSPH's (laristra/flecsph, commit d39a0db);
the test reads the names and defaults it declares, so the table in
``flecsph.core.config`` cannot drift from FleCSPH's file.
"""

import re
import warnings
from pathlib import Path

import pytest

from flecsph.core.config import (FLECSPH_KEYS, FLECSPH_TABLE, ConfigWarning, component_keys, flecsph_key_table,
                                 load_config)
from flecsph.core.errors import ConfigError
from flecsph.core.registry import get_registry

ROOT = Path(__file__).resolve().parents[2]
PARAMS_H = ROOT / "tests" / "data" / "flecsph" / "params.h"
DECLARE = re.compile(r"^\s*DECLARE_(?:PARAM\(\s*[^,]+,|STRING_PARAM\(|KEYWORD_PARAM\()\s*(\w+)\s*,\s*(.+?)\)\s*;?\s*$")


def declared() -> dict[str, str]:
    """name -> default expression of every DECLARE_* line of params.h (not the macros, not comments)."""
    out = {}
    for line in PARAMS_H.read_text().splitlines():
        m = DECLARE.match(line.split("//")[0])
        if m and m.group(1) != "PNAME":
            out.setdefault(m.group(1), m.group(2).strip())
    return out


def test_every_key_of_params_h_is_in_the_table():
    names = declared()
    handled = [n for n in names if n in FLECSPH_KEYS]
    print(f"FleCSPH keys handled: {len(handled)} of {len(names)}")
    assert len(names) == 107  # 103 at column 0 + 4 indented (pressure_updates_number, sph_viscosity_*)
    assert set(handled) == set(names)
    assert set(FLECSPH_KEYS) == set(names)  # no invented keys


def _number(expr: str) -> float | None:
    expr = expr.strip('"')
    try:
        return float(eval(expr, {"__builtins__": {}}))  # "1.26 * 1.988435e33", "1. / 6."
    except Exception:  # noqa: BLE001 - a keyword or string default
        return None


def test_defaults_are_flecsphs():
    names = declared()
    keywords = {"wendland_c4": "wendland_c4", "eos_ideal": "ideal fluid", "visc_constant": "constant"}
    for name, expr in names.items():
        row = FLECSPH_KEYS[name]
        ours, theirs = _number(row.default), _number(expr)
        if theirs is not None and row.ctype != "bool":
            assert ours == pytest.approx(theirs, rel=1e-12), name
        elif expr in ("true", "false"):
            assert row.default == ("yes" if expr == "true" else "no"), name
        elif expr in keywords:
            assert row.default == keywords[expr], name
        else:
            assert row.default == expr.strip('"'), name


@pytest.mark.parametrize("row", FLECSPH_TABLE, ids=lambda r: r.name)
def test_each_key_alone_is_accepted_never_unknown(row):
    """Each key at its FleCSPH default, in a 3D file: accepted (a warning at most), never
    'unknown key'; a component key is declared by some installed component."""
    value = row.default if row.default != "" else "x"
    if row.name == "eos_type":
        value = "'ideal fluid'"
    text = f"{row.name} = {value}\n"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            load_config(text=text, overrides=["dimension=3"])
        except ConfigError as exc:
            assert "unknown key" not in str(exc), str(exc)
            # a key alone may fail a check of its component (a file that is not there)
            assert row.name in ("input_density_file",), str(exc)
    if row.status in ("unused", "moot"):
        assert any(row.name in str(w.message) and "ignored" in str(w.message) for w in caught), row.name
    if row.slots:
        reg = get_registry()
        takers = [(s, k) for s in row.slots for k in reg.kinds(s) if row.name in component_keys(reg.get(s, k), s)]
        assert takers, f"{row.name}: no installed component declares it"


def test_unused_keys_warn_that_flecsph_never_uses_them():
    with pytest.warns(ConfigWarning, match=r"<text>:1: do_boundaries = 'yes': FleCSPH declares it in "
                                           r"include/params\.h and never uses it; ignored"):
        load_config(text="do_boundaries = yes\n", overrides=["dimension=2"])
    with pytest.warns(ConfigWarning, match=r"fmm_max_cell_mass = '1\.0': FleCSPH declares it in include/params\.h "
                                           r"but its parser does not read it"):
        load_config(text="fmm_max_cell_mass = 1.0\n", overrides=["dimension=2"])


def test_docs_table_equals_the_codes():
    """docs/flecsph_keys.md is written by `python -m flecsph.core.config --flecsph-keys`."""
    assert (ROOT / "docs" / "flecsph_keys.md").read_text() == flecsph_key_table()
    assert flecsph_key_table().count("\n| `") == 107


SEDOV = """\
lattice_nx = 32
sphere_radius = 1.0
domain_type = 1
sedov_blast_radius = 0.08
sedov_blast_energy = 1.0
pressure_initial = 1e-5
"""


def test_sedov_blast_radius_is_a_length_and_the_spacing_is_2R_over_nx_minus_1():
    """The issue's case: FleCSPH's file with sedov_blast_radius = 0.08 at lattice_nx = 32
    was refused ('no particle within 0.08 spacings'); it is a length (FleCSPH's code)."""
    cfg = load_config(text=SEDOV, overrides=["dimension=2", "generator=sedov"])
    gen = cfg.component("generator")
    assert cfg.generator.blast_radius == 0.08 and cfg.generator.lattice_nx == 31
    part = gen.generate(cfg)
    s = 2.0 * 1.0 / (32 - 1)  # FleCSPH: sph_separation = 2 sphere_radius / (lattice_nx - 1)
    import numpy as np

    r = np.sqrt(np.sum(part.x**2, axis=1))
    assert gen.blast_radius == 0.08
    blast = r < 0.08
    assert 0 < blast.sum() < 20
    # nearest neighbours of the (cubic) lattice at FleCSPH's spacing
    from scipy.spatial import cKDTree

    d, _ = cKDTree(part.x).query(part.x, k=2)
    assert np.median(d[:, 1]) == pytest.approx(s, rel=1e-12)


def test_flecsph_dialect_takes_flecsphs_defaults_and_native_keys_win():
    cfg = load_config(text="sph_eta = 1.2\n", overrides=["dimension=1"])
    # FleCSPH: thermokinetic, fixed h, fixed step, CFL 0.25, no limit in time or steps
    assert cfg.formulation.kind == "thermokinetic" and not cfg.sph.variable_h and not cfg.time.adaptive
    assert cfg.time.cfl_factor == 0.25 and cfg.time.final_iteration is None and cfg.time.final_time == 1e6
    cfg = load_config(text="sph_eta = 1.2\n", overrides=["dimension=1", "formulation=standard"])
    assert cfg.formulation.kind == "standard"
    # a native dotted key makes it a native file: flecsph's defaults
    cfg = load_config(text="sph_eta = 1.2\nsph.variable_h = yes\n".replace("sph_eta = 1.2\n", ""),
                      overrides=["dimension=1"])
    assert cfg.formulation.kind == "standard" and cfg.time.adaptive


def test_relaxation_steps_switches_the_drag_on_and_evolve_internal_energy_needs_barotropic():
    cfg = load_config(text="relaxation_steps = 10\nrelaxation_beta = 0.5\nfinal_iteration = 10\n"
                           "eos_type = polytropic\nevolve_internal_energy = no\n",
                      overrides=["dimension=3"])
    assert [f.kind for f in cfg.force] == ["relaxation"] and cfg.force[0].beta == 0.5
    assert cfg.eos.kind == "polytrope" and not cfg.sph.evolve_energy
    with pytest.raises(ConfigError, match="sph.evolve_energy = no keeps u fixed"):
        load_config(text="evolve_internal_energy = no\n", overrides=["dimension=3"])


def test_polytropic_K_from_pressure_and_density_initial():
    cfg = load_config(text="eos_type = polytropic\npoly_gamma = 2.0\nrho_initial = 2.0\npressure_initial = 8.0\n",
                      overrides=["dimension=3"])
    assert cfg.eos.gamma == 2.0 and cfg.eos.K == pytest.approx(2.0)


# ---------------------------------------------------------------------------
# FleCSPH's scalar_reductions.dat


def _q(dim):
    from types import SimpleNamespace

    import numpy as np

    from flecsph.core.io.scalars import conserved_quantities

    rng = np.random.default_rng(0)
    p = SimpleNamespace(m=rng.uniform(1, 2, 5), x=rng.normal(size=(5, dim)), v=rng.normal(size=(5, dim)),
                        u=rng.uniform(1, 2, 5), dim=dim)
    return p, {"step": 7, "time": 0.125, "dt": 1e-3, **conserved_quantities(p)}


@pytest.mark.parametrize("dim, ncols", [(1, 8), (2, 10), (3, 16)])
def test_scalar_reductions_has_flecsphs_header_and_columns(tmp_path, dim, ncols):
    import numpy as np

    from flecsph.core.io.scalars import FlecsphReductionsLog, centre_of_mass

    p, q = _q(dim)
    with FlecsphReductionsLog(tmp_path, dim) as log:
        log.log(q, com=centre_of_mass(p) if dim == 3 else None)
        log.log({**q, "step": 8})
    text = (tmp_path / "scalar_reductions.dat").read_text()
    assert text.startswith("# Scalar reductions: \n# 1:iteration 2:time 3:timestep 4:total_mass")
    last_header = [x for x in text.splitlines() if x.startswith("#")][-1]
    assert str(ncols) in last_header.replace("14: com_x 15: com_y 16: com_z", "16")
    table = np.loadtxt(tmp_path / "scalar_reductions.dat", ndmin=2)
    assert table.shape == (2, ncols)
    row = table[0]
    assert row[0] == 7 and row[1] == 0.125 and row[2] == 1e-3
    assert row[3] == pytest.approx(q["mass"], rel=1e-12) and row[4] == pytest.approx(q["E_tot"], rel=1e-12)
    assert row[5] == pytest.approx(q["E_kin"], rel=1e-12) and row[6] == pytest.approx(q["E_int"], rel=1e-12)
    assert row[7] == pytest.approx(q["p_x"], rel=1e-12)
    if dim == 2:
        assert row[9] == pytest.approx(q["L_z"], rel=1e-12)
    if dim == 3:
        np.testing.assert_allclose(row[10:13], [q["L_x"], q["L_y"], q["L_z"]], rtol=1e-12)
        np.testing.assert_allclose(row[13:16], centre_of_mass(p), rtol=1e-12)
    # FleCSPH's layout: iteration in 14 columns, time and dt in 20, 12 digits (C++ std::scientific)
    first = text.splitlines()[-2]
    assert first[:14] == f"{7:14d}" and first[14:34] == f"{0.125:20.12e}" and first[34:54] == f"{1e-3:20.12e}"


def test_scalar_reductions_restart_keeps_the_rows_up_to_its_step(tmp_path):
    from flecsph.core.io.scalars import FlecsphReductionsLog

    p, q = _q(2)
    with FlecsphReductionsLog(tmp_path, 2) as log:
        for step in range(5):
            log.log({**q, "step": step})
    before = (tmp_path / "scalar_reductions.dat").read_text().splitlines()
    with FlecsphReductionsLog(tmp_path, 2, append=True, truncate_after=2) as log:
        log.log({**q, "step": 3})
    after = (tmp_path / "scalar_reductions.dat").read_text().splitlines()
    assert after == before[:3 + 3] + [before[6]]  # 3 header lines, steps 0..2, then step 3 again


def test_scalar_format_is_an_output_option():
    cfg = load_config(text="dimension = 1\noutput.scalar_format = flecsph_reductions\n")
    assert cfg.output.scalar_format == "flecsph_reductions"
