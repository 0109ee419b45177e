"""A scene pays only for what it selects (DESIGN.md section 3; issue 6 item 4).

- a pure-hydro run never imports the gravity module, has no gravity phase and no
  gravity arrays;
- viscosity ``none`` generates a force loop without any viscosity call;
- a second run of the same scene compiles nothing (numba's compile events, which
  the run records in ``<prefix>.timings.json``).
"""

import json
import os
import subprocess
import sys

import pytest

from flecsph.core.config import load_config
from flecsph.core.sph import compose_loops

SEDOV = """\
dimension = 3
generator = sedov
generator.lattice_nx = 8
generator.sedov_blast_radius = 2.0
boundary.periodic_x = yes
boundary.periodic_y = yes
boundary.periodic_z = yes
time.final_iteration = 3
time.final_time = 1.0
output.prefix = pay
output.screen_every = 0
output.h5data_every = 0
"""

PROBE = """\
import json, sys
from flecsph.core.config import load_config, dump_config
from flecsph.drivers.hydro import Run
cfg = load_config(sys.argv[1])
run = Run(cfg, dump_config(cfg), echo=None)
sim = run.execute()
gravity_arrays = [k for k in list(vars(sim)) + list(sim.p.fields)
                  if k in ("pot", "E_grav", "phi", "multipoles")]
print(json.dumps({"gravity_imported": "flecsph.core.gravity" in sys.modules,
                  "gravity_arrays": gravity_arrays,
                  "phases": sorted(sim.phases.seconds)}))
"""


def _probe(tmp_path, env):
    par = tmp_path / "pay.par"
    par.write_text(SEDOV)
    out = subprocess.run([sys.executable, "-c", PROBE, str(par)], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout.strip().splitlines()[-1])
    timings = json.loads((tmp_path / "pay.timings.json").read_text())
    return info, timings


def test_pure_hydro_has_no_gravity_and_a_second_run_compiles_nothing(tmp_path):
    env = dict(os.environ)
    env["FLECSPH_CACHE_DIR"] = str(tmp_path / "cache")  # a cold cache for the generated loops
    first, t1 = _probe(tmp_path, env)
    assert not first["gravity_imported"]
    assert first["gravity_arrays"] == []
    assert "gravity" not in first["phases"] and "gravity" not in t1["phases"]
    assert {"tree", "neighbours", "density", "eos", "forces", "integrate"} <= set(t1["phases"])
    assert t1["compile_seconds"] > 0  # the selection's loops were compiled on the cold cache
    second, t2 = _probe(tmp_path, env)
    assert t2["compile_seconds"] == 0.0, t2  # everything came from the cache
    assert t2["steps"] == 3 and t2["particles"] == 512


@pytest.mark.parametrize("kind,has_call", [("none", False), ("monaghan", True)])
def test_viscosity_none_generates_no_viscosity_code(kind, has_call):
    cfg = load_config(text=f"dimension = 1\ngenerator = sodtube\nviscosity = {kind}\n")
    loops = compose_loops(cfg.component("kernel"), cfg.component("eos"), cfg.component("viscosity"),
                          cfg.component("formulation"), 1, (False,), parallel=False)
    source = open(loops.module.__file__).read()
    forces = source[source.index("def forces"):]
    forces = forces[: forces.find("\ndef ", 1) if "\ndef " in forces[1:] else len(forces)]
    assert ("_pi_ab(" in forces) is has_call
    # no switch loop either: neither kind has a per-particle alpha
    assert "def update_alpha" not in source
