"""A run that goes bad stops with the particle named, keeps its good output, exits non-zero."""

import h5py
import numpy as np
import pytest

from flecsph.core.io.h5part import list_steps, read_snapshot

SOD = """\
dimension = 1
generator = sodtube
generator.lattice_nx = 240
boundary.periodic_x = yes
time.final_time = 0.05
output.prefix = bad
output.h5data_every = 5
"""


def test_injected_nan_in_initial_data_is_refused_naming_the_particle(tmp_path, run_cli, write):
    """The reader checks finiteness (it reached the driver's first check before): a
    NaN u is refused before anything is written, naming file, step, dataset, id."""
    good = write(SOD, "good.par")
    res = run_cli("generate", str(good), "--set", "output.initial_data_prefix=start", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    with h5py.File(tmp_path / "start_00000.h5part", "r+") as f:
        ids = f["Step#0/id"][...]
        u = f["Step#0/u"][...]
        u[7] = np.nan
        f["Step#0/u"][...] = u
    bad_id = int(ids[7])
    text = SOD.replace("generator = sodtube\n", "").replace("generator.lattice_nx = 240\n", "")
    res = run_cli("run", str(write(text + "initial_data = start.h5part\n", "bad.par")), cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    line, = res.stderr.splitlines()
    assert line.startswith("flecsph: error: start.h5part Step#0") and "dataset 'u'" in line
    assert line.endswith(f"for particle id {bad_id}"), line
    assert [p.name for p in tmp_path.glob("bad*")] == ["bad.par"]  # no output of the run


def test_failure_mid_run_keeps_earlier_snapshots(tmp_path, simulate):
    import pytest

    from flecsph.drivers.hydro import RunFailure

    sim, run = simulate(SOD.replace("output.h5data_every = 5\n", ""), "output.h5data_every=2",
                        "time.final_iteration=4")
    before = len(list_steps(run.snapshot_path))
    # poison the state and take one more step: the check after it must stop the run
    sim.p.u[3] = -1.0
    with pytest.raises(RunFailure, match=r"step 5, t = [0-9.e-]+: particle id \d+ went bad .*x = \[.*u = (nan|-)"):
        sim.advance(sim.next_dt([1.0]))
    assert len(list_steps(run.snapshot_path)) == before


def test_collapsing_smoothing_length_stops_the_run(tmp_path, simulate):
    import pytest

    from flecsph.drivers.hydro import H_COLLAPSE, RunFailure

    sim, run = simulate(SOD, "time.final_iteration=2")
    i = 11
    sim.p.h[i] = 0.5 * H_COLLAPSE * sim.p.h.min()
    with pytest.raises(RunFailure, match=r"step 2, .*particle id \d+ went bad .*h collapsed"):
        sim.check()


COINCIDENT = """\
dimension = 1
initial_data = start_00000.h5part
boundary.periodic_x = yes
formulation = {formulation}
time.final_time = 0.05
output.prefix = coin
output.h5data_every = 5
"""


@pytest.mark.parametrize("formulation", ["standard", "thermokinetic"])
@pytest.mark.parametrize("fixed_h", [False, True])
def test_coincident_particles_are_a_run_failure_naming_both(tmp_path, run_cli, write, formulation, fixed_h):
    """Two particles at one position gave Omega = 0 and a ZeroDivisionError traceback in
    the pressure term (variable h), or stayed stuck together silently (fixed h)."""
    good = write(SOD, "good.par")
    res = run_cli("generate", str(good), "--set", "output.initial_data_prefix=start", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    with h5py.File(tmp_path / "start_00000.h5part", "r+") as f:
        ids = f["Step#0/id"][...]
        x = f["Step#0/x"][...]
        x[31] = x[30]
        f["Step#0/x"][...] = x
    text = COINCIDENT.format(formulation=formulation) + ("sph.variable_h = no\n" if fixed_h else "")
    res = run_cli("run", str(write(text, "coin.par")), cwd=tmp_path)
    assert "Traceback" not in res.stderr, res.stderr
    assert res.returncode == 3, res.stderr
    first, second = sorted((int(ids[30]), int(ids[31])))
    line = res.stderr.splitlines()[0]
    assert line.startswith(f"flecsph: run failed: initial data: particles id {first} and id {second} "
                           "are at one position x = ["), line
    assert float(line.split("x = [", 1)[1].split("]", 1)[0]) == pytest.approx(float(x[30]), abs=1e-15)
    assert "coincident particles" in line
    diag, info = read_snapshot(tmp_path / "coin.failed.h5part")
    assert diag.n == len(ids) and info.iteration == 0
    at = {int(i): float(v) for i, v in zip(diag.id, diag.x[:, 0])}
    assert at[first] == at[second] == pytest.approx(float(x[30]), abs=1e-15)


def test_omega_not_positive_is_a_run_failure(tmp_path, simulate):
    """Two particles 1e-15 apart (distinct keys, so not 'coincident'): the grad-h
    density gives Omega <= 0 for both; the check after the density pass names them."""
    from flecsph.drivers.hydro import RunFailure

    sim, run = simulate(SOD, "time.final_iteration=1")
    ids = sim.p.id.copy()
    order = np.argsort(sim.p.x[:, 0])
    a, b = order[40], order[41]
    sim.p.x[b] = sim.p.x[a] + 1e-15
    with pytest.raises(RunFailure) as info:
        sim.advance(1e-12)
    msg = str(info.value)
    assert msg.startswith("step 1, t = ")
    named = {int(ids[a]), int(ids[b])}
    assert "grad-h factor Omega = " in msg and "(both must be finite and positive; 2 particles in all; also id " in msg
    import re
    found = {int(k) for k in re.findall(r"id (\d+)", msg)}
    assert found == named, msg


def test_a_non_finite_time_step_is_a_run_failure(tmp_path, monkeypatch):
    """A NaN dt compared false with every bound (t never reached final_time)."""
    from flecsph.core.config import dump_config, load_config
    from flecsph.drivers.hydro import HydroSimulation, Run, RunFailure

    monkeypatch.setattr(HydroSimulation, "next_dt", lambda self, targets: float("nan"))
    cfg = load_config(text=SOD, overrides=["output.screen_every=0"])
    run = Run(cfg, dump_config(cfg), directory=tmp_path, echo=None)
    with pytest.raises(RunFailure, match=r"^step 0, t = 0: the time step nan is not finite$"):
        run.execute()
    assert (tmp_path / "bad.failed.h5part").exists()
