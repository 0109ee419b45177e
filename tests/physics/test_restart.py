"""A restart from a checkpoint reproduces the uninterrupted run bitwise."""

import numpy as np
import pytest

from flecsph.core.config import dump_config, load_config
from flecsph.core.io.h5part import read_snapshot
from flecsph.drivers.hydro import Run

BASE = """\
dimension = 1
generator = sodtube
generator.lattice_nx = 90
formulation = {formulation}
boundary.periodic_x = yes
time.final_time = 1.0
output.h5data_every = 0
output.scalar_every = 0
output.screen_every = 0
"""


@pytest.mark.parametrize("formulation,eos", [("standard", ""), ("thermokinetic", ""),
                                           ("thermokinetic", "eos = polytrope\neos.K = 1.0\n")])
def test_checkpoint_restart_is_bitwise(tmp_path, formulation, eos):
    """Both formulations, and a barotropic EOS (u = u(rho), not integrated)."""
    text = BASE.format(formulation=formulation) + eos
    full = load_config(text=text, overrides=["time.final_iteration=24"])
    a = Run(full, dump_config(full), directory=tmp_path / "a", echo=None)
    (tmp_path / "a").mkdir()
    sim_a = a.execute()

    first = load_config(text=text, overrides=["time.final_iteration=11"])
    (tmp_path / "b").mkdir()
    Run(first, dump_config(first), directory=tmp_path / "b", echo=None).execute()
    checkpoint = tmp_path / "b" / "output_data.checkpoint.h5"
    b = Run(full, dump_config(full), directory=tmp_path / "b", restart=checkpoint, echo=None)
    sim_b = b.execute()

    assert sim_b.step == sim_a.step == 24
    assert sim_b.t == sim_a.t
    names = ["x", "v", "u", "rho", "h", "P", "a", "id"] + (["e"] if formulation == "thermokinetic" else [])
    for name in names:
        assert np.array_equal(sim_a.p.fields[name], sim_b.p.fields[name]), name


def test_snapshots_by_time_hit_the_times_exactly(simulate):
    from flecsph.core.io.h5part import list_steps

    sim, run = simulate(BASE.format(formulation="standard").replace("time.final_time = 1.0", "time.final_time = 0.05"),
                        "output.h5data_dt=0.01")
    times = [read_snapshot(run.snapshot_path, s)[1].time for s in range(len(list_steps(run.snapshot_path)))]
    assert times[0] == 0.0
    assert np.allclose(times[1:], [0.01, 0.02, 0.03, 0.04, 0.05], rtol=0, atol=1e-15)


def test_a_run_starts_from_an_h5part_file(simulate, tmp_path):
    """initial_data = FILE reads the particles (and the box) a previous run wrote."""
    first, run = simulate(BASE.format(formulation="standard"), "time.final_iteration=5")
    text = BASE.format(formulation="standard") + f"initial_data = {run.snapshot_path}\n"
    second, _ = simulate(text.replace("generator = sodtube\n", "").replace("generator.lattice_nx = 90\n", ""),
                         "time.final_iteration=0")
    assert second.p.n == first.p.n
    assert np.array_equal(np.sort(second.p.id), np.sort(first.p.id))


def test_a_restart_appends_to_the_runs_snapshots(tmp_path):
    """Restarting into the same prefix keeps the snapshots up to the checkpoint and
    continues after them (it rewrote them from Step#0 before)."""
    from flecsph.core.io.h5part import list_steps

    text = BASE.format(formulation="standard").replace("output.h5data_every = 0", "output.h5data_every = 4")
    full = load_config(text=text, overrides=["time.final_iteration=24"])
    first = load_config(text=text, overrides=["time.final_iteration=11"])
    Run(first, dump_config(first), directory=tmp_path, echo=None).execute()
    out = tmp_path / "output_data.h5part"
    before = [read_snapshot(out, k)[1].iteration for k in range(len(list_steps(out)))]
    assert before == [0, 4, 8, 11]
    Run(full, dump_config(full), directory=tmp_path, restart=tmp_path / "output_data.checkpoint.h5",
        echo=None).execute()
    after = [read_snapshot(out, k)[1].iteration for k in range(len(list_steps(out)))]
    assert after == [0, 4, 8, 11, 12, 16, 20, 24]
