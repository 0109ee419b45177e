"""A run that goes bad stops with the particle named, keeps its good output, exits non-zero."""

import h5py
import numpy as np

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


def test_injected_nan_names_the_particle_and_keeps_good_snapshots(tmp_path, run_cli, write):
    good = write(SOD, "good.par")
    res = run_cli("generate", str(good), "--set", "output.initial_data_prefix=start", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    with h5py.File(tmp_path / "start.h5part", "r") as index:
        step_file = index["Step#0"].file.filename  # the external link's target
    with h5py.File(step_file, "r+") as f:
        ids = f["Step#0/id"][...]
        u = f["Step#0/u"][...]
        u[7] = np.nan
        f["Step#0/u"][...] = u
    bad_id = int(ids[7])
    text = SOD.replace("generator = sodtube\n", "").replace("generator.lattice_nx = 240\n", "")
    res = run_cli("run", str(write(text + "initial_data = start.h5part\n", "bad.par")), cwd=tmp_path)
    assert res.returncode == 3
    assert f"particle id {bad_id} went bad" in res.stderr and "u = nan" in res.stderr
    assert "Traceback" not in res.stderr
    diag, info = read_snapshot(tmp_path / "bad.failed.h5part")
    assert np.isnan(diag.u[diag.id == bad_id]).all()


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
